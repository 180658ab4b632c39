"""A video worth watching: water in every frame wherever the fleet goes, names, a key, a scale bar."""
from __future__ import annotations

import imageio_ffmpeg
import mujoco
import numpy as np
import pytest

from usv_mj import cli, rendering
from usv_mj import scenario as scenarios
from usv_mj.compose import compose
from usv_mj.rendering import annotations, sea

rendering.select_backend()

_W, _H, _FPS = 320, 240, 4
_DARK = 30             # a channel maximum below this is "black" (the water is ~(28, 79, 117))
_MAX_DARK_FRACTION = 0.2  # of a frame's pixels; measured <= 0.01 with the sea, ~1.0 past the old plane
_VESSELS = ["usv0", "usv1", "usv2"]


@pytest.fixture(scope="module")
def model():
    return compose(scenarios.load("paper_fig13_15_formation")).plant.model


def _far_fleet(model, seconds=10.0):
    """The three hulls drifting out to 250 m from the origin in three directions (a fleet 450 m
    wide at the end: the top camera zooms out past the scene's 500 m plane), 10 Hz samples."""
    t = np.linspace(0.0, seconds, int(seconds * 10) + 1)
    qpos = np.tile(model.qpos0, (len(t), 1))
    ends = np.array([[0.0, 250.0], [250.0, 0.0], [-180.0, -180.0]])
    for i, name in enumerate(_VESSELS):
        adr = [model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"{name}_{j}")]
               for j in ("x", "y", "yaw")]
        ramp = np.clip(t / (0.5 * seconds), 0.0, 1.0)[:, None]
        qpos[:, adr[:2]] = ramp * ends[i]
        qpos[:, adr[2]] = np.arctan2(ends[i, 1], ends[i, 0])
    return t, qpos


def _frames(path):
    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    w, h = meta["size"]
    return [np.frombuffer(f, np.uint8).reshape(h, w, 3) for f in reader]


def _dark_fraction(frame) -> float:
    return float((frame.max(axis=2) < _DARK).mean())


@pytest.mark.parametrize("camera", ["top", "chase:usv1"])
def test_water_covers_every_frame_far_from_the_origin(model, tmp_path, camera):
    t, qpos = _far_fleet(model)
    out = tmp_path / "far.mp4"
    rendering.render_video(model, t, qpos, out, fps=_FPS, width=_W, height=_H, camera=camera,
                           vessel_bodies=_VESSELS)
    frames = _frames(out)
    assert len(frames) == int(t[-1] * _FPS) + 1
    dark = [_dark_fraction(f) for f in frames]
    assert max(dark) < _MAX_DARK_FRACTION, dark
    blue = frames[-1][..., 2].astype(int) - frames[-1][..., 0]
    assert np.median(blue) > 40  # the sea (blue >> red), not a grey void


def test_sea_follows_the_camera_by_whole_tiles(model):
    water = sea.Sea(model)
    assert water.geom >= 0 and water.tile == pytest.approx(8.0)  # scene.xml: texrepeat 0.125 per m
    scn = mujoco.MjvScene(model, maxgeom=model.ngeom + 10)
    data = mujoco.MjData(model)
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = (251.0, -3.9, 0.0)
    cam.distance = 2000.0
    mujoco.mj_forward(model, data)
    mujoco.mjv_updateScene(model, data, mujoco.MjvOption(), None, cam, mujoco.mjtCatBit.mjCAT_ALL, scn)
    water.place(scn, cam, 4 / 3)
    geom = next(scn.geoms[i] for i in range(scn.ngeom) if scn.geoms[i].objid == water.geom
                and scn.geoms[i].objtype == mujoco.mjtObj.mjOBJ_GEOM)
    np.testing.assert_array_equal(geom.pos[:2], [248.0, 0.0])  # nearest multiples of 8 m
    visible = 2000.0 * water.tan_half_fovy * 4 / 3
    assert geom.size[0] >= visible and geom.size[1] >= visible
    assert model.geom_size[water.geom, 0] == 500.0  # the model itself is untouched


def test_annotations_names_key_and_scale_bar(model, tmp_path):
    t, qpos = _far_fleet(model, seconds=1.0)
    qpos[:] = qpos[0]  # all at the origin: a close-up
    refs = {"usv0": np.column_stack([np.linspace(-3, 3, 20), np.zeros(20)])}
    bare, annotated = tmp_path / "bare.mp4", tmp_path / "annotated.mp4"
    for path, annotate in ((bare, False), (annotated, True)):
        rendering.render_video(model, t, qpos, path, fps=_FPS, width=_W, height=_H, references=refs,
                               vessel_bodies=_VESSELS, annotate=annotate)
    a, b = _frames(bare)[-1].astype(int), _frames(annotated)[-1].astype(int)
    changed = np.abs(a - b).max(axis=2) > 40
    assert changed[-40:, :90].mean() > 0.05     # the key, bottom left
    assert changed[-30:, -140:].mean() > 0.02   # the scale bar, bottom right
    assert changed[60:-40, 60:-60].any()       # the names, over the hulls


def test_nice_lengths_and_key_entries():
    assert [annotations.nice_length(x) for x in (0.7, 1.4, 2.6, 6.0, 140.0)] == [0.5, 1.0, 2.0, 5.0, 100.0]
    assert [e[0] for e in annotations.key_entries(True, 5.0)] == ["reference (eta_d)", "wake (last 5 s)"]
    assert annotations.key_entries(False, 0.0) == []


@pytest.mark.slow
def test_a_120_s_formation_video_shows_water_in_every_frame(tmp_path):
    out = tmp_path / "run"
    assert cli.main(["run", "paper_fig13_15_formation", "--out", str(out), "--duration", "120", "--quiet"]) == 0
    video = tmp_path / "formation.mp4"
    assert cli.main(["replay", str(out / "run.mcap"), "--video", str(video), "--fps", "1",
                     "--width", str(_W), "--height", str(_H)]) == 0
    frames = _frames(video)
    assert len(frames) == 121
    dark = [_dark_fraction(f) for f in frames]
    assert max(dark) < _MAX_DARK_FRACTION, dark
