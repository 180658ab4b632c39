"""``usv-mj view``: one clear line without a display; under Xvfb it shows the scene and exits cleanly.

The Xvfb tests run by default where ``Xvfb`` is installed (``scripts/setup.sh --test`` installs
it). Each starts its own server on a display it picks itself (``-displayfd``: no race for a
free display number with parallel runs). The viewer used to segfault or hang at
exit; the cause and the fix are in :func:`usv_mj.cli.view_commands.passive_viewer`.
"""
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from usv_mj import cli

_ROOT = Path(__file__).resolve().parents[1]
_TIMEOUT_S = 300  # a hang fails the test instead of blocking the suite
_needs_xvfb = pytest.mark.skipif(shutil.which("Xvfb") is None, reason="needs Xvfb (apt-get install xvfb xauth)")


def test_view_without_a_display_is_one_line_and_exit_2(monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert cli.main(["view", "head_on"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("usv-mj: error: view needs a display (DISPLAY is not set)")


@pytest.fixture
def xvfb():
    """A private Xvfb server: its DISPLAY string (``":N"``)."""
    read, write = os.pipe()
    server = subprocess.Popen(["Xvfb", "-displayfd", str(write), "-screen", "0", "1024x768x24", "-nolisten", "tcp"],
                              pass_fds=(write,), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    os.close(write)
    with os.fdopen(read) as f:
        number = f.readline().strip()  # written once the server accepts connections
    assert number.isdigit(), "Xvfb did not report its display"
    try:
        yield f":{number}"
    finally:
        server.terminate()
        server.wait(timeout=30)


def _view(display, *args):
    # MUJOCO_GL unset: the viewer makes its own GLFW context on the display.
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
    env.update(PYTHONPATH=str(_ROOT), DISPLAY=display)
    return subprocess.Popen([sys.executable, "-X", "faulthandler", "-m", "usv_mj.cli", "view", *args], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _grab(display) -> np.ndarray:
    from PIL import ImageGrab  # Pillow comes with matplotlib; XCB support is in its Linux wheels
    return np.asarray(ImageGrab.grab(xdisplay=display).convert("RGB"))


def _colours(image: np.ndarray) -> int:
    return len(np.unique(image.reshape(-1, 3) // 8, axis=0))  # 5-bit levels: ignore dithering


@pytest.mark.slow
@_needs_xvfb
def test_view_runs_to_the_end_and_exits_cleanly(xvfb):
    proc = _view(xvfb, "head_on", "--duration", "1", "--speed", "4")
    out, err = proc.communicate(timeout=_TIMEOUT_S)
    assert out.strip() == "view: head_on ran 1.0 s, status ok", err[-2000:]
    assert proc.returncode == 0, err[-2000:]  # before: -11 (segfault in glfw.terminate) or a hang, 3 runs in 3
    assert "X Error" not in err and "Segmentation" not in err, err[-2000:]


@pytest.mark.slow
@_needs_xvfb
def test_view_shows_the_scene_in_a_screenshot(xvfb):
    from PIL import features
    if not features.check("xcb"):
        pytest.skip("this Pillow has no XCB support (ImageGrab of an X display)")
    blank = _grab(xvfb)
    assert _colours(blank) == 1  # an empty Xvfb root window: one colour
    proc = _view(xvfb, str(_ROOT / "scenarios" / "open_loop_turn.toml"), "--duration", "2", "--keep-open")
    try:
        line = proc.stdout.readline()  # printed after the run, the window still open (--keep-open)
        assert line.strip() == "view: open_loop_turn ran 2.0 s, status ok", line + proc.stderr.read()[-2000:]
        deadline = time.monotonic() + 60  # the render thread draws continuously: wait for a drawn frame
        shot = _grab(xvfb)
        while _colours(shot) < 50 and time.monotonic() < deadline:
            time.sleep(0.2)
            shot = _grab(xvfb)
        proc.send_signal(signal.SIGINT)  # what a user does to leave --keep-open
        out, err = proc.communicate(timeout=_TIMEOUT_S)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0 and "X Error" not in err and "Segmentation" not in err, err[-2000:]
    # The window (682 x 512 of the 1024 x 768 root) shows the left menu and the camera following
    # the hull over the water. Measured: 176 colour levels, 28.5% of the root sea blue, 427 px
    # of the hull's orange stripe.
    r, g, b = (shot[..., k].astype(int) for k in range(3))
    assert _colours(shot) >= 50, _colours(shot)
    sea = (b - r > 40).mean()
    assert sea > 0.1, sea
    hull = ((r > 180) & (g > 60) & (g < 170) & (b < 90)).sum()
    assert hull > 100, hull


_GYM_HUMAN = """
import gymnasium
env = gymnasium.make("usv_mj.suite.gym:usv_mj/track-td1-v0", render_mode="human")
env.reset(seed=0)
for _ in range(5):
    env.step(env.action_space.sample())
    env.render()
env.close()
print("closed")
"""


@pytest.mark.slow
@_needs_xvfb
def test_gymnasium_human_render_mode_exits_cleanly(xvfb):
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
    env.update(PYTHONPATH=str(_ROOT), DISPLAY=xvfb)
    result = subprocess.run([sys.executable, "-X", "faulthandler", "-c", _GYM_HUMAN], env=env, capture_output=True,
                            text=True, timeout=_TIMEOUT_S, check=False)
    assert result.stdout.strip() == "closed" and result.returncode == 0, result.stderr[-2000:]
    assert "X Error" not in result.stderr and "Segmentation" not in result.stderr, result.stderr[-2000:]
