"""Offscreen video of a run, from its state history (live runs and ``replay`` share this path).

``render_video`` takes ``qpos`` sampled at the log rate, interpolates it to the video rate
(linear; hinge angles unwrapped first, quaternions renormalised), renders each frame offscreen
with MuJoCo, draws the reference trajectories, each vessel's wake and the sim time on top, and
pipes the frames to ffmpeg (from ``imageio-ffmpeg``) as H.264 ``yuv420p`` MP4. ``render_log``
does the same from an MCAP log.

Backends: no GPU is needed. :func:`select_backend` picks EGL (Mesa's llvmpipe when there is no
GPU) if a probe in a subprocess can make a context, else OSMesa; a ``MUJOCO_GL`` set by the
user is respected. The package's names load on first use (a run without video imports it and
needs none of them); the first one chooses the backend, before anything in it imports ``mujoco``
if that was not imported yet. Software rendering costs ~12 ms a 640x480 frame with ``<quality
shadowsize="1024"/>`` and ~35 ms with MuJoCo's default 4096, so scenes meant for video should
set it.

Modules, in the order a frame is made:

- :mod:`~usv_mj.rendering.backend`: the offscreen GL backend (EGL or OSMesa)
- :mod:`~usv_mj.rendering.timebase`: frame times, ``qpos`` interpolated to them
- :mod:`~usv_mj.rendering.cameras`: top-down, chase and the model's cameras
- :mod:`~usv_mj.rendering.overlays`: reference lines and wakes
- :mod:`~usv_mj.rendering.sea`: the water plane kept under the camera
- :mod:`~usv_mj.rendering.sea_surface`: a run with waves: the logged elevation field as a
  height field under the camera, re-uploaded every frame
- :mod:`~usv_mj.rendering.frames`: one GL context, ``qpos`` in, pixels out
- :mod:`~usv_mj.rendering.label`: the sim-time label
- :mod:`~usv_mj.rendering.video`: :func:`render_video`, frames encoded to MP4
- :mod:`~usv_mj.rendering.log_source`: :func:`render_log`, the same from a log
"""
# The rest on first use (``usv-mj run`` without --video imports this package and needs none of it).
_LAZY = {"select_backend": "backend", "draw_label": "label", "qpos_from_log": "log_source", "references_from_log": "log_source",
         "render_log": "log_source", "frame_times": "timebase", "interpolate_qpos": "timebase",
         "ENCODER_PARAMS": "video", "_ENCODER_PARAMS": "video", "render_video": "video"}


def __getattr__(name: str):
    if name not in _LAZY:
        raise AttributeError(f"module 'usv_mj.rendering' has no attribute {name!r}")
    import importlib  # noqa: PLC0415
    importlib.import_module("usv_mj.rendering.backend")  # first: chooses the backend before mujoco loads
    value = getattr(importlib.import_module(f"usv_mj.rendering.{_LAZY[name]}"), name.lstrip("_"))
    globals()[name] = value  # _ENCODER_PARAMS: the name bench/bench_video.py reads
    return value


__all__ = ["select_backend", "render_video", "render_log", "qpos_from_log",
           "references_from_log", "frame_times", "interpolate_qpos", "draw_label",
           "ENCODER_PARAMS"]
