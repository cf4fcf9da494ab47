"""Headless camera snapshots of the scene as PNG bytes (TinyRenderer, no GUI needed)."""

from __future__ import annotations

import struct
import zlib
from typing import Any

import numpy as np

# Looking down at the spawn area from the far side of the table, the robot behind it.
CAMERA_TARGET = (0.7, 0.0, 0.42)
CAMERA_DISTANCE = 1.0
CAMERA_YAW = 90.0
CAMERA_PITCH = -45.0


def encode_png(rgb: np.ndarray) -> bytes:
    """PNG bytes of an (h, w, 3) uint8 image (no external image library needed)."""
    h, w, _ = rgb.shape
    raw = b"".join(b"\x00" + rgb[y].tobytes() for y in range(h))

    def chunk(kind: bytes, data: bytes) -> bytes:
        body = kind + data
        return struct.pack(">I", len(data)) + body + struct.pack(">I", zlib.crc32(body) & 0xFFFFFFFF)

    header = struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header)
            + chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b""))


def snapshot(p: Any, cid: int, width: int, height: int) -> bytes:
    """Render the client's scene to PNG bytes."""
    if not (16 <= width <= 4096 and 16 <= height <= 4096):
        from llmscaffold.core.types import UserError

        raise UserError(f"snapshot size {width}x{height} must be between 16 and 4096 pixels")
    view = p.computeViewMatrixFromYawPitchRoll(CAMERA_TARGET, CAMERA_DISTANCE, CAMERA_YAW,
                                               CAMERA_PITCH, 0.0, 2, physicsClientId=cid)
    proj = p.computeProjectionMatrixFOV(50.0, width / height, 0.05, 10.0, physicsClientId=cid)
    _, _, rgba, _, _ = p.getCameraImage(width, height, view, proj, renderer=p.ER_TINY_RENDERER,
                                        physicsClientId=cid)
    img = np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[:, :, :3]
    return encode_png(np.ascontiguousarray(img))
