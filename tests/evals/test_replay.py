"""Replays: GIF and MP4 of a recorded session, captioned, through the CLI; bad input gets one line."""

from __future__ import annotations

import pytest

from llmscaffold.core.cli.main import main

iio = pytest.importorskip("imageio.v3")


@pytest.fixture(scope="module")
def db(tmp_path_factory):
    path = tmp_path_factory.mktemp("replay") / "r.db"
    assert main(["run", "--objects", "3 cubes", "--policy", "oracle", "--mode", "symbolic", "--sessions", "2",
                 "--steps", "2", "--seed", "1", "--db", str(path)]) == 0
    return path


def test_gif_has_before_and_after_frames_with_captions(db, tmp_path, capsys):
    out = tmp_path / "s.gif"
    assert main(["replay", "--db", str(db), "--session", "1", "--out", str(out), "--size", "320x240"]) == 0
    printed, err = capsys.readouterr()
    assert "session 1, 2 steps" in printed
    assert "\r" not in err + printed and "%|" not in err and "picture/s" not in err  # no progress bar off a terminal
    frames = iio.imread(out, index=None)
    assert frames.shape[1:] == (240 + 64, 320, 3)
    assert len(frames) >= 4  # before and after of each step (repeats merged by the encoder)
    band = frames[0][240:]
    assert band.max() > 200 and band.mean() < 80  # light text on the dark caption band
    assert frames[0][:240].std() > 10  # a scene, not a blank


def test_mp4_through_ffmpeg(db, tmp_path):
    pytest.importorskip("imageio_ffmpeg")
    out = tmp_path / "s.mp4"
    assert main(["replay", "--db", str(db), "--out", str(out), "--size", "320x240"]) == 0
    assert out.stat().st_size > 1000 and out.read_bytes()[4:8] == b"ftyp"


def test_arm_mode_reenacts_the_motion(tmp_path):
    path = tmp_path / "a.db"
    assert main(["run", "--objects", "2 cubes", "--policy", "oracle", "--mode", "arm", "--sessions", "1",
                 "--steps", "1", "--seed", "2", "--db", str(path)]) == 0
    from llmscaffold.core.store import RunStore
    from llmscaffold.evals.report.replay import replay

    with RunStore(path) as store:
        run_id = store.runs()[-1].run_id
        done = replay(store, run_id, 0, tmp_path / "a.gif", (160, 120), workers=1)
        two = replay(store, run_id, 0, tmp_path / "b.gif", (160, 120), workers=2)
    assert done.motion_steps == 1 and done.frames == 2 * 12 + 5 and done.pictures == 2 + 5
    # two rendering processes write the very same file as one
    assert two.workers == 2 and (tmp_path / "b.gif").read_bytes() == (tmp_path / "a.gif").read_bytes()


@pytest.mark.parametrize("argv, message", [
    (["--session", "9", "--out", "x.gif"], "has no session 9"),
    (["--out", "x.avi"], "must end in .gif or .mp4"),
    (["--out", "x.gif", "--size", "10x10"], "--size"),
])
def test_bad_input_is_one_line(db, capsys, argv, message):
    assert main(["replay", "--db", str(db), *argv]) == 2
    assert message in capsys.readouterr().err


def test_show_arm_loads_the_arm_once_into_a_rebuilt_world():
    from llmscaffold.core.base.types import WorldConfig, make_objects
    from llmscaffold.physics import World

    world = World(WorldConfig(objects=make_objects(["cube"] * 2)))
    try:
        world.reset(0)
        n = world._p.getNumBodies(physicsClientId=world._cid)
        arm = world.show_arm()
        assert world.show_arm() is arm and world._p.getNumBodies(physicsClientId=world._cid) == n + 1
        world.load(world.state())  # a rebuilt scene holds no arm until shown again
        assert world.show_arm() is not arm
    finally:
        world.close()
