"""The offscreen GL backend: EGL where a context can be made (Mesa's llvmpipe without a GPU),
else OSMesa; a ``MUJOCO_GL`` set by the user is respected.

The GL context class is imported from ``mujoco.egl`` / ``mujoco.osmesa`` directly, so it does
not matter whether ``mujoco`` was imported before the backend was chosen; what matters is that
no GL context (nor ``import OpenGL``) exists yet for another platform. This module imports no
``mujoco`` itself: importing it chooses the backend first when nothing else has.
"""
from __future__ import annotations

import importlib
import os
import subprocess
import sys

BACKENDS = ("egl", "osmesa")
_PROBE_TIMEOUT_S = 60.0
_PROBE = (
    "import mujoco\n"
    "ctx = mujoco.GLContext(16, 16)\n"
    "ctx.make_current()\n"
    "mujoco.MjrContext(mujoco.MjModel.from_xml_string('<mujoco/>'), 100)\n"
)
_selected_backend: str | None = None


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
        _selected_backend = next((b for b in BACKENDS if _probe(b)), "osmesa")
        os.environ["MUJOCO_GL"] = _selected_backend
    if _selected_backend in BACKENDS and "OpenGL" not in sys.modules:
        os.environ.setdefault("PYOPENGL_PLATFORM", _selected_backend)
    _install_gl_context(_selected_backend)
    return _selected_backend


def _install_gl_context(backend: str) -> None:
    """Point ``mujoco.GLContext`` (used by ``mujoco.Renderer``) at ``backend``'s context.

    ``import mujoco`` picks its GL context class once, from ``MUJOCO_GL`` at import time; when
    ``mujoco`` was imported before the backend was chosen, that class is GLFW's, which cannot
    work headless. Nothing is changed if ``mujoco`` is not imported yet.
    """
    if "mujoco" not in sys.modules or backend not in BACKENDS:
        return
    try:
        cls = gl_context_class(backend)
        classic = importlib.import_module("mujoco.rendering.classic.gl_context")
    except ImportError:
        return
    sys.modules["mujoco"].GLContext = cls
    classic.GLContext = cls


def has_display() -> bool:
    """Is there a window system to open a window on (``DISPLAY`` or ``WAYLAND_DISPLAY`` set)?"""
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def ensure_headless() -> str:
    """:func:`select_backend`, and point dm_control's renderer at the chosen backend too.

    What the suite and the Gymnasium module call on import: ``dm_control`` picks its renderer
    once, at import, from ``MUJOCO_GL`` (GLFW first when unset, which warns and fails without a
    display); when it was imported before the backend was chosen, its ``Renderer`` is replaced.
    """
    backend = select_backend()
    render = sys.modules.get("dm_control._render")
    if render is not None and backend in BACKENDS and render.BACKEND != backend:
        importer = {"egl": "_import_egl", "osmesa": "_import_osmesa"}[backend]
        render.Renderer = getattr(render, importer)()
        render.BACKEND = backend
    return backend


def gl_context_class(backend: str):
    """``backend``'s GL context class (``mujoco.egl.GLContext``, ...)."""
    if backend not in (*BACKENDS, "glfw"):
        raise RuntimeError(f"MUJOCO_GL={backend!r} cannot render offscreen here; "
                           f"use one of {BACKENDS}")
    return importlib.import_module(f"mujoco.{backend}").GLContext


if not os.environ.get("MUJOCO_GL") and "mujoco" not in sys.modules:
    select_backend()  # so that mujoco's own GLContext (mujoco.Renderer) is headless too
