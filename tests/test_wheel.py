"""The wheel carries models/ and scenarios/ and runs a scenario from a fresh venv."""
import json
import os
import subprocess
import sys
import venv
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.slow
def test_wheel_installs_in_a_fresh_venv_and_runs_a_bundled_scenario(tmp_path):
    dist = tmp_path / "dist"
    subprocess.run([sys.executable, "-m", "build", "--wheel", "--outdir", str(dist), str(ROOT)],
                   check=True, capture_output=True)
    wheel = next(dist.glob("usv_mj-*.whl"))
    env_dir = tmp_path / "venv"
    venv.EnvBuilder(with_pip=True).create(env_dir)
    python = env_dir / "bin" / "python"
    # The dependencies come from this environment (no download) through a .pth placed after the
    # fresh venv's own site-packages, so usv_mj itself can only be imported from the wheel.
    target = subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                            capture_output=True, text=True, check=True).stdout.strip()
    ours = [p for p in sys.path if p.endswith("site-packages")]
    (Path(target) / "zz_dependencies.pth").write_text("\n".join(ours) + "\n")
    subprocess.run([str(python), "-m", "pip", "install", "--no-deps", "--no-index", str(wheel)],
                   check=True, capture_output=True)
    out = tmp_path / "run"
    clean_env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    proc = subprocess.run([str(env_dir / "bin" / "usv-mj"), "run", "open_loop_turn", "--out", str(out),
                           "--duration", "1"], capture_output=True, text=True, cwd=tmp_path, env=clean_env)
    assert proc.returncode == 0, proc.stderr
    where = subprocess.run([str(python), "-c", "import usv_mj, pathlib; print(pathlib.Path(usv_mj.__file__).parent)"],
                           capture_output=True, text=True, cwd=tmp_path, env=clean_env).stdout.strip()
    assert str(env_dir) in where, where
    assert (Path(where) / "models" / "cybership2" / "cybership2.xml").is_file()
    assert json.loads((out / "metrics.json").read_text())["status"] == "ok"
