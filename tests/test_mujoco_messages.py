"""MuJoCo's warnings and fatal errors in a usv_mj process (usv_mj/mujoco_messages.py).

Each case runs in a fresh interpreter: MuJoCo's handlers are process-global (dm_control, imported
by other tests, sets its own warning handler, which usv_mj then keeps).
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from usv_mj import mujoco_messages
from usv_mj.cli.common import EXIT_DIVERGED, EXIT_MUJOCO
from usv_mj.recording import END_NAME
from usv_mj.recording.reader import read, read_metadata

ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": str(ROOT), "MUJOCO_GL": "egl"}
MUJOCO_TEXT = "Nan, Inf or huge value"


def _python(code: str, cwd: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code), *args], cwd=cwd, env=ENV,
                          capture_output=True, text=True, timeout=300, check=False)


def test_a_diverging_run_prints_one_report_and_leaves_no_mujoco_log(tmp_path):
    """The compiled loop's mj_step meets a state MuJoCo warns about (speed 1e5 m/s): the run is
    reported diverged with MuJoCo's warning named, and none of MuJoCo's own lines reach the
    terminal or MUJOCO_LOG.TXT in the current directory (before: 20+ "WARNING: Nan, Inf ..."
    lines on stderr and that file)."""
    text = (ROOT / "scenarios" / "paper_fig10_12_tsm.toml").read_text()
    assert "nu0 = [0.0, 0.0, 0.0]" in text
    (tmp_path / "s.toml").write_text(text.replace("nu0 = [0.0, 0.0, 0.0]", "nu0 = [1e5, 0.0, 0.0]", 1))
    proc = subprocess.run([sys.executable, "-m", "usv_mj.cli", "run", "s.toml", "--out", "out", "--duration", "0.2",
                           "--quiet"], cwd=tmp_path, env=ENV, capture_output=True, text=True, timeout=300, check=False)
    assert proc.returncode == EXIT_DIVERGED, proc.stderr
    assert "MuJoCo reported mjWARN_BADQACC" in proc.stdout
    assert MUJOCO_TEXT not in proc.stdout + proc.stderr and "WARNING" not in proc.stderr, proc.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out", "s.toml"]
    kept = json.loads((tmp_path / "out" / "metrics.json").read_text())["mujoco_warnings"]
    assert kept and all(MUJOCO_TEXT in w and "The simulation is unstable" in w for w in kept), kept  # not lost


_WARNINGS = """
    import json, logging, sys
    import mujoco, numba, numpy as np
    from usv_mj import scenario, sim
    if sys.argv[1] == "own":  # the user's own handler, set before usv_mj's install
        mine = lambda message: None
        mujoco.set_mju_user_warning(mine)
    s = sim.Simulation(scenario.load("paper_fig10_12_tsm"))
    from usv_mj.fastloop_kernels import mj_step
    if sys.argv[1] == "own":
        print(json.dumps({"kept": mujoco.get_mju_user_warning() is mine}))
        sys.exit(0)
    seen = []
    class Keep(logging.Handler):
        def emit(self, record):
            seen.append((record.name, record.levelname, record.getMessage()))
    logging.getLogger("usv_mj.mujoco").addHandler(Keep())

    @numba.njit(nogil=True)
    def compiled_step(m, d):
        mj_step(m, d)

    for how in ("bindings", "compiled"):
        mujoco.mj_resetData(s.model, s.data)
        s.data.qvel[0] = np.nan
        before = len(seen)
        if how == "bindings":
            mujoco.mj_step(s.model, s.data)
        else:
            compiled_step(s.model._address, s.data._address)
        seen[before:] = [(how, *w) for w in seen[before:]]
    print(json.dumps(seen))
"""


def test_mujoco_warnings_go_to_the_usv_mj_mujoco_logger(tmp_path):
    proc = _python(_WARNINGS, tmp_path, "ours")
    assert proc.returncode == 0, proc.stderr
    seen = json.loads(proc.stdout.splitlines()[-1])
    for how in ("bindings", "compiled"):
        mine = [w for w in seen if w[0] == how]
        assert mine and all(w[1:3] == ["usv_mj.mujoco", "WARNING"] and MUJOCO_TEXT in w[3] for w in mine), seen
    assert MUJOCO_TEXT not in proc.stderr and not (tmp_path / "MUJOCO_LOG.TXT").exists()


def test_a_warning_handler_already_set_is_kept(tmp_path):
    proc = _python(_WARNINGS, tmp_path, "own")
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout.splitlines()[-1]) == {"kept": True}


_FATAL = """
    import os, sys
    import usv_mj.scene as scene
    _build = scene.build_spec
    def small_arena(*args, **kwargs):  # too small for a contact: mj_stackAlloc overflows when the bows meet
        spec = _build(*args, **kwargs)
        spec.memory = 4096
        return spec
    scene.build_spec = small_arena
    from usv_mj.sim import Simulation
    if sys.argv[1] == "python":  # the Python loop: mj_step through the bindings
        Simulation._compiled_block = lambda self: None
    else:
        from usv_mj.fastloop_plan import PlantLoop
        _call = PlantLoop.call
        def call(self, *args, **kwargs):
            os.write(2, b"compiled block\\n")
            return _call(self, *args, **kwargs)
        PlantLoop.call = call
    from usv_mj import cli
    sys.exit(cli.main(["run", "head_on", "--out", "out", "--quiet"]))
"""


@pytest.mark.parametrize("loop", ["compiled", "python"])
def test_a_mujoco_fatal_error_ends_the_run_with_one_line_and_a_finished_log(tmp_path, loop):
    """An arena overflow when the two hulls of head_on meet (t ~ 18.7 s): in the compiled loop
    MuJoCo cannot raise, so usv_mj/mujoco_messages.py finishes the log and ends the process;
    through the bindings it raises mujoco.FatalError, which the command line reports. Either way:
    one line naming MuJoCo's error, exit code 1, run.mcap complete with status ``failed``."""
    proc = _python(_FATAL, tmp_path, loop)
    assert proc.returncode == EXIT_MUJOCO == mujoco_messages.EXIT_FATAL, proc.stderr
    lines = [line for line in proc.stderr.splitlines() if line != "compiled block"]
    assert len(lines) == 1 and lines[0].startswith("usv-mj: error: MuJoCo: mj_stackAlloc: out of memory"), proc.stderr
    assert ("compiled block" in proc.stderr) == (loop == "compiled")
    log = tmp_path / "out" / "run.mcap"
    assert log.exists() and not log.with_name("run.mcap.partial").exists()
    end = read_metadata(log, END_NAME)
    assert end["status"] == "failed" and "FatalError: mj_stackAlloc: out of memory" in end["reason"], end
    t = read(log)["usv0"]["t"]
    # the Python loop logs every instant up to the failing step (18.74 s: the bows meet at ~18.7 s);
    # the compiled loop's log gets the failing call's records but its last (it may be the failing one)
    assert t[-1] == pytest.approx(18.74 if loop == "python" else 18.72, abs=1e-9)
    assert abs(t[-1] - float(end["last_logged_time"])) < 1e-9 and np.all(np.diff(t) > 0)
    assert not (tmp_path / "out" / "metrics.json").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # no MUJOCO_LOG.TXT
