"""Bad input gets one clear line (file, key, value, expectation), exit 2, nothing overwritten."""
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from usv_mj import cli, recording
from usv_mj.scenario import ScenarioError, load, parse

from kinds import GOOD

ROOT = Path(__file__).resolve().parent.parent


def _write(tmp_path, text, name="s.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.parametrize("edit, match", [
    (("eta0 = [0.0, 0.0, 0.0]", "eta0 = [0.0, 0.0]"), r"vessels\[0\]\.eta0 = \[0\.0, 0\.0\]: expected a list of 3 finite numbers"),
    (("eta0 = [0.0, 0.0, 0.0]", "eta0 = 'here'"), r"vessels\[0\]\.eta0 = 'here': expected a list of 3 finite numbers"),
    (("timestep = 0.001", "timestep = -0.001"), r"simulation\.timestep = -0\.001: expected a number >= 1e-05"),
    (("log_rate = 100.0", "log_rate = 100.0\nfoo = 1"), r"simulation\.foo: unknown key"),
    (('name = "usv0"', 'name = "usv0"\nmodel = "titanic"'), r"vessels\[0\]\.model = 'titanic': unknown vessel kind; expected one of cybership2"),
    (('name = "usv0"', 'name = "usv0"\nparams = { X_vv = 1.0 }'), r"vessels\[0\]\.params\.X_vv: unknown hull parameter"),
    (('name = "usv0"', 'name = "usv0"\nparams = { x_g = 0.46 }'), r"vessels\[0\]\.params: mass matrix not positive definite"),
    (("duration = 0.5", "duration = 'long'"), r"simulation\.duration = 'long': expected a number > 0"),
    (("log_rate = 100.0", "log_rate = 300.0"), r"simulation\.log_rate = 300\.0: expected the physics rate 1000 Hz divided by a whole number"),
])
def test_bad_scenarios_name_file_key_value_and_expectation(tmp_path, edit, match):
    path = _write(tmp_path, GOOD.replace(*edit))
    with pytest.raises(ScenarioError, match=match) as info:
        load(path)
    assert str(path) in str(info.value)


def test_unreadable_and_invalid_toml(tmp_path):
    with pytest.raises(ScenarioError, match="cannot read the scenario file"):
        load(tmp_path / "missing.toml")
    with pytest.raises(ScenarioError, match="not valid TOML"):
        parse("[simulation\nduration=", "x.toml")


def test_cli_error_is_one_line_exit_2_no_traceback(tmp_path):
    path = _write(tmp_path, GOOD.replace("timestep = 0.001", "timestep = -0.001"))
    proc = subprocess.run([sys.executable, "-m", "usv_mj.cli", "run", str(path), "--out", str(tmp_path / "o")],
                          capture_output=True, text=True, cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert proc.stderr.strip().count("\n") == 0
    assert "simulation.timestep = -0.001" in proc.stderr and str(path) in proc.stderr


def test_run_writes_log_and_metrics_and_refuses_to_overwrite(tmp_path, capsys):
    path = _write(tmp_path, GOOD)
    out = tmp_path / "out"
    assert cli.main(["run", str(path), "--out", str(out), "--quiet"]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "ok" and metrics["vessels"]["usv0"]["peak_tau"] == [2.0, 0.5, 0.3]
    log = recording.read(out / "run.mcap")["usv0"]
    assert len(log["t"]) == 51  # 0.5 s at 100 Hz, both ends
    assert np.all(np.diff(log["t"]) > 0)
    before = (out / "run.mcap").read_bytes()
    assert cli.main(["run", str(path), "--out", str(out), "--quiet"]) == 2
    assert "run.mcap already exists; pass --force" in capsys.readouterr().err
    assert (out / "run.mcap").read_bytes() == before
    assert cli.main(["run", str(path), "--out", str(out), "--quiet", "--force", "--duration", "0.2"]) == 0
    assert len(recording.read(out / "run.mcap")["usv0"]["t"]) == 21


def test_bundled_scenarios_parse():
    import tomllib
    for path in sorted((ROOT / "scenarios").glob("*.toml")):
        if "scenario" in tomllib.loads(path.read_text()):
            continue  # a sweep file naming its scenario: tests/test_sweep.py covers those
        scenario = load(path)
        assert scenario.vessels, path


def test_sigterm_mid_run_leaves_a_finished_readable_log(tmp_path):
    import signal
    import time
    path = _write(tmp_path, GOOD.replace("duration = 0.5", "duration = 600.0"))
    out = tmp_path / "o"
    proc = subprocess.Popen([sys.executable, "-m", "usv_mj.cli", "run", str(path), "--out", str(out), "--quiet"],
                            cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)},
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    log, partial = out / "run.mcap", out / "run.mcap.partial"  # the log is renamed when finished
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and (not partial.exists() or partial.stat().st_size < 20000):
        time.sleep(0.2)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + signal.SIGTERM
    assert err.decode().strip().splitlines() == [f"usv-mj: interrupted by SIGTERM; the log so far is kept: {log} "
                                                 "(status interrupted)"]
    assert recording.read_metadata(log, "usv-mj.end")["status"] == "interrupted"
    assert not partial.exists()
    data = recording.read(log)["usv0"]
    assert len(data["t"]) > 10 and np.all(np.diff(data["t"]) > 0)
    assert log.read_bytes()[-8:] == b"\x89MCAP0\r\n"  # the footer magic: the file was finished
