"""Snapshots: size, framing (objects in the middle, the whole arm, the table edge, a plain background), true
colours, the side view shows heights."""

from __future__ import annotations

import numpy as np
import pytest

from llmscaffold.core.base.types import Pose, SceneState, UserError, make_objects
from llmscaffold.physics import render
from llmscaffold.physics.scene import RGBA

TOP = 0.4


def _state() -> SceneState:
    objects = make_objects(["cube", "cube", "cube", "sphere"])  # red, green, blue cubes; purple sphere
    poses = [(0.6, -0.3, TOP + 0.025), (0.6, -0.3, TOP + 0.075), (0.9, 0.2, TOP + 0.025), (0.75, 0.35, TOP + 0.025)]
    return SceneState(objects=objects, poses=tuple(Pose(position=p) for p in poses))


@pytest.fixture(scope="module")
def renderer():
    from llmscaffold.evals.report.snapshots import Renderer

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


def test_main_view_is_800x600_with_objects_true_coloured(renderer):
    img = renderer.frame("main")
    assert img.shape == (600, 800, 3)
    for color in ("red", "green", "blue", "purple"):
        # a 5 cm object's lit faces, the red cube half hidden under the green one: 0.13-0.4% of the
        # picture with the whole arm in it (0.2-0.4% when the arm's upper links were cut off)
        assert _share(img, RGBA[color]) > 0.001, color


def _segmented(renderer) -> tuple[object, np.ndarray, np.ndarray, object]:
    """The world, the main view's body per pixel (-1: nothing), its RGB and its camera."""
    from llmscaffold.physics.render import frame, matrices, object_points

    w = renderer.world(_state())
    p, cid = w._p, w._cid
    cam = frame(object_points(p, cid), "main", 800 / 600)
    view, proj = matrices(p, cid, cam, 800 / 600)
    _, _, rgba, _, seg = p.getCameraImage(800, 600, view, proj, renderer=p.ER_TINY_RENDERER,
                                          flags=p.ER_SEGMENTATION_MASK_OBJECT_AND_LINKINDEX, physicsClientId=cid)
    seg = np.asarray(seg).reshape(600, 800)
    body = np.where(seg >= 0, seg & ((1 << 24) - 1), -1)  # the low 24 bits are the body, the rest the link
    return w, body, np.asarray(rgba, dtype=np.uint8).reshape(600, 800, 4)[:, :, :3], (view, proj)


def test_main_view_frames_objects_in_the_middle_and_the_whole_arm(renderer):
    w, body, rgb, (view, proj) = _segmented(renderer)
    ys, xs = np.nonzero(np.isin(body, w._bodies))
    box = (xs.max() - xs.min() + 1) * (ys.max() - ys.min() + 1) / body.size
    assert box >= 0.08, box  # the objects' box: 12% of the picture (the whole arm takes its height)
    assert abs((xs.max() + xs.min()) / 2 - 400) <= 40  # in the middle across
    robot = w.show_arm().body
    ys, xs = np.nonzero(body == robot)
    assert len(xs) > 0.01 * body.size
    # the whole arm: none of it touches the picture's edge
    assert xs.min() > 0 and ys.min() > 0 and xs.max() < 799 and ys.max() < 599
    p, cid = w._p, w._cid
    m = np.asarray(proj).reshape(4, 4).T @ np.asarray(view).reshape(4, 4).T
    for link in range(p.getNumJoints(robot, physicsClientId=cid)):
        q = m @ np.array([*p.getLinkState(robot, link, physicsClientId=cid)[4], 1.0])
        assert np.all(np.abs(q[:2] / q[3]) < 0.95), link  # every link's origin inside the picture
    table = np.nonzero((body == w._table).any(axis=1))[0]
    assert table.min() > 100  # the table's far edge is in the picture, background above it
    background = rgb[body < 0]
    assert len(background) > 0.2 * body.size and (background == background[0]).all()  # plain: no checkerboard


def test_arm_points_are_the_arm_at_home(renderer):
    from llmscaffold.physics.render import ARM_POINTS

    w = renderer.world(_state())
    p, cid, robot = w._p, w._cid, w.show_arm().body
    links = [p.getLinkState(robot, j, physicsClientId=cid)[4] for j in range(p.getNumJoints(robot, physicsClientId=cid))]
    for link in links:  # each link's origin within 5 cm of a framed point (the fingers beside the hand)
        assert min(np.linalg.norm(np.subtract(link, a)) for a in ARM_POINTS) < 0.05, link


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
