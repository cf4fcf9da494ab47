"""Snapshots: size, framing (objects large, arm in view), true colours, the side view shows heights."""

from __future__ import annotations

import numpy as np
import pytest

from llmscaffold.core.types import Pose, SceneState, UserError, make_objects
from llmscaffold.physics import render
from llmscaffold.physics.scene import RGBA

TOP = 0.4


def _state() -> SceneState:
    objects = make_objects(["cube", "cube", "cube", "sphere"])  # red, green, blue cubes; purple sphere
    poses = [(0.6, -0.3, TOP + 0.025), (0.6, -0.3, TOP + 0.075), (0.9, 0.2, TOP + 0.025), (0.75, 0.35, TOP + 0.025)]
    return SceneState(objects=objects, poses=tuple(Pose(position=p) for p in poses))


@pytest.fixture(scope="module")
def renderer():
    from llmscaffold.evals.snapshots import Renderer

    with Renderer() as r:
        r.world(_state())
        yield r


def _share(img: np.ndarray, rgba: tuple[float, ...], tol: float = 40.0) -> float:
    """Share of the picture showing the colour lit from 0.75x to full brightness (within tol per channel)."""
    want = np.array(rgba[:3]) * 255
    px = img.astype(float)
    near = np.zeros(img.shape[:2], dtype=bool)
    for k in np.linspace(0.75, 1.0, 6):
        near |= np.abs(px - k * want).max(axis=2) <= tol / 2
    return float(near.mean())


def test_main_view_is_800x600_with_objects_large_and_true_coloured(renderer):
    img = renderer.frame("main")
    assert img.shape == (600, 800, 3)
    for color in ("red", "green", "blue", "purple"):
        # unframed (the old 1 m camera) a 5 cm cube took ~0.1% of the picture; framed, twice or more
        assert _share(img, RGBA[color]) > 0.002, color


def test_main_view_shows_the_arm(renderer):
    img = renderer.frame("main")
    assert _share(img, (0.2, 0.35, 0.6, 1)) > 0.01  # the arm's blue joints


def test_shadows_darken_the_table(renderer):
    from llmscaffold.physics.render import frame, object_points, render as draw

    w = renderer.world(_state())
    cam = frame(object_points(w._p, w._cid), "main")
    lit, unlit = draw(w._p, w._cid, 400, 300, cam, shadow=True), draw(w._p, w._cid, 400, 300, cam, shadow=False)
    assert (np.abs(lit.astype(int) - unlit).sum(axis=2) > 30).mean() > 0.005


def test_side_view_puts_the_stacked_cube_above_the_others(renderer):
    img = renderer.frame("side")
    def rows_of(color: str) -> np.ndarray:
        want = np.array(RGBA[color][:3]) * 255
        near = np.zeros(img.shape[:2], dtype=bool)
        for k in np.linspace(0.75, 1.0, 6):
            near |= np.abs(img.astype(float) - k * want).max(axis=2) <= 20
        return np.nonzero(near.any(axis=1))[0]

    green, blue = rows_of("green"), rows_of("blue")  # green on red; blue on the table
    assert green.min() < blue.min() - 50  # a cube's height higher, at this framing > 50 px


def test_frame_fits_every_point():
    pts = [(0.5, -0.5, 0.4), (1.0, 0.5, 0.6)]
    cam = render.frame(pts, "side")
    far = render.frame([(0.2, -1.0, 0.4), (1.6, 1.0, 0.6)], "side")
    assert far.distance > cam.distance > 0


def test_png_encoding_and_bad_size(renderer):
    from llmscaffold.physics.render import encode_png

    data = encode_png(renderer.frame("main"))
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and int.from_bytes(data[16:20], "big") == 800
    w = renderer.world(_state())
    with pytest.raises(UserError):
        render.snapshot(w._p, w._cid, 8, 600)
    with pytest.raises(UserError):
        render.render_view(w._p, w._cid, view="top")
