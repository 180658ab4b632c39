"""Video cost per frame at 640x480, 30 fps, software GL, split into render and encode.

    python bench/bench_video.py [--seconds 10] [--vessels 3]

Renders a synthetic fleet history (vessels on circles with their references and wakes) through
``usv_mj.rendering.render_video`` on the real CyberShip II scene (``usv_mj.scene.build_scene``),
in both quality modes, and then feeds ffmpeg the same number of frames alone to show the
encoder's own cost. Target: <= 15 ms a frame in total for ``quality="fast"``.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from usv_mj import rendering  # noqa: E402

BACKEND = rendering.select_backend()

import imageio_ffmpeg  # noqa: E402
import mujoco  # noqa: E402

_LOG_HZ = 100
_WIDTH, _HEIGHT, _FPS = 640, 480, 30
_TARGET_MS = 15.0
_CALIBRATION_REFERENCE_MS = 12.0  # the brief's measurement of _CALIBRATION_XML on this machine kind


def _model(n: int) -> mujoco.MjModel:
    from usv_mj import vessels
    from usv_mj.scene import SceneVessel, build_scene
    cs2 = vessels.get("cybership2")
    return build_scene([SceneVessel(name=f"usv{i}", definition=cs2, params=cs2.hull,
                                    actuators=cs2.actuator_names("generalized")) for i in range(n)])


def _history(model: mujoco.MjModel, n: int, seconds: float):
    t = np.arange(0.0, seconds + 1e-9, 1.0 / _LOG_HZ)
    q = np.zeros((len(t), model.nq))
    refs = {}
    for i in range(n):
        radius, phase = 6.0 + 2.0 * i, 2 * np.pi * i / n
        ang = 0.25 * t + phase
        adr = model.jnt_qposadr[model.joint(f"usv{i}_x").id]
        q[:, adr], q[:, adr + 1] = radius * np.cos(ang), radius * np.sin(ang)
        q[:, adr + 2] = np.angle(np.exp(1j * (ang + np.pi / 2)))
        th = np.linspace(0, 2 * np.pi, 400)
        refs[f"usv{i}"] = np.column_stack([radius * np.cos(th), radius * np.sin(th)])
    return t, q, refs


_CALIBRATION_XML = """<mujoco><visual><quality shadowsize="1024"/></visual><worldbody>
  <light pos="0 0 5" dir="0 0 -1"/><geom type="plane" size="10 10 .1" rgba=".2 .4 .6 1"/>
  <body><joint type="slide" axis="1 0 0"/><geom type="box" size=".6 .15 .1" pos="0 0 .1"/></body>
</worldbody></mujoco>"""


def _calibration_ms(frames: int = 60) -> float:
    """The brief's reference (box on a plane, 1024 shadow map, mujoco.Renderer), ms/frame.

    It was ~12 ms when the targets were set; scale this run's numbers by it to compare machines.
    """
    model = mujoco.MjModel.from_xml_string(_CALIBRATION_XML)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    with mujoco.Renderer(model, _HEIGHT, _WIDTH) as renderer:
        renderer.update_scene(data)
        renderer.render()
        times = []
        for _ in range(frames):
            start = time.perf_counter()
            renderer.update_scene(data)
            renderer.render()
            times.append(time.perf_counter() - start)
    return float(np.median(times)) * 1e3


def _encode_only(frames: int) -> float:
    """ms per frame to hand ffmpeg ``frames`` frames and wait for it (nothing else running)."""
    pixels = np.random.default_rng(0).integers(0, 255, (_HEIGHT, _WIDTH, 3), dtype=np.uint8)
    pixels[:, : _WIDTH // 2] = 90  # half flat, half noise: a pessimistic but finite load
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        gen = imageio_ffmpeg.write_frames(str(Path(tmp) / "enc.mp4"), (_WIDTH, _HEIGHT), fps=_FPS,
                                          codec="libx264", quality=None, macro_block_size=2,
                                          ffmpeg_log_level="error",
                                          output_params=list(rendering._ENCODER_PARAMS))
        gen.send(None)
        for k in range(frames):
            pixels[0, 0, 0] = k % 255
            gen.send(pixels)
        gen.close()
        return (time.perf_counter() - start) / frames * 1e3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--vessels", type=int, default=3)
    args = parser.parse_args()
    model = _model(args.vessels)
    t, q, refs = _history(model, args.vessels, args.seconds)
    print(f"backend {BACKEND}; {args.vessels} CyberShip II, {args.seconds:g} s of log at "
          f"{_LOG_HZ} Hz -> {_WIDTH}x{_HEIGHT} at {_FPS} fps; shadowsize "
          f"{model.vis.quality.shadowsize}, offsamples {model.vis.quality.offsamples}")
    print(f"{'quality':<8} {'camera':<11} {'frames':>6} {'render':>9} {'encode':>9} {'total':>9}"
          f"  (ms/frame; encode = time blocked on ffmpeg)")
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        for quality in ("fast", "high"):
            for camera in ("top", "chase:usv0"):
                r = rendering.render_video(model, t, q, Path(tmp) / "v.mp4", fps=_FPS,
                                           width=_WIDTH, height=_HEIGHT, camera=camera,
                                           references=refs, quality=quality)
                results[quality, camera] = r
                print(f"{quality:<8} {camera:<11} {r['frames']:>6} "
                      f"{r['render_seconds_per_frame'] * 1e3:>9.2f} "
                      f"{r['encode_seconds_per_frame'] * 1e3:>9.2f} "
                      f"{r['seconds_per_frame'] * 1e3:>9.2f}")
    calibration = _calibration_ms()
    print(f"calibration: the brief's reference scene renders at {calibration:.1f} ms/frame here "
          f"(~{_CALIBRATION_REFERENCE_MS:g} ms when the targets were set)")
    frames = results["fast", "top"]["frames"]
    print(f"encoder alone (libx264 {' '.join(rendering._ENCODER_PARAMS)}): "
          f"{_encode_only(frames):.2f} ms/frame")
    fast = results["fast", "top"]["seconds_per_frame"] * 1e3
    high = results["high", "top"]["seconds_per_frame"] * 1e3
    scaled = fast * _CALIBRATION_REFERENCE_MS / calibration
    print(f"fast/top total {fast:.2f} ms/frame here, {scaled:.2f} ms scaled to the reference "
          f"machine (target <= {_TARGET_MS:g}: {'met' if scaled <= _TARGET_MS else 'MISSED'}); "
          f"high/fast = {high / fast:.2f}x; video costs {fast * _FPS / 1e3:.2f} s per sim second")


if __name__ == "__main__":
    main()
