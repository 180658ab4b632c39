"""usv_mj.cli.startup: the command line's own process (collector off while importing, frozen at
exit, MuJoCo without GLFW) writes the same log as an in-process call, and callers keep their gc."""
from __future__ import annotations

import gc
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from usv_mj import recording
from usv_mj.cli import main, startup

ROOT = Path(__file__).resolve().parents[1]

_COMMAND_LINE = """
import gc, json, sys
from usv_mj.cli import main
sys.argv = ["usv-mj", "run", "open_loop_turn", "--duration", "0.3", "--out", sys.argv[1], "--quiet"]
code = main()  # no argv: the usv-mj script's call
print(json.dumps({"code": code, "gc_enabled": gc.isenabled(), "frozen": gc.get_freeze_count(),
                  "glfw": "glfw" in sys.modules, "scipy.linalg": "scipy.linalg" in sys.modules,
                  "MUJOCO_GL": __import__("os").environ.get("MUJOCO_GL")}))
"""


def _env(**extra) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "MUJOCO_GL"}
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(ROOT), os.environ.get("PYTHONPATH", "")) if p)
    return {**env, **extra}


def test_the_command_lines_process_logs_what_an_in_process_call_logs(tmp_path):
    out = subprocess.run([sys.executable, "-c", _COMMAND_LINE, str(tmp_path / "cli")], env=_env(),
                         capture_output=True, text=True, check=True, cwd=ROOT).stdout.strip().splitlines()[-1]
    got = json.loads(out)
    assert got["code"] == 0
    assert got["gc_enabled"] is True and got["frozen"] > 0  # collector back on after the imports; frozen at exit
    assert got["glfw"] is False  # MUJOCO_GL unset and no --video: mujoco imported without its GL context
    assert got["scipy.linalg"] is False  # numba started without it (usv_mj.numba_start)
    assert got["MUJOCO_GL"] is None  # the environment as it was
    frozen, enabled = gc.get_freeze_count(), gc.isenabled()
    assert main(["run", "open_loop_turn", "--duration", "0.3", "--out", str(tmp_path / "lib"), "--quiet"]) == 0
    assert (gc.get_freeze_count(), gc.isenabled()) == (frozen, enabled)  # an argv caller's gc untouched
    a, b = recording.read(tmp_path / "cli" / "run.mcap"), recording.read(tmp_path / "lib" / "run.mcap")
    assert a.keys() == b.keys() and a
    for vessel in a:
        assert a[vessel].keys() == b[vessel].keys()
        for key in a[vessel]:
            assert np.array_equal(a[vessel][key], b[vessel][key]), (vessel, key)


def test_a_users_mujoco_gl_is_respected(tmp_path):
    code = ("import os, sys; from usv_mj.cli import startup; startup.import_mujoco(renders=False); "
            "print(repr(os.environ.get('MUJOCO_GL')), 'glfw' in sys.modules)")
    run = lambda **env: subprocess.run([sys.executable, "-c", code], env=_env(**env), capture_output=True,  # noqa: E731
                                       text=True, check=True, cwd=ROOT).stdout.split()
    assert run(MUJOCO_GL="glfw") == ["'glfw'", "True"]  # the user's choice, imported as they asked
    assert run(MUJOCO_GL="") == ["''", "False"]  # empty is unset to mujoco: no GL context, the variable kept


def test_begin_imports_done_end():
    assert gc.isenabled()
    frozen = gc.get_freeze_count()
    try:
        startup.begin()
        assert not gc.isenabled()
        garbage = [[]]
        garbage[0].append(garbage)
        startup.imports_done()
        assert gc.isenabled() and gc.get_freeze_count() > frozen
        startup.imports_done()  # once only: nothing to do
        assert gc.isenabled()
    finally:
        gc.unfreeze()
        gc.enable()
