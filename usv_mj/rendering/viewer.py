"""MuJoCo's passive viewer, opened and closed so that the process exits cleanly.

``mujoco.viewer.launch_passive`` runs the window in a daemon thread, and ``close()`` only asks
it to stop. Returning at once let the interpreter exit while that thread still swapped buffers
or destroyed its window: the atexit ``glfw.terminate`` (registered by the viewer) then pulled the
GLX drawable from under it, ``X Error of failed request: GLXBadDrawable (X_GLXSwapBuffers)`` and
a segfault in ``glfw.terminate``, or Xlib's error handler calling
``exit`` from that thread while atexit ran (a hang). :func:`close` joins the thread after
``close()``, so nothing exits before the window is gone (``tests/test_view.py``).
"""
from __future__ import annotations

import threading

JOIN_S = 30.0  # s to wait for the viewer's thread to close its window before giving up


def open_passive(model, data, **kwargs):
    """``(viewer, threads)``: ``launch_passive(model, data, **kwargs)`` and the threads it started."""
    import mujoco.viewer
    before = set(threading.enumerate())
    viewer = mujoco.viewer.launch_passive(model, data, **kwargs)
    return viewer, [t for t in threading.enumerate() if t not in before]


def close(viewer, threads) -> None:
    """Close the window and wait for its thread (at most :data:`JOIN_S`)."""
    viewer.close()
    for thread in threads:
        thread.join(timeout=JOIN_S)
