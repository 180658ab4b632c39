"""Offscreen video of a run, from its state history (live runs and ``replay`` share this path).

``render_video`` takes ``qpos`` sampled at the log rate, interpolates it to the video rate
(linear; hinge angles unwrapped first, quaternions renormalised), renders each frame offscreen
with MuJoCo, draws the reference trajectories, each vessel's wake and the sim time on top, and
pipes the frames to ffmpeg (from ``imageio-ffmpeg``) as H.264 ``yuv420p`` MP4.

Backends: no GPU is needed. :func:`select_backend` picks EGL (Mesa's llvmpipe when there is no
GPU) if a probe in a subprocess can make a context, else OSMesa; a ``MUJOCO_GL`` set by the
user is respected. The GL context class is imported from ``mujoco.egl`` / ``mujoco.osmesa``
directly, so it does not matter whether ``mujoco`` was imported before the backend was chosen;
what matters is that no GL context (nor ``import OpenGL``) exists yet for another platform.
Software rendering costs ~12 ms a 640x480 frame with ``<quality shadowsize="1024"/>`` and ~35 ms
with MuJoCo's default 4096, so scenes meant for video should set it.
"""
from __future__ import annotations

import importlib
import math
import os
import subprocess
import sys
import time
from collections.abc import Callable
from os import PathLike

import imageio_ffmpeg
import numpy as np

__all__ = ["select_backend", "render_video", "frame_times", "interpolate_qpos", "draw_label"]

_BACKENDS = ("egl", "osmesa")
_PROBE_TIMEOUT_S = 60.0
_PROBE = (
    "import mujoco\n"
    "ctx = mujoco.GLContext(16, 16)\n"
    "ctx.make_current()\n"
    "mujoco.MjrContext(mujoco.MjModel.from_xml_string('<mujoco/>'), 100)\n"
)
_selected_backend: str | None = None

# Camera framing.
_TOP_MARGIN = 1.3             # frame 30 % more than the fleet's bounding box
_TOP_MIN_HALF_SPAN_M = 3.0    # never zoom in closer than +-3 m (CyberShip II is 1.255 m long)
_TOP_TAU_GROW_S = 0.15        # zoom out fast, so that no vessel leaves the frame ...
_TOP_TAU_SHRINK_S = 1.5       # ... and zoom in slowly, so that the view does not pump
_TOP_TAU_CENTER_S = 0.3
_CHASE_ELEVATION_DEG = -20.0
_CHASE_TAU_HEADING_S = 0.5
_CHASE_DISTANCE_HULLS = 4.0   # chase camera distance, in hull bounding diameters
# Overlays, above the water plane at z = 0; the wake above the reference it may coincide with.
# Software GL pays ~10 us per user geom, so lines are simplified (Ramer-Douglas-Peucker).
_REFERENCE_RGBA = (0.1, 0.9, 0.3, 0.9)
_WAKE_RGBA = (0.95, 0.97, 1.0, 0.9)
_REFERENCE_WIDTH_PX = 2.0
_WAKE_WIDTH_PX = 3.0
_REFERENCE_Z_M = 0.02
_WAKE_Z_M = 0.04
_REFERENCE_TOLERANCE = 1e-3    # RDP tolerance, as a fraction of the reference's bbox diagonal
_MAX_REFERENCE_SEGMENTS = 400  # per reference, after simplification
_MAX_WAKE_SEGMENTS = 30        # per vessel
# Sim-time label: a 3x5 bitmap font drawn into the frame (no font dependency, ~0.1 ms).
_LABEL_SCALE = 4               # pixels per font dot
_LABEL_MARGIN_PX = 8
_EXTRA_GEOMS = 4000
_QUALITIES = ("fast", "high")
_IDENTITY_MAT = np.eye(3).ravel()
# x264 at "veryfast" keeps up with software rendering; vflip because GL rows are bottom-up.
_ENCODER_PARAMS = ["-preset", "veryfast", "-crf", "23", "-vf", "vflip"]


def _probe(backend: str) -> bool:
    """Can ``backend`` make a GL context? Tried in a subprocess: a driver may abort the process."""
    env = {**os.environ, "MUJOCO_GL": backend, "PYOPENGL_PLATFORM": backend}
    try:
        result = subprocess.run([sys.executable, "-c", _PROBE], env=env, capture_output=True,
                                timeout=_PROBE_TIMEOUT_S, check=False)
    except (OSError, subprocess.TimeoutExpired):
        return False
    return result.returncode == 0


def select_backend() -> str:
    """Choose the offscreen GL backend, set ``MUJOCO_GL`` (and ``PYOPENGL_PLATFORM``); return it.

    A non-empty ``MUJOCO_GL`` in the environment is respected as is. Otherwise ``"egl"`` if a
    subprocess can create an EGL context and an ``MjrContext``, else ``"osmesa"``. The result is
    cached for the process. Call it before any GL context exists (before ``import OpenGL``);
    importing this module calls it when ``MUJOCO_GL`` is unset and ``mujoco`` is not imported.
    If ``mujoco`` was imported first, its ``GLContext`` is re-pointed at the chosen backend.
    """
    global _selected_backend
    user = os.environ.get("MUJOCO_GL", "").strip().lower()
    if user:
        _selected_backend = user
    elif _selected_backend is None:
        _selected_backend = next((b for b in _BACKENDS if _probe(b)), "osmesa")
        os.environ["MUJOCO_GL"] = _selected_backend
    if _selected_backend in _BACKENDS and "OpenGL" not in sys.modules:
        os.environ.setdefault("PYOPENGL_PLATFORM", _selected_backend)
    _install_gl_context(_selected_backend)
    return _selected_backend


def _install_gl_context(backend: str) -> None:
    """Point ``mujoco.GLContext`` (used by ``mujoco.Renderer``) at ``backend``'s context.

    ``import mujoco`` picks its GL context class once, from ``MUJOCO_GL`` at import time; when
    ``mujoco`` was imported before the backend was chosen, that class is GLFW's, which cannot
    work headless. Nothing is changed if ``mujoco`` is not imported yet.
    """
    if "mujoco" not in sys.modules or backend not in _BACKENDS:
        return
    try:
        cls = _gl_context_class(backend)
        classic = importlib.import_module("mujoco.rendering.classic.gl_context")
    except ImportError:
        return
    sys.modules["mujoco"].GLContext = cls
    classic.GLContext = cls


def _gl_context_class(backend: str):
    if backend not in (*_BACKENDS, "glfw"):
        raise RuntimeError(f"MUJOCO_GL={backend!r} cannot render offscreen here; "
                           f"use one of {_BACKENDS}")
    return importlib.import_module(f"mujoco.{backend}").GLContext


if not os.environ.get("MUJOCO_GL") and "mujoco" not in sys.modules:
    select_backend()  # so that mujoco's own GLContext (mujoco.Renderer) is headless too
import mujoco  # noqa: E402  (after the backend is chosen)


# -- time base and interpolation ------------------------------------------------------------------
def frame_times(times: np.ndarray, fps: float) -> np.ndarray:
    """Video frame times ``t0 + k / fps`` covering ``[times[0], times[-1]]``, shape ``(F,)``."""
    t0, t1 = float(times[0]), float(times[-1])
    n = int(math.floor((t1 - t0) * fps + 1e-9)) + 1
    return t0 + np.arange(n) / fps


def _quat_slices(model: mujoco.MjModel) -> list[slice]:
    out = []
    for j in range(model.njnt):
        adr = model.jnt_qposadr[j]
        jtype = model.jnt_type[j]
        if jtype == mujoco.mjtJoint.mjJNT_FREE:
            out.append(slice(adr + 3, adr + 7))
        elif jtype == mujoco.mjtJoint.mjJNT_BALL:
            out.append(slice(adr, adr + 4))
    return out


def interpolate_qpos(model: mujoco.MjModel, times: np.ndarray, qpos: np.ndarray,
                     t: np.ndarray) -> np.ndarray:
    """Linear interpolation of ``qpos`` ``(T, nq)`` sampled at ``times`` ``(T,)`` to ``t`` ``(F,)``.

    Hinge angles are unwrapped along time first (a heading going through +-pi does not spin
    the hull); free/ball quaternions are sign-aligned, interpolated and renormalised. ``t``
    outside ``[times[0], times[-1]]`` is clamped.
    """
    times = np.asarray(times, dtype=float)
    qpos = np.array(qpos, dtype=float)  # a copy: hinge columns are unwrapped in place
    if qpos.ndim != 2 or qpos.shape != (times.shape[0], model.nq):
        raise ValueError(f"qpos has shape {qpos.shape}, expected ({times.shape[0]}, "
                         f"{model.nq}) = (len(times), model.nq)")
    if np.any(np.diff(times) < 0):
        raise ValueError("times must be non-decreasing")
    hinges = model.jnt_qposadr[model.jnt_type == mujoco.mjtJoint.mjJNT_HINGE]
    qpos[:, hinges] = np.unwrap(qpos[:, hinges], axis=0)
    quats = _quat_slices(model)
    for sl in quats:  # q and -q are one rotation: take the one nearest the previous sample
        q = qpos[:, sl]
        flip = np.cumprod(np.where(np.sum(q[1:] * q[:-1], axis=1) < 0, -1.0, 1.0))
        q[1:] *= flip[:, None]
    if times.shape[0] == 1:
        return np.repeat(qpos, len(t), axis=0)
    t = np.clip(np.asarray(t, dtype=float), times[0], times[-1])
    i = np.clip(np.searchsorted(times, t, side="right") - 1, 0, times.shape[0] - 2)
    dt = times[i + 1] - times[i]
    w = np.divide(t - times[i], dt, out=np.zeros_like(t), where=dt > 0)[:, None]
    out = qpos[i] + w * (qpos[i + 1] - qpos[i])
    for sl in quats:
        out[:, sl] /= np.linalg.norm(out[:, sl], axis=1, keepdims=True)
    return out


# -- cameras --------------------------------------------------------------------------------------
def _vessel_body_ids(model: mujoco.MjModel, vessel_bodies: list[str] | None) -> list[int]:
    if vessel_bodies is not None:
        ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name) for name in vessel_bodies]
        missing = [name for name, i in zip(vessel_bodies, ids) if i < 0]
        if missing:
            raise ValueError(f"vessel_bodies {missing} are not bodies of the model")
        return ids
    # Default: bodies that carry a planar joint named <body>_x (the scene builder's convention).
    return [b for b in range(1, model.nbody)
            if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"{model.body(b).name}_x") >= 0]


def _smooth(current: float, target: float, dt: float, tau: float) -> float:
    return current + (1.0 - math.exp(-dt / tau)) * (target - current)


class _TopCamera:
    """Looks straight down (screen up = +y), fitted to the fleet's bounding box, smoothed."""

    def __init__(self, model: mujoco.MjModel, aspect: float, pad: float):
        self.cam = mujoco.MjvCamera()
        self.cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.cam.elevation = -90.0
        self.cam.azimuth = 90.0
        self._tan = math.tan(math.radians(model.vis.global_.fovy) / 2)
        self._aspect = aspect
        self._pad = pad
        self._state: list[float] | None = None

    def update(self, xy: np.ndarray, dt: float) -> None:
        lo, hi = xy.min(axis=0), xy.max(axis=0)
        cx, cy = 0.5 * (lo + hi)
        half_x, half_y = (0.5 * (hi - lo) + self._pad) * _TOP_MARGIN
        half = max(half_y, half_x / self._aspect, _TOP_MIN_HALF_SPAN_M)
        target = [cx, cy, half / self._tan]
        if self._state is None:
            self._state = target
        else:
            s = self._state
            s[0] = _smooth(s[0], cx, dt, _TOP_TAU_CENTER_S)
            s[1] = _smooth(s[1], cy, dt, _TOP_TAU_CENTER_S)
            tau = _TOP_TAU_GROW_S if target[2] > s[2] else _TOP_TAU_SHRINK_S
            s[2] = _smooth(s[2], target[2], dt, tau)
        self.cam.lookat[:] = (self._state[0], self._state[1], 0.0)
        self.cam.distance = self._state[2]


class _ChaseCamera:
    """A free camera behind one vessel, looking along its (smoothed) heading."""

    def __init__(self, model: mujoco.MjModel, body: int):
        self.cam = mujoco.MjvCamera()
        self.cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.cam.elevation = _CHASE_ELEVATION_DEG
        geoms = model.geom_bodyid == body
        diameter = 2.0 * float(model.geom_rbound[geoms].max()) if geoms.any() else 1.0
        self.cam.distance = _CHASE_DISTANCE_HULLS * diameter
        self._body = body
        self._heading: float | None = None

    def update(self, data: mujoco.MjData, dt: float) -> None:
        xmat = data.xmat[self._body]
        heading = math.atan2(xmat[3], xmat[0])
        if self._heading is None:
            self._heading = heading
        else:
            delta = (heading - self._heading + math.pi) % (2 * math.pi) - math.pi
            self._heading += (1.0 - math.exp(-dt / _CHASE_TAU_HEADING_S)) * delta
        self.cam.lookat[:] = data.xpos[self._body]
        self.cam.azimuth = math.degrees(self._heading)


def _make_camera(model: mujoco.MjModel, camera: str, bodies: list[int], aspect: float):
    if camera == "top":
        if not bodies:
            raise ValueError("camera='top' needs vessel bodies; pass vessel_bodies=[...]")
        hull = np.isin(model.geom_bodyid, bodies)
        pad = float(model.geom_rbound[hull].max()) if hull.any() else 1.0
        return _TopCamera(model, aspect, pad)
    if camera.startswith("chase:"):
        name = camera.split(":", 1)[1]
        body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
        if body < 0:
            raise ValueError(f"camera={camera!r}: no body named {name!r}")
        return _ChaseCamera(model, body)
    cam_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
    if cam_id < 0:
        names = [model.camera(i).name for i in range(model.ncam)]
        raise ValueError(f"camera={camera!r} is not 'top', 'chase:<vessel>' or one of the "
                         f"model's cameras {names}")
    fixed = mujoco.MjvCamera()
    fixed.type = mujoco.mjtCamera.mjCAMERA_FIXED
    fixed.fixedcamid = cam_id
    return fixed


# -- overlays -------------------------------------------------------------------------------------
def _add_line(scn: mujoco.MjvScene, a, b, width: float, rgba) -> None:
    geom = scn.geoms[scn.ngeom]
    mujoco.mjv_initGeom(geom, mujoco.mjtGeom.mjGEOM_LINE, np.zeros(3), np.zeros(3),
                        _IDENTITY_MAT, np.asarray(rgba, dtype=np.float32))
    mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_LINE, width, a, b)
    scn.ngeom += 1


def _simplify(xy: np.ndarray, tol: float) -> np.ndarray:
    """Ramer-Douglas-Peucker: the indices of ``xy`` (N, 2) to keep for a max deviation ``tol``."""
    keep = np.zeros(len(xy), dtype=bool)
    keep[[0, -1]] = True
    stack = [(0, len(xy) - 1)]
    while stack:
        i, j = stack.pop()
        if j <= i + 1:
            continue
        d = xy[j] - xy[i]
        rel = xy[i + 1:j] - xy[i]
        norm = math.hypot(d[0], d[1])
        dist = (np.abs(rel[:, 0] * d[1] - rel[:, 1] * d[0]) / norm if norm > 0
                else np.hypot(rel[:, 0], rel[:, 1]))
        m = int(np.argmax(dist))
        if dist[m] > tol:
            keep[i + 1 + m] = True
            stack += [(i, i + 1 + m), (i + 1 + m, j)]
    return np.flatnonzero(keep)


def _reference_points(xy: np.ndarray) -> np.ndarray:
    """A reference ``(N, 2)`` as simplified 3-D points ``(M, 3)`` at the overlay height."""
    xy = np.asarray(xy, dtype=float)
    if xy.ndim != 2 or xy.shape[1] < 2:
        raise ValueError(f"a reference must have shape (N, 2), got {xy.shape}")
    xy = xy[np.all(np.isfinite(xy[:, :2]), axis=1), :2]
    if len(xy) >= 2:
        diag = float(np.hypot(*(xy.max(axis=0) - xy.min(axis=0))))
        xy = xy[_simplify(xy, _REFERENCE_TOLERANCE * diag)]
        if len(xy) > _MAX_REFERENCE_SEGMENTS + 1:
            xy = xy[np.linspace(0, len(xy) - 1, _MAX_REFERENCE_SEGMENTS + 1).round().astype(int)]
    return np.column_stack([xy, np.full(len(xy), _REFERENCE_Z_M)])


class _Overlays:
    """Reference lines (static) and wakes (moving) as ``mjvScene`` user geoms.

    The references are written once past the model's geoms and kept there: ``mjv_updateScene``
    only rewrites geoms below the count it produces, so when that count is unchanged the
    references are re-enabled by moving ``ngeom`` instead of being rebuilt every frame.
    The wake is sampled at frames that are multiples of a fixed step (plus the current one),
    so its segments do not shimmer from frame to frame.
    """

    def __init__(self, scn: mujoco.MjvScene, references: dict[str, np.ndarray] | None,
                 wake_frames: int):
        self._scn = scn
        self._refs = [_reference_points(xy) for xy in (references or {}).values()]
        self._n_ref_geoms = sum(max(len(p) - 1, 0) for p in self._refs)
        self._base: int | None = None
        self._wake_frames = max(int(wake_frames), 0)
        self._wake_step = max(1, math.ceil(self._wake_frames / _MAX_WAKE_SEGMENTS))
        fade = np.linspace(0.0, 1.0, _MAX_WAKE_SEGMENTS + 3)[1:]
        self._wake_rgba = [np.array([*_WAKE_RGBA[:3], _WAKE_RGBA[3] * f], dtype=np.float32)
                           for f in fade]

    @property
    def n_reference_segments(self) -> int:
        return self._n_ref_geoms

    def add(self, track: np.ndarray, k: int) -> None:
        """``track`` (F, n_vessels, 2): vessel xy at every frame; ``k``: the current frame."""
        scn = self._scn
        if self._base != scn.ngeom:
            self._base = scn.ngeom
            for pts in self._refs:
                for a, b in zip(pts[:-1], pts[1:]):
                    _add_line(scn, a, b, _REFERENCE_WIDTH_PX, _REFERENCE_RGBA)
        else:
            scn.ngeom += self._n_ref_geoms
        first = max(k - self._wake_frames, 0)
        if self._wake_frames == 0 or k == first:
            return
        step = self._wake_step
        idx = [first, *range(-(-first // step) * step, k, step), k]
        idx = sorted(set(idx))
        n_seg = len(idx) - 1
        rgba = self._wake_rgba[max(len(self._wake_rgba) - n_seg, 0):]
        a = np.full(3, _WAKE_Z_M)
        b = np.full(3, _WAKE_Z_M)
        for v in range(track.shape[1]):
            if scn.ngeom + n_seg > scn.maxgeom:
                return
            for s in range(n_seg):
                a[:2] = track[idx[s], v]
                b[:2] = track[idx[s + 1], v]
                _add_line(scn, a, b, _WAKE_WIDTH_PX, rgba[s])


# 3x5 glyphs, rows top to bottom, '#' = dot.
_GLYPHS = {
    "0": ("###", "#.#", "#.#", "#.#", "###"), "1": (".#.", "##.", ".#.", ".#.", "###"),
    "2": ("###", "..#", "###", "#..", "###"), "3": ("###", "..#", ".##", "..#", "###"),
    "4": ("#.#", "#.#", "###", "..#", "..#"), "5": ("###", "#..", "###", "..#", "###"),
    "6": ("###", "#..", "###", "#.#", "###"), "7": ("###", "..#", ".#.", ".#.", ".#."),
    "8": ("###", "#.#", "###", "#.#", "###"), "9": ("###", "#.#", "###", "..#", "###"),
    ".": ("...", "...", "...", "...", ".#."), "-": ("...", "...", "###", "...", "..."),
    "=": ("...", "###", "...", "###", "..."), " ": ("...", "...", "...", "...", "..."),
    "t": (".#.", "###", ".#.", ".#.", ".##"), "s": (".##", "#..", ".#.", "..#", "##."),
}
_GLYPH_MASKS = {c: np.array([[ch == "#" for ch in row] for row in g]) for c, g in _GLYPHS.items()}


def draw_label(image: np.ndarray, text: str, *, scale: int = _LABEL_SCALE,
               margin: int = _LABEL_MARGIN_PX) -> None:
    """Draw ``text`` (digits, ``t s . - =`` and space) white on a dark box, top left, in place.

    ``image`` is ``(H, W, 3)`` uint8 with row 0 at the top (pass ``pixels[::-1]`` for GL rows).
    """
    w = (4 * len(text) - 1) * scale
    h = 5 * scale
    box = image[margin:margin + h + 2 * scale, margin:margin + w + 2 * scale]
    box[:] = box // 3
    for i, ch in enumerate(text):
        mask = np.kron(_GLYPH_MASKS.get(ch, _GLYPH_MASKS[" "]), np.ones((scale, scale), bool))
        x0 = margin + scale + 4 * scale * i
        cell = image[margin + scale:margin + scale + h, x0:x0 + 3 * scale]
        cell[mask[:cell.shape[0], :cell.shape[1]]] = 255


class _FrameRenderer:
    """One offscreen GL context and ``mjvScene``: qpos in, an RGB frame (GL row order) out.

    While open, the model's offscreen size is raised to the frame size and, for the fast mode,
    multisampling is off; both are restored on exit.
    """

    def __init__(self, model: mujoco.MjModel, backend: str, width: int, height: int, cam,
                 bodies: list[int], fast: bool, references, wake_frames: int, n_frames: int):
        self.model, self.cam, self.bodies, self.fast = model, cam, bodies, fast
        self.data = mujoco.MjData(model)
        self.opt = mujoco.MjvOption()
        self.scn = mujoco.MjvScene(model, maxgeom=model.ngeom + _EXTRA_GEOMS)
        if fast:
            self.scn.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
            self.scn.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
            if isinstance(cam, _TopCamera):  # looking straight down at the water: no sky in view
                self.scn.flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = False
        self.overlays = _Overlays(self.scn, references, wake_frames)
        self.track = np.zeros((n_frames, len(bodies), 2))
        self.pixels = np.empty((height, width, 3), dtype=np.uint8)
        self.viewport = mujoco.MjrRect(0, 0, width, height)
        self._backend, self._size = backend, (width, height)
        self._gl = self._ctx = None

    def __enter__(self) -> _FrameRenderer:
        vis = self.model.vis
        self._saved = (vis.global_.offwidth, vis.global_.offheight, vis.quality.offsamples)
        vis.global_.offwidth = max(vis.global_.offwidth, self._size[0])
        vis.global_.offheight = max(vis.global_.offheight, self._size[1])
        if self.fast:
            vis.quality.offsamples = 0
        try:
            self._gl = _gl_context_class(self._backend)(*self._size)
            self._gl.make_current()
            self._ctx = mujoco.MjrContext(self.model, mujoco.mjtFontScale.mjFONTSCALE_100)
            mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._ctx)
        except BaseException:
            self.__exit__()
            raise
        return self

    def __exit__(self, *exc) -> None:
        if self._ctx is not None:
            self._ctx.free()
        if self._gl is not None:
            self._gl.free()
        vis = self.model.vis
        vis.global_.offwidth, vis.global_.offheight, vis.quality.offsamples = self._saved

    def render(self, k: int, qpos: np.ndarray, dt: float) -> np.ndarray:
        """Frame ``k`` at ``qpos``; ``dt`` [s] since the previous frame (camera smoothing)."""
        m, d = self.model, self.data
        d.qpos[:] = qpos
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_camlight(m, d)
        if self.bodies:
            self.track[k] = d.xpos[self.bodies, :2]
        if isinstance(self.cam, _TopCamera):
            self.cam.update(self.track[k], dt)
        elif isinstance(self.cam, _ChaseCamera):
            self.cam.update(d, dt)
        cam = self.cam if isinstance(self.cam, mujoco.MjvCamera) else self.cam.cam
        mujoco.mjv_updateScene(m, d, self.opt, None, cam, mujoco.mjtCatBit.mjCAT_ALL, self.scn)
        self.overlays.add(self.track, k)
        mujoco.mjr_render(self.viewport, self.scn, self._ctx)
        mujoco.mjr_readPixels(self.pixels, None, self.viewport, self._ctx)
        return self.pixels


# -- the video ------------------------------------------------------------------------------------
def render_video(model: mujoco.MjModel, times: np.ndarray, qpos: np.ndarray,
                 out_path: str | PathLike, *, fps: float = 30, width: int = 640,
                 height: int = 480, camera: str = "top",
                 references: dict[str, np.ndarray] | None = None, wake_seconds: float = 5.0,
                 vessel_bodies: list[str] | None = None,
                 progress: Callable[[int, int], object] | None = None,
                 quality: str = "fast") -> dict:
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

    Returns:
        ``{"frames", "backend", "seconds_per_frame", "render_seconds_per_frame",
        "encode_seconds_per_frame", "width", "height", "fps", "path"}``; the per-frame times are
        wall-clock, ``render`` = scene update + GL render + read-back, ``encode`` = time blocked
        handing frames to ffmpeg and waiting for it to finish.
    """
    backend = select_backend()
    if quality not in _QUALITIES:
        raise ValueError(f"quality must be one of {_QUALITIES}, got {quality!r}")
    width, height = int(width) + int(width) % 2, int(height) + int(height) % 2
    times = np.asarray(times, dtype=float).ravel()
    if times.size == 0:
        raise ValueError("times is empty: nothing to render")
    t_frames = frame_times(times, fps)
    q_frames = interpolate_qpos(model, times, qpos, t_frames)
    bodies = _vessel_body_ids(model, vessel_bodies)
    cam = _make_camera(model, camera, bodies, width / height)
    n_frames = len(t_frames)
    render_s = encode_s = 0.0
    start = time.perf_counter()
    with _FrameRenderer(model, backend, width, height, cam, bodies, quality == "fast",
                        references, round(wake_seconds * fps), n_frames) as frames:
        writer = imageio_ffmpeg.write_frames(
            os.fspath(out_path), (width, height), fps=fps, codec="libx264",
            pix_fmt_in="rgb24", pix_fmt_out="yuv420p", quality=None, macro_block_size=2,
            ffmpeg_log_level="error", output_params=list(_ENCODER_PARAMS))
        try:
            writer.send(None)
            for k in range(n_frames):
                t0 = time.perf_counter()
                pixels = frames.render(k, q_frames[k], 1.0 / fps)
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
    total = time.perf_counter() - start
    return {"frames": n_frames, "backend": backend, "seconds_per_frame": total / n_frames,
            "render_seconds_per_frame": render_s / n_frames,
            "encode_seconds_per_frame": encode_s / n_frames,
            "width": width, "height": height, "fps": fps, "path": os.fspath(out_path)}
