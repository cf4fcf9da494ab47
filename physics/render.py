"""Headless camera snapshots of the scene (TinyRenderer with shadows, no GUI needed): framing, RGB, PNG."""

from __future__ import annotations

import math
import struct
import zlib
from dataclasses import dataclass
from typing import Any, Iterable, Literal, Sequence

import numpy as np

View = Literal["main", "side"]
VIEWS: tuple[View, ...] = ("main", "side")
DEFAULT_W, DEFAULT_H = 800, 600
# Sun from the front-left, high: shadows fall behind and to the right of objects, where the
# camera sees them, and the tops (what says "stacked") are the brightest faces.
LIGHT_DIRECTION = (0.6, -0.4, 1.0)
# Ambient high and diffuse low keep every face close to the colour the prompt names
# (faces between 0.8 and 1.0 times the RGBA in physics.scene), with shadows still legible.
AMBIENT, DIFFUSE, SPECULAR = 0.7, 0.35, 0.05
# The main view looks from the front-right at the objects, the arm behind them; the side view
# looks along +y, nearly level and with a narrow lens, so heights read as heights.
MAIN_YAW, MAIN_PITCH, MAIN_FOV = 70.0, -32.0, 40.0
SIDE_YAW, SIDE_PITCH, SIDE_FOV = 0.0, -2.0, 6.0
# What the main view always includes besides the objects: the arm's home tool point and a
# point on its upper arm, so the robot is in the picture.
ARM_POINTS = ((0.6, 0.0, 0.85), (0.45, 0.0, 0.85))
MARGIN = 0.08  # metres around what is framed


@dataclass(frozen=True)
class Camera:
    """A look-at camera: target point, distance, yaw and pitch in degrees, vertical field of view."""

    target: tuple[float, float, float]
    distance: float
    yaw: float
    pitch: float
    fov: float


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


def _axes(yaw: float, pitch: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Forward, right and up unit vectors of PyBullet's yaw/pitch camera (z up)."""
    y, p = math.radians(yaw), math.radians(pitch)
    # PyBullet puts the eye at target - distance * forward, with yaw 0 looking along +y.
    fwd = np.array([-math.sin(y) * math.cos(p), math.cos(y) * math.cos(p), math.sin(p)])
    right = np.cross(fwd, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    return fwd, right, up


def frame(points: Iterable[Sequence[float]], view: View = "main", aspect: float = 4 / 3,
          margin: float = MARGIN) -> Camera:
    """The camera of the view that fits every point (with a margin) into the picture."""
    pts = np.asarray([tuple(p)[:3] for p in points], dtype=float)
    if view == "main":
        pts = np.vstack([pts, ARM_POINTS]) if len(pts) else np.asarray(ARM_POINTS)
        yaw, pitch, fov = MAIN_YAW, MAIN_PITCH, MAIN_FOV
    else:
        yaw, pitch, fov = SIDE_YAW, SIDE_PITCH, SIDE_FOV
    if not len(pts):
        pts = np.asarray([(0.75, 0.0, 0.42)])
    fwd, right, up = _axes(yaw, pitch)
    tan_v = math.tan(math.radians(fov) / 2)
    tan_h = tan_v * aspect
    # Every point grown by the margin along the picture's axes, so what is framed has room.
    pts = np.vstack([pts + sx * margin * right + sy * margin * up for sx in (-1, 1) for sy in (-1, 1)])
    target = (pts.min(axis=0) + pts.max(axis=0)) / 2
    for _ in range(3):  # fit the distance, then centre the points' projection, and again
        rel = pts - target
        depth = rel @ fwd
        dist = float(max(np.max(np.abs(rel @ right) / tan_h - depth), np.max(np.abs(rel @ up) / tan_v - depth)))
        z = dist + rel @ fwd
        z = np.maximum(z, 1e-3)  # a point at the eye on a first guess must not divide by zero
        u, v = (rel @ right) / z, (rel @ up) / z  # normalised picture coordinates
        target = target + right * (u.max() + u.min()) / 2 * dist + up * (v.max() + v.min()) / 2 * dist
    rel = pts - target
    dist = float(max(np.max(np.abs(rel @ right) / tan_h - rel @ fwd), np.max(np.abs(rel @ up) / tan_v - rel @ fwd)))
    return Camera(tuple(float(v) for v in target), max(dist, 0.3), yaw, pitch, fov)


def object_points(p: Any, cid: int) -> list[tuple[float, float, float]]:
    """Corners of the bounding boxes of the client's free bodies (no joints, some mass): the objects."""
    out: list[tuple[float, float, float]] = []
    for i in range(p.getNumBodies(physicsClientId=cid)):
        body = p.getBodyUniqueId(i, physicsClientId=cid)
        if p.getNumJoints(body, physicsClientId=cid) or p.getDynamicsInfo(body, -1, physicsClientId=cid)[0] <= 0:
            continue
        lo, hi = p.getAABB(body, -1, physicsClientId=cid)
        out += [tuple(lo), tuple(hi)]
    return out


def render(p: Any, cid: int, width: int, height: int, camera: Camera, shadow: bool = True) -> np.ndarray:
    """The client's scene seen by the camera, as an (h, w, 3) uint8 array."""
    _check_size(width, height)
    view = p.computeViewMatrixFromYawPitchRoll(camera.target, camera.distance, camera.yaw,
                                               camera.pitch, 0.0, 2, physicsClientId=cid)
    proj = p.computeProjectionMatrixFOV(camera.fov, width / height, 0.05, 20.0, physicsClientId=cid)
    _, _, rgba, _, _ = p.getCameraImage(
        width, height, view, proj, renderer=p.ER_TINY_RENDERER, shadow=int(shadow),
        lightDirection=LIGHT_DIRECTION, lightColor=(1.0, 1.0, 1.0), lightDistance=4.0,
        lightAmbientCoeff=AMBIENT, lightDiffuseCoeff=DIFFUSE, lightSpecularCoeff=SPECULAR,
        flags=p.ER_NO_SEGMENTATION_MASK, physicsClientId=cid)
    img = np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[:, :, :3]
    return np.ascontiguousarray(img)


def render_view(p: Any, cid: int, width: int = DEFAULT_W, height: int = DEFAULT_H, view: View = "main",
                points: Iterable[Sequence[float]] | None = None, shadow: bool = True) -> np.ndarray:
    """One view framed on points (default: the objects in the scene now)."""
    if view not in VIEWS:
        from llmscaffold.core.types import UserError

        raise UserError(f"unknown view {view!r}; use one of: {', '.join(VIEWS)}")
    _check_size(width, height)  # before the camera is fitted to a picture of that shape
    pts = object_points(p, cid) if points is None else list(points)
    return render(p, cid, width, height, frame(pts, view, width / height), shadow)


def snapshot(p: Any, cid: int, width: int, height: int, view: View = "main") -> bytes:
    """Render the client's scene to PNG bytes."""
    return encode_png(render_view(p, cid, width, height, view))


def _check_size(width: int, height: int) -> None:
    if not (16 <= width <= 4096 and 16 <= height <= 4096):
        from llmscaffold.core.types import UserError

        raise UserError(f"snapshot size {width}x{height} must be between 16 and 4096 pixels")
