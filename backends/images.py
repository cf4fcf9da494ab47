"""Image parts of chat messages: PNG data URIs, their hashes and sizes, and hash-only stand-ins.

A vision request carries the standard OpenAI content part
`{"type": "image_url", "image_url": {"url": "data:image/png;base64,..."}}` (LiteLLM passes it to the
providers that take images). What is keyed, stored and logged never holds the base64: `by_hash`
replaces each data URI by `sha256:<hex of the decoded bytes>`, so a cache key covers the image's
content and a record names it in 71 characters.
"""

from __future__ import annotations

import base64
import binascii
import hashlib
import struct
import zlib
from typing import Any, Iterable, NamedTuple

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
DATA_PREFIX = "data:image/png;base64,"
REF_PREFIX = "sha256:"
TEXT_ONLY_HINT = ("use --observation text, or a vision model such as gpt-4o (or openai/<name> with --api-base "
                  "for a server that takes images)")
"""What to do when a model cannot take images (the end of the refusal's line)."""
# Bytes per pixel (at 8 bits) of each PNG colour type: grey, RGB, palette, grey+alpha, RGBA.
_CHANNELS = {0: 1, 2: 3, 3: 1, 4: 2, 6: 4}


class PNGInfo(NamedTuple):
    """What a PNG is: its content hash, size in pixels and length in bytes."""

    sha256: str
    width: int
    height: int
    nbytes: int


def png_info(data: bytes) -> PNGInfo:
    """Hash and size of PNG bytes, after decoding every pixel row; ValueError if it is no valid PNG."""
    if not isinstance(data, (bytes, bytearray)) or not data.startswith(PNG_SIGNATURE):
        raise ValueError("not a PNG (its signature is missing)")
    pos, header, idat = len(PNG_SIGNATURE), None, []
    while pos + 12 <= len(data):
        (length,) = struct.unpack(">I", data[pos : pos + 4])
        kind, body = data[pos + 4 : pos + 8], data[pos + 8 : pos + 8 + length]
        (crc,) = struct.unpack(">I", data[pos + 8 + length : pos + 12 + length] or b"\0\0\0\0")
        if len(body) != length or zlib.crc32(kind + body) & 0xFFFFFFFF != crc:
            raise ValueError(f"PNG chunk {kind!r} is truncated or corrupt")
        if kind == b"IHDR":
            header = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            idat.append(body)
        elif kind == b"IEND":
            break
        pos += 12 + length
    if header is None or not idat:
        raise ValueError("PNG without a header or pixel data")
    width, height, depth, colour, _, _, interlace = header
    if colour not in _CHANNELS or interlace:
        raise ValueError(f"PNG colour type {colour} / interlace {interlace} is not supported")
    try:
        pixels = zlib.decompress(b"".join(idat))
    except zlib.error as exc:
        raise ValueError(f"PNG pixel data does not decompress: {exc}") from None
    row = (width * _CHANNELS[colour] * depth + 7) // 8
    if len(pixels) != height * (1 + row):
        raise ValueError(f"PNG pixel data is {len(pixels)} bytes, not {height} rows of {width} pixels")
    return PNGInfo(hashlib.sha256(data).hexdigest(), int(width), int(height), len(data))


def data_uri(png: bytes) -> str:
    """The data URI of PNG bytes."""
    return DATA_PREFIX + base64.b64encode(png).decode("ascii")


def decode_data_uri(url: str) -> bytes:
    """The bytes of a base64 data URI ('data:<type>;base64,...'); ValueError if it is not one."""
    head, sep, payload = url.partition(",")
    if not (sep and head.startswith("data:") and head.endswith(";base64")):
        raise ValueError("not a base64 data URI")
    try:
        return base64.b64decode(payload, validate=True)
    except (binascii.Error, ValueError):
        raise ValueError("the data URI's base64 does not decode") from None


def image_part(png: bytes) -> dict[str, Any]:
    """The OpenAI content part that sends PNG bytes to a vision model."""
    return {"type": "image_url", "image_url": {"url": data_uri(png)}}


def part_problem(part: Any) -> str | None:
    """Why a content part is not a text or image part (None when it is one)."""
    if not isinstance(part, dict):
        return f"a content part must be a dict, got {type(part).__name__}"
    kind = part.get("type")
    if kind == "text":
        return None if isinstance(part.get("text"), str) else "a text part needs a string 'text'"
    if kind == "image_url":
        image = part.get("image_url")
        url = image.get("url") if isinstance(image, dict) else None
        if not isinstance(url, str):
            return "an image_url part needs {'image_url': {'url': 'data:image/png;base64,...'}}"
        if url.startswith("data:"):
            try:
                decode_data_uri(url)
            except ValueError as exc:
                return f"image_url: {exc}"
        elif not url.startswith(("https://", "http://", REF_PREFIX)):
            return "image_url's url must be a data URI or an http(s) address"
        return None
    return f"content parts are of type 'text' or 'image_url', not {kind!r}"


def has_images(messages: Iterable[dict[str, Any]]) -> bool:
    """True if some message carries an image part."""
    return any(isinstance(m.get("content"), list) and any(
        isinstance(p, dict) and p.get("type") == "image_url" for p in m["content"]) for m in messages)


def text_of(content: Any) -> str:
    """The text of a message's content: the string itself, or its text parts joined by newlines."""
    if isinstance(content, list):
        return "\n".join(str(p.get("text", "")) for p in content if isinstance(p, dict) and p.get("type") == "text")
    return "" if content is None else str(content)


def readable(content: Any) -> str:
    """A message's content as a person reads it: its text, each image as a line '[image sha256:<hex>]'."""
    if not isinstance(content, list):
        return text_of(content)
    lines = []
    for p in content:
        if isinstance(p, dict) and p.get("type") == "image_url":
            url = (p.get("image_url") or {}).get("url", "") if isinstance(p.get("image_url"), dict) else ""
            lines.append(f"[image {image_ref(url) if url.startswith('data:') else url}]")
        elif isinstance(p, dict):
            lines.append(str(p.get("text", "")))
    return "\n".join(lines)


def image_ref(url: str) -> str:
    """'sha256:<hex>' of a data URI's decoded bytes (other URLs unchanged)."""
    if not url.startswith("data:"):
        return url
    return REF_PREFIX + hashlib.sha256(decode_data_uri(url)).hexdigest()


def by_hash(messages: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The messages with every image data URI replaced by its sha256 reference (the list itself
    when no message has content parts): what cache keys, stored requests and records hold."""
    if all(isinstance(m.get("content"), str) for m in messages):
        return messages
    out = []
    for m in messages:
        content = m.get("content")
        if isinstance(content, list):
            parts = []
            for p in content:
                if isinstance(p, dict) and p.get("type") == "image_url" and isinstance(p.get("image_url"), dict):
                    url = p["image_url"].get("url")
                    if isinstance(url, str) and url.startswith("data:"):
                        p = {**p, "image_url": {**p["image_url"], "url": image_ref(url)}}
                parts.append(p)
            m = {**m, "content": parts}
        out.append(m)
    return out


def received_images(messages: Iterable[dict[str, Any]]) -> list[PNGInfo]:
    """Every PNG image part of the messages, decoded and checked (ValueError on a bad one)."""
    out = []
    for m in messages:
        content = m.get("content") if isinstance(m, dict) else None
        for p in content if isinstance(content, list) else ():
            if isinstance(p, dict) and p.get("type") == "image_url":
                image = p.get("image_url")
                url = image.get("url") if isinstance(image, dict) else None
                if not isinstance(url, str):
                    raise ValueError("an image_url part without {'url': ...}")
                out.append(png_info(decode_data_uri(url)))
    return out
