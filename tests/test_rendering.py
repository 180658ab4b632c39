"""Offscreen video: backend choice, interpolation, framing, and an MP4 that decodes as expected."""
from __future__ import annotations

import math
import os

import imageio_ffmpeg
import numpy as np
import pytest

from usv_mj import rendering
from usv_mj.rendering import backend as gl_backend

rendering.select_backend()  # before any GL context exists in this process

import mujoco  # noqa: E402

_W, _H = 320, 240
_FPS = 30
_LOG_HZ = 100
_DURATION_S = 2.0
_N_FRAMES = int(_DURATION_S * _FPS) + 1
# A hull pixel: red (vessel "red") or yellow (vessel "gold") however lit; the water is blue.
_RGBA = {"red": "0.95 0.1 0.1 1", "gold": "0.95 0.85 0.1 1"}


def _vessel(name: str) -> str:
    return f"""
    <body name="{name}">
      <joint name="{name}_x" type="slide" axis="1 0 0"/>
      <joint name="{name}_y" type="slide" axis="0 1 0"/>
      <joint name="{name}_yaw" type="hinge" axis="0 0 1"/>
      <geom type="box" size="0.63 0.15 0.1" pos="0 0 0.1" rgba="{_RGBA[name]}"/>
    </body>"""


_XML = f"""
<mujoco model="render_test">
  <visual><quality shadowsize="1024"/></visual>
  <worldbody>
    <light pos="0 0 30" dir="0 0 -1" directional="true"/>
    <geom name="water" type="plane" size="200 200 0.1" rgba="0.1 0.3 0.6 1"/>
    <camera name="overview" pos="0 -12 10" xyaxes="1 0 0 0 0.64 0.77"/>
    {_vessel("red")}{_vessel("gold")}
  </worldbody>
</mujoco>"""


@pytest.fixture(scope="module")
def model():
    return mujoco.MjModel.from_xml_string(_XML)


def _history(model):
    """"red" circles the origin (heading wrapping through +-pi); "gold" runs away along +x."""
    t = np.arange(0.0, _DURATION_S + 1e-9, 1.0 / _LOG_HZ)
    q = np.zeros((len(t), model.nq))
    ang = 1.5 * t
    q[:, 0], q[:, 1] = 4 * np.cos(ang), 4 * np.sin(ang)
    q[:, 2] = np.angle(np.exp(1j * (ang + np.pi / 2)))  # wrapped to (-pi, pi]
    q[:, 3] = 2.0 + 12.0 * t  # 12 m/s: the top camera must zoom out to keep both
    return t, q


def _frames(path):
    gen = imageio_ffmpeg.read_frames(path)
    meta = next(gen)
    w, h = meta["size"]
    frames = np.stack([np.frombuffer(f, np.uint8).reshape(h, w, 3) for f in gen])
    return meta, frames


def _count(frame: np.ndarray, colour: str) -> int:
    return int(np.sum(_mask(frame, colour)))


def _mask(frame: np.ndarray, colour: str) -> np.ndarray:
    r, g, b = (frame[..., i].astype(int) for i in range(3))
    if colour == "red":
        return (r > 120) & (r > g + 60) & (r > b + 60)
    return (r > 150) & (g > 130) & (b < g - 60)


@pytest.fixture(scope="module")
def top_video(model, tmp_path_factory):
    path = tmp_path_factory.mktemp("video") / "top.mp4"
    t, q = _history(model)
    ref = {"red": np.column_stack([4 * np.cos(np.linspace(0, 2 * np.pi, 200)),
                                   4 * np.sin(np.linspace(0, 2 * np.pi, 200))])}
    result = rendering.render_video(model, t, q, path, fps=_FPS, width=_W, height=_H,
                                    camera="top", references=ref)
    return result, *_frames(path)


def test_select_backend_sets_mujoco_gl():
    backend = rendering.select_backend()
    assert backend == os.environ["MUJOCO_GL"]
    assert backend in ("egl", "osmesa", "glfw")


def test_backend_falls_back_to_osmesa_and_respects_the_user(monkeypatch):
    monkeypatch.setattr(gl_backend, "_selected_backend", None)
    monkeypatch.setattr(gl_backend, "_install_gl_context", lambda backend: None)
    monkeypatch.setattr(gl_backend, "_probe", lambda backend: backend == "osmesa")
    monkeypatch.delenv("MUJOCO_GL", raising=False)
    assert rendering.select_backend() == "osmesa" == os.environ["MUJOCO_GL"]
    monkeypatch.setattr(gl_backend, "_selected_backend", None)
    monkeypatch.setattr(gl_backend, "_probe", lambda backend: True)
    monkeypatch.delenv("MUJOCO_GL")
    assert rendering.select_backend() == "egl"  # EGL first when it works
    monkeypatch.setenv("MUJOCO_GL", "OSMesa ")
    assert rendering.select_backend() == "osmesa"  # a user's choice wins, normalised


def test_frame_times_are_at_the_video_rate():
    t = rendering.frame_times(np.array([1.0, 1.5, 3.0]), 30)
    assert len(t) == 61 and t[0] == 1.0 and t[-1] == pytest.approx(3.0)
    np.testing.assert_allclose(np.diff(t), 1 / 30, rtol=1e-12)


def test_interpolation_unwraps_heading(model):
    times = np.array([0.0, 1.0])
    qpos = np.zeros((2, model.nq))
    qpos[:, 0] = [0.0, 2.0]
    qpos[:, 2] = [math.pi - 0.1, -math.pi + 0.1]  # 0.2 rad turn through +-pi
    mid = rendering.interpolate_qpos(model, times, qpos, np.array([0.5, 0.25]))
    assert mid[0, 0] == pytest.approx(1.0) and mid[1, 0] == pytest.approx(0.5)
    assert math.cos(mid[0, 2]) == pytest.approx(-1.0, abs=1e-12)  # through pi, not through 0
    assert mid[1, 2] == pytest.approx(math.pi - 0.05)
    with pytest.raises(ValueError, match=r"expected \(2, 6\)"):
        rendering.interpolate_qpos(model, times, qpos[:, :3], np.array([0.5]))


def test_video_decodes_with_expected_frames_and_codec(top_video):
    result, meta, frames = top_video
    assert result["frames"] == _N_FRAMES == len(frames)
    assert meta["size"] == (_W, _H) and frames.shape[1:] == (_H, _W, 3)
    assert meta["codec"] == "h264" and meta["pix_fmt"].startswith("yuv420p")
    assert meta["fps"] == pytest.approx(_FPS)
    assert result["backend"] == rendering.select_backend()
    assert 0 < result["render_seconds_per_frame"] < result["seconds_per_frame"]


def test_frames_are_not_blank_and_change(top_video):
    _, _, frames = top_video
    assert all(f.std() > 10 for f in frames[::10])
    diffs = np.abs(np.diff(frames[::15].astype(int), axis=0)).mean(axis=(1, 2, 3))
    assert np.all(diffs > 1.0)


def test_top_camera_keeps_the_whole_fleet_in_frame(top_video):
    _, _, frames = top_video
    for frame in frames[::6]:
        assert _count(frame, "red") > 5 and _count(frame, "gold") > 5
    # The fleet spreads from 6 m to ~30 m: the camera zooms out, so the hulls shrink.
    assert _count(frames[-1], "red") < 0.5 * _count(frames[0], "red")


def test_time_label_is_drawn(top_video):
    _, _, frames = top_video
    label = frames[:, 8:30, 8:120]
    assert np.all(label.max(axis=(1, 2, 3)) > 200)  # white dots on the dark box
    assert not np.array_equal(label[0], label[-1])  # "t = 0.00 s" vs "t = 2.00 s"


def test_chase_camera_and_wake(model, tmp_path):
    t, q = _history(model)
    out = {}
    for wake in (0.0, 5.0):
        path = tmp_path / f"chase_{wake}.mp4"
        rendering.render_video(model, t[:101], q[:101], path, fps=_FPS, width=_W, height=_H,
                               camera="chase:red", wake_seconds=wake, annotate=False)  # the key names the wake
        _, out[wake] = _frames(path)
    for frame in out[5.0][::5]:  # the chased hull stays near the lower middle of the frame
        ys, xs = np.nonzero(_mask(frame, "red"))
        assert len(xs) > 50
        assert abs(xs.mean() - _W / 2) < _W / 4 and ys.mean() > _H / 3
    # No track yet at t = 0 (equal up to H.264: its rate control looks ahead at later frames).
    assert np.abs(out[5.0][0].astype(int) - out[0.0][0]).mean() < 2.0
    assert np.abs(out[5.0][-1].astype(int) - out[0.0][-1]).max() > 100  # the wake is drawn


def test_fixed_camera_and_odd_size(model, tmp_path):
    t, q = _history(model)
    path = tmp_path / "fixed.mp4"
    calls = []
    result = rendering.render_video(model, t[:31], q[:31], path, fps=10, width=161, height=99,
                                    camera="overview", progress=lambda k, n: calls.append((k, n)))
    meta, frames = _frames(path)
    assert calls == [(1, 4), (2, 4), (3, 4), (4, 4)]
    assert (result["width"], result["height"]) == meta["size"] == (162, 100)
    assert len(frames) == 4 and _count(frames[0], "red") > 0


def test_unknown_camera_names_the_choices(model, tmp_path):
    t, q = _history(model)
    with pytest.raises(ValueError, match=r"one of the model's cameras \['overview'\]"):
        rendering.render_video(model, t, q, tmp_path / "x.mp4", camera="nope")
    with pytest.raises(ValueError, match="no body named 'blue'"):
        rendering.render_video(model, t, q, tmp_path / "x.mp4", camera="chase:blue")
    assert not (tmp_path / "x.mp4").exists()


def test_draw_label_writes_only_inside_its_box():
    image = np.full((40, 200, 3), 100, np.uint8)
    rendering.draw_label(image, "t = 1.5 s", scale=2, margin=4)
    assert image.max() == 255
    assert np.all(image[30:] == 100) and np.all(image[:, 80:] == 100)


def test_qpos_from_log_fills_each_vessels_joints(model):
    t = np.array([0.0, 0.1, 0.2])
    gold = np.arange(9.0).reshape(3, 3)
    data = {"gold": {"t": t, "eta": gold},
            "red": {"t": t, "eta": -gold, "eta_d": gold + 0.5}}
    times, qpos = rendering.qpos_from_log(model, data)
    np.testing.assert_array_equal(times, t)
    adr = {name: model.jnt_qposadr[model.joint(f"{name}_x").id] for name in data}
    np.testing.assert_array_equal(qpos[:, adr["gold"]:adr["gold"] + 3], gold)
    np.testing.assert_array_equal(qpos[:, adr["red"]:adr["red"] + 3], -gold)
    refs = rendering.references_from_log(data)
    assert list(refs) == ["red"]
    np.testing.assert_array_equal(refs["red"], gold[:, :2] + 0.5)
