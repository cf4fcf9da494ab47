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
# The main view looks from the front-right, low over the table, the arm standing behind the objects
# (a low camera fits the arm's height in less of the picture, and the wide lens makes the near
# objects larger beside the far arm); the side view looks along +y, nearly level and with a narrow
# lens, so heights read as heights.
MAIN_YAW, MAIN_PITCH, MAIN_FOV = 75.0, -22.0, 50.0
SIDE_YAW, SIDE_PITCH, SIDE_FOV = 0.0, -2.0, 6.0
# The arm at home, as the main view always shows it whole: its link origins from the base up to
# the tool point (tests/physics/test_render.py checks them against the loaded robot), each with
# room for the link's radius around it.
ARM_POINTS = ((0.0, 0.0, 0.4), (0.0, 0.0, 0.527), (-0.087, 0.025, 1.133), (0.444, -0.126, 0.982),
              (0.489, 0.032, 0.982), (0.6, 0.0, 0.982), (0.6, 0.0, 0.89), (0.6, 0.0, 0.8))
ARM_RADIUS = 0.09  # metres: the thickest link's radius (8 cm) and a little
MARGIN = 0.06  # metres around what is framed
EMPTY = (0.75, 0.0, 0.42)  # what a scene without objects is framed on: the middle of the spawn area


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
    """The camera of the view that fits every point (with a margin), the points in the middle.

    The main view fits the whole arm at home too: the points sit in the middle across the picture,
    and the arm above them decides how far up it reaches (centring the points up and down as well
    would leave the picture's lower half empty table).
    """
    pts = np.asarray([tuple(p)[:3] for p in points], dtype=float).reshape(-1, 3)
    if not len(pts):
        pts = np.asarray([EMPTY])
    if view == "main":
        yaw, pitch, fov, arm = MAIN_YAW, MAIN_PITCH, MAIN_FOV, np.asarray(ARM_POINTS)
    else:
        yaw, pitch, fov, arm = SIDE_YAW, SIDE_PITCH, SIDE_FOV, np.empty((0, 3))
    fwd, right, up = _axes(yaw, pitch)
    tan_v = math.tan(math.radians(fov) / 2)
    tan_h = tan_v * aspect
    # Every point grown along the picture's axes, so what is framed has room around it.
    grow = [sx * right + sy * up for sx in (-1, 1) for sy in (-1, 1)]
    objs = np.vstack([pts + margin * g for g in grow])
    every = np.vstack([objs, *(arm + ARM_RADIUS * g for g in grow)])
    target = (objs.min(axis=0) + objs.max(axis=0)) / 2

    def fit(target: np.ndarray) -> float:
        rel = every - target
        return float(max(np.max(np.abs(rel @ right) / tan_h - rel @ fwd), np.max(np.abs(rel @ up) / tan_v - rel @ fwd)))

    for _ in range(6):  # fit the distance, then move the target to centre what is centred, and again
        dist = fit(target)
        target = (target + right * _off_centre(objs - target, right, fwd, dist)
                  + up * _off_centre(every - target, up, fwd, dist))
    return Camera(tuple(float(v) for v in target), max(fit(target), 0.3), yaw, pitch, fov)


def _off_centre(rel: np.ndarray, axis: np.ndarray, fwd: np.ndarray, dist: float) -> float:
    """How far (metres at the target) the middle of the points' projection lies from the picture's middle along axis."""
    c = (rel @ axis) / np.maximum(dist + rel @ fwd, 1e-3)  # a point at the eye must not divide by zero
    return float(c.max() + c.min()) / 2 * dist


def box_corners(lo: Sequence[float], hi: Sequence[float]) -> list[tuple[float, float, float]]:
    """The eight corners of the axis-aligned box from lo to hi (two corners alone miss what projects widest)."""
    return [(x, y, z) for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]


def object_points(p: Any, cid: int) -> list[tuple[float, float, float]]:
    """Corners of the bounding boxes of the client's free bodies (no joints, some mass): the objects."""
    out: list[tuple[float, float, float]] = []
    for i in range(p.getNumBodies(physicsClientId=cid)):
        body = p.getBodyUniqueId(i, physicsClientId=cid)
        if p.getNumJoints(body, physicsClientId=cid) or p.getDynamicsInfo(body, -1, physicsClientId=cid)[0] <= 0:
            continue
        out += box_corners(*p.getAABB(body, -1, physicsClientId=cid))
    return out


def matrices(p: Any, cid: int, camera: Camera, aspect: float) -> tuple[Any, Any]:
    """PyBullet's view and projection matrices of the camera (column-major 4x4, as getCameraImage takes them)."""
    view = p.computeViewMatrixFromYawPitchRoll(camera.target, camera.distance, camera.yaw,
                                               camera.pitch, 0.0, 2, physicsClientId=cid)
    return view, p.computeProjectionMatrixFOV(camera.fov, aspect, 0.05, 20.0, physicsClientId=cid)


def render(p: Any, cid: int, width: int, height: int, camera: Camera, shadow: bool = True) -> np.ndarray:
    """The client's scene seen by the camera, as an (h, w, 3) uint8 array."""
    _check_size(width, height)
    view, proj = matrices(p, cid, camera, width / height)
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
        from llmscaffold.core.base.types import UserError

        raise UserError(f"unknown view {view!r}; use one of: {', '.join(VIEWS)}")
    _check_size(width, height)  # before the camera is fitted to a picture of that shape
    pts = object_points(p, cid) if points is None else list(points)
    return render(p, cid, width, height, frame(pts, view, width / height), shadow)


def snapshot(p: Any, cid: int, width: int, height: int, view: View = "main") -> bytes:
    """Render the client's scene to PNG bytes."""
    return encode_png(render_view(p, cid, width, height, view))


def _check_size(width: int, height: int) -> None:
    if not (16 <= width <= 4096 and 16 <= height <= 4096):
        from llmscaffold.core.base.types import UserError

        raise UserError(f"snapshot size {width}x{height} must be between 16 and 4096 pixels")
