"""Third-party kinds through entry points: a tiny plugin package (tests/plugin) installed into a
temporary virtual environment registers a controller kind, and a scenario runs with it there."""
import json
import os
import site
import subprocess
import sys
import venv
from pathlib import Path

import pytest

import usv_mj

PLUGIN = Path(__file__).resolve().parent / "plugin"
SCENARIO = '''
[simulation]
duration = 2.0
[[vessels]]
name = "usv0"
eta0 = [0.5, -0.5, 0.2]
reference = { kind = "line", speed = 0.0 }
controller = { kind = "hold_pd", kp = 2.0, kd = 3.0 }
'''


@pytest.fixture(scope="module")
def plugin_env(tmp_path_factory):
    """A venv that sees this environment's packages (usv_mj included) plus the installed plugin."""
    root = tmp_path_factory.mktemp("plugin-venv")
    venv.EnvBuilder(with_pip=False).create(root)
    python = root / "bin" / "python"
    target = Path(subprocess.run([python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                                 capture_output=True, text=True, check=True).stdout.strip())
    parents = [*site.getsitepackages(), str(Path(usv_mj.__file__).resolve().parent.parent)]
    (target / "_usv_mj_parent.pth").write_text("".join(f"import site; site.addsitedir({p!r})\n" for p in parents))
    subprocess.run([sys.executable, "-m", "pip", "--python", str(python), "install", "-q", "--no-deps",
                    "--no-build-isolation", str(PLUGIN)], check=True, capture_output=True,
                   env={**os.environ, "PIP_DISABLE_PIP_VERSION_CHECK": "1"})
    return python


def _run(python, tmp_path, *args):
    path = tmp_path / "hold.toml"
    path.write_text(SCENARIO)
    return subprocess.run([str(python), "-m", "usv_mj.cli", "run", str(path), "--out", str(tmp_path / "out"),
                           "--quiet", *args], capture_output=True, text=True, env={**os.environ, "MUJOCO_GL": "egl"})


def test_a_scenario_runs_with_the_plugin_controller(plugin_env, tmp_path):
    proc = _run(plugin_env, tmp_path)
    assert proc.returncode == 0, proc.stderr
    report = json.loads((tmp_path / "out" / "metrics.json").read_text())
    # The PD law (kp 2, kd 3) pulls the hull from 0.707 m off towards the held point: measured
    # 0.1992 m at 2 s (an open-loop hull would drift; a different law ends elsewhere).
    assert report["vessels"]["usv0"]["final_position_error"] == pytest.approx(0.1992, abs=0.01)


def test_the_kind_is_listed_only_where_the_plugin_is_installed(plugin_env, tmp_path):
    listed = subprocess.run([str(plugin_env), "-c", "from usv_mj.registry import CONTROLLERS; print(CONTROLLERS.names())"],
                            capture_output=True, text=True, check=True).stdout
    assert "hold_pd" in listed
    proc = _run(sys.executable, tmp_path)  # this environment: no plugin
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1
    assert "vessels[0].controller.kind = 'hold_pd': unknown controller kind; expected one of" in proc.stderr
