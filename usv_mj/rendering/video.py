"""The MP4: frames rendered offscreen, labelled with the sim time and piped to ffmpeg."""
from __future__ import annotations

import os
import time
from collections.abc import Callable
from os import PathLike

import imageio_ffmpeg
import mujoco
import numpy as np

from usv_mj.rendering.backend import select_backend
from usv_mj.rendering.cameras import make_camera, vessel_body_ids
from usv_mj.rendering.frames import FrameRenderer
from usv_mj.rendering.label import draw_label
from usv_mj.rendering.timebase import frame_times, interpolate_qpos

QUALITIES = ("fast", "high")
# x264 at "veryfast" keeps up with software rendering; vflip because GL rows are bottom-up.
ENCODER_PARAMS = ["-preset", "veryfast", "-crf", "23", "-vf", "vflip"]


def render_video(model: mujoco.MjModel, times: np.ndarray, qpos: np.ndarray,
                 out_path: str | PathLike, *, fps: float = 30, width: int = 640,
                 height: int = 480, camera: str = "top",
                 references: dict[str, np.ndarray] | None = None, wake_seconds: float = 5.0,
                 vessel_bodies: list[str] | None = None, progress: Callable[[int, int], object] | None = None,
                 quality: str = "fast", annotate: bool = True, sea=None) -> dict:
    """Render ``qpos`` history to an H.264 MP4 at ``fps``.

    Args:
        model: the scene's model; ``vis.global_.offwidth/offheight`` (raised to the frame size
            if smaller) and ``vis.quality.offsamples`` are changed while rendering, then restored.
        times: ``(T,)`` sample times [s], non-decreasing (the log rate, not the physics rate).
        qpos: ``(T, model.nq)`` generalised positions at ``times``.
        out_path: ``.mp4`` file to write.
        fps: video frame rate [1/s]; frames are interpolated at ``times[0] + k / fps``.
        width, height: frame size [px]; rounded up to even numbers (yuv420p needs it).
        camera: ``"top"`` (fits the fleet), ``"chase:<vessel>"`` or a camera name of the model.
        references: name -> ``(N, 2)`` world ``x, y`` [m], drawn as lines.
        wake_seconds: length of each vessel's drawn track [s] (0 disables it).
        vessel_bodies: body names of the vessels; default: bodies with a joint ``<name>_x``.
        progress: called as ``progress(frames_done, frames_total)`` after each frame.
        quality: ``"fast"`` (default): no shadows, reflections or multisampling, each of which
            costs about as much as the rest of a frame in software GL, and no skybox under the
            top camera, which cannot see it (``bench/bench_video.py`` prints both modes);
            ``"high"``: the model's own shadow, reflectance and ``vis.quality.offsamples``.
        annotate: vessel names, a key for the line colours and, under the top camera, a scale
            bar (:mod:`~usv_mj.rendering.annotations`). The water plane always follows the
            camera (:mod:`~usv_mj.rendering.sea`).
        sea: the run's waves (:class:`usv_mj.recording.sea.SeaComponents`), drawn as the surface
            of :mod:`~usv_mj.rendering.sea_surface`; ``None`` (flat sea): the plane.

    Returns:
        ``{"frames", "backend", "seconds_per_frame", "render_seconds_per_frame",
        "encode_seconds_per_frame", "width", "height", "fps", "path"}``; the per-frame times are
        wall-clock, ``render`` = scene update + GL render + read-back, ``encode`` = time blocked
        handing frames to ffmpeg and waiting for it to finish.
    """
    backend = select_backend()
    if quality not in QUALITIES:
        raise ValueError(f"quality must be one of {QUALITIES}, got {quality!r}")
    width, height = int(width) + int(width) % 2, int(height) + int(height) % 2
    times = np.asarray(times, dtype=float).ravel()
    if times.size == 0:
        raise ValueError("times is empty: nothing to render")
    t_frames = frame_times(times, fps)
    q_frames = interpolate_qpos(model, times, qpos, t_frames)
    bodies = vessel_body_ids(model, vessel_bodies)
    cam = make_camera(model, camera, bodies, width / height)
    n_frames = len(t_frames)
    start = time.perf_counter()
    with FrameRenderer(model, backend, width, height, cam, bodies, quality == "fast",
                       references, round(wake_seconds * fps), n_frames, annotate=annotate,
                       wake_seconds=wake_seconds, surface=_surface(model, sea)) as frames:
        render_s, encode_s = _encode(frames, t_frames, q_frames, out_path, (width, height), fps,
                                     progress)
    total = time.perf_counter() - start
    return {"frames": n_frames, "backend": backend, "seconds_per_frame": total / n_frames,
            "render_seconds_per_frame": render_s / n_frames,
            "encode_seconds_per_frame": encode_s / n_frames,
            "width": width, "height": height, "fps": fps, "path": os.fspath(out_path)}


def _encode(frames: FrameRenderer, t_frames: np.ndarray, q_frames: np.ndarray,
            out_path: str | PathLike, size: tuple[int, int], fps: float,
            progress: Callable[[int, int], object] | None) -> tuple[float, float]:
    """Render, label and encode every frame; (render, encode) wall-clock seconds in total."""
    render_s = encode_s = 0.0
    writer = imageio_ffmpeg.write_frames(
        os.fspath(out_path), size, fps=fps, codec="libx264",
        pix_fmt_in="rgb24", pix_fmt_out="yuv420p", quality=None, macro_block_size=2,
        ffmpeg_log_level="error", output_params=list(ENCODER_PARAMS))
    n_frames = len(t_frames)
    try:
        writer.send(None)
        for k in range(n_frames):
            t0 = time.perf_counter()
            pixels = frames.render(k, q_frames[k], 1.0 / fps, float(t_frames[k]))
            draw_label(pixels[::-1], f"t = {t_frames[k]:.2f} s")
            t1 = time.perf_counter()
            writer.send(pixels)
            render_s += t1 - t0
            encode_s += time.perf_counter() - t1
            if progress is not None:
                progress(k + 1, n_frames)
    finally:
        t2 = time.perf_counter()
        writer.close()  # waits for ffmpeg to finish the file
        encode_s += time.perf_counter() - t2
    return render_s, encode_s


def _surface(model: mujoco.MjModel, sea):
    """The displaced sea surface of ``sea`` (None on a flat sea)."""
    if sea is None:
        return None
    from usv_mj.rendering.sea_surface import SeaSurface  # noqa: PLC0415
    return SeaSurface(model, sea)
