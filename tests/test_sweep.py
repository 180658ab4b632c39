"""Monte-Carlo sweeps (usv_mj/sweep.py): reproducible rows, resume, failures as rows, backends.

Runs are tiny (3 s simulated at a 5 ms step, ~0.3 s each) so the file stays well under 90 s on
2 cores; the Ray test starts its own local instance bound to 127.0.0.1.
"""
from __future__ import annotations

import argparse
import csv
import shlex
import shutil
from pathlib import Path

import numpy as np
import pytest

from usv_mj import sweep
from usv_mj.cli import sweep_commands
from usv_mj.registry import DISTURBANCES
from usv_mj.scenario import ScenarioError
from kinds import CS2

_VARIED = """
[sweep.vary]
"eta0[1]" = { uniform = [1.0, 3.0] }
"nu0[0]" = { choice = [0.0, 0.1] }
"disturbance.scale" = { uniform = [0.5, 1.5] }
"disturbance.phase" = { normal = [0.0, 0.5] }
"model.added_mass" = { uniform = [-0.2, 0.2] }
"model.m" = { uniform = [-0.1, 0.1] }
"reference.time_shift" = { uniform = [0.0, 0.5] }
"""
_SIM = 'simulation = { duration = 3.0, timestep = 0.005, settle_after = 1.0 }'
# A PID whose derivative gain makes the discrete loop unstable at dt = 5 ms (kd dt = 50 >> 2).
_UNSTABLE = '{ kind = "pid", kd = 1.0e4, label = "pid_unstable" }'


def write_sweep(tmp_path: Path, *, runs=3, controllers='["ftfism", "tsm"]', extra="", vary=_VARIED) -> Path:
    path = tmp_path / "sweep.toml"
    path.write_text(f'scenario = "paper_fig10_12_tsm"\n[sweep]\nruns = {runs}\nseed = 11\n'
                    f'controllers = {controllers}\n{_SIM}\n{extra}\n{vary}')
    return path


def run_cli(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="usv-mj")
    sweep_commands.add_subcommands(parser.add_subparsers())
    args = parser.parse_args(argv)
    return args.func(args)


def rows_of(out: Path, drop=("wall_time",)) -> list[dict]:
    _, rows = sweep.read_results(out / sweep.RESULTS_NAME)
    return sorted(({k: v for k, v in r.items() if k not in drop} for r in rows), key=lambda r: r["run_id"])


@pytest.fixture(scope="module")
def reference_rows(tmp_path_factory):
    """The uninterrupted sweep, in this process (workers = 0): the rows every other run must equal."""
    tmp = tmp_path_factory.mktemp("reference")
    path = write_sweep(tmp)
    sweep.run_sweep(sweep.load_sweep(path), tmp / "out", workers=0, out_label="OUT")
    return path, rows_of(tmp / "out")


# --- the sweep file -------------------------------------------------------------------------
def test_seeds_are_spawned_and_draws_depend_on_the_seed_alone(tmp_path):
    spec = sweep.load_sweep(write_sweep(tmp_path, runs=4))
    expected = [int(s.generate_state(1, np.uint64)[0] >> np.uint64(1)) for s in np.random.SeedSequence(11).spawn(4)]
    assert spec.sample_seeds() == expected
    other = sweep.load_sweep(write_sweep(tmp_path, runs=9))   # more runs: same first seeds, same draws
    assert other.sample_seeds()[:4] == expected
    assert sweep.draw(other, expected[2]) == sweep.draw(spec, expected[2])
    values = sweep.draw(spec, expected[0])
    assert list(values) == spec.varied_columns
    assert 1.0 <= values["usv0.eta0[1]"] <= 3.0 and values["usv0.nu0[0]"] in (0.0, 0.1)


def test_a_scenario_may_carry_its_own_sweep_table(tmp_path):
    from usv_mj.scenario import resolve
    text = resolve("paper_fig10_12_tsm").read_text() + '\n[sweep]\nruns = 2\nobservers = ["ftdo", "eso"]\n'
    path = tmp_path / "inline.toml"
    path.write_text(text)
    spec = sweep.load_sweep(path)
    assert [law.label for law in spec.controllers] == ["ftfism"]        # the scenario's own law
    assert [law.label for law in spec.observers] == ["ftdo", "eso"]
    assert [it.run_id(spec) for it in sweep.plan(spec)] == [
        "00000-ftfism-ftdo", "00000-ftfism-eso", "00001-ftfism-ftdo", "00001-ftfism-eso"]
    assert spec.scenario.simulation.duration == 80.0


@pytest.mark.parametrize("vary, message", [
    ('"eta0[4]" = { uniform = [0, 1] }', r"sweep.vary.eta0\[4\]: unknown target"),
    ('"eta0[0]" = { uniform = [2, 1] }', r"sweep.vary.eta0\[0\].uniform = \[2, 1\]: expected \[low, high\]"),
    ('"eta0[0]" = { uniform = [0, 1], normal = [0, 1] }', r"expected exactly one of uniform"),
    ('"waves.hs" = { uniform = [0.01, 0.05] }', r"sweep.vary.waves.hs: the scenario has no waves"),
    ('"eta0[0]" = { choice = [0.0], vessels = ["usv9"] }', r"sweep.vary.eta0\[0\].vessels = \['usv9'\]"),
])
def test_bad_variations_name_the_key(tmp_path, vary, message):
    with pytest.raises(ScenarioError, match=message):
        sweep.load_sweep(write_sweep(tmp_path, vary=f"[sweep.vary]\n{vary}"))


def test_bad_grid_and_keys_name_the_key(tmp_path):
    with pytest.raises(ScenarioError, match=r"sweep.controllers\[1\] = 'lqr': expected one of"):
        sweep.load_sweep(write_sweep(tmp_path, controllers='["ftfism", "lqr"]'))
    with pytest.raises(ScenarioError, match=r"sweep.run: unknown key"):
        sweep.load_sweep(write_sweep(tmp_path, extra="run = 3"))


def test_unit_variations_reproduce_the_nominal_disturbance(tmp_path):
    """scale 1, phase 0, shift 0: the sinusoids spec is the paper's d_leader exactly."""
    from usv_mj.environment import analytic
    spec = sweep.load_sweep(write_sweep(tmp_path, vary='[sweep.vary]\n"disturbance.scale" = { choice = [1.0] }\n'
                                                       '"disturbance.phase" = { choice = [0.0] }'))
    item = sweep.plan(spec)[0]
    scenario = sweep.varied_scenario(spec, item, sweep.draw(spec, item.seed))
    (reshaped,) = scenario.vessels[0].disturbance
    assert reshaped.kind == "sinusoids"
    t = np.linspace(0.0, 30.0, 301)
    explicit = DISTURBANCES.build(reshaped, n=1, rng=None, hulls=None)
    np.testing.assert_array_equal(explicit.acceleration(t), analytic.paper_leader().acceleration(t))


def test_model_errors_reach_the_laws_and_not_the_plant(tmp_path):
    from usv_mj import hydrodynamics as hd
    spec = sweep.load_sweep(write_sweep(tmp_path, vary='[sweep.vary]\n"model.added_mass" = { choice = [0.2] }'))
    item = sweep.plan(spec)[0]
    sim = sweep.build_simulation(spec, item, sweep.draw(spec, item.seed))
    true = CS2.hull
    assert sim.hulls[0] == true                                         # the plant
    law_mass = sim.groups[0].controller.input_map.mass[0]
    expected = hd.mass_matrix(hd.FleetParams((true.replace(**{p: 1.2 * getattr(true, p) for p in sweep.ADDED_MASS}),)))
    np.testing.assert_allclose(law_mass, expected[0], rtol=1e-12, atol=0.0)
    np.testing.assert_allclose(np.linalg.inv(sim.groups[0].observer.mass_inv[0]), expected[0], rtol=1e-12, atol=1e-12)
    assert not np.allclose(law_mass, hd.mass_matrix(sim.hulls[0]))


def test_model_errors_change_the_closed_loop(tmp_path):
    """The rebuilt laws are the ones that run (the compiled inner loop takes them from the groups).

    Damping errors change nothing: every law and observer here lumps C(nu) nu + D(nu) nu into the
    estimated disturbance and uses only M (docs/sweep.md)."""
    iae = {}
    for target, error in (("added_mass", 0.0), ("added_mass", 0.3), ("damping", 0.5)):
        path = write_sweep(tmp_path, runs=1, controllers='["tsm"]',
                           vary=f'[sweep.vary]\n"model.{target}" = {{ choice = [{error}] }}')
        spec = sweep.load_sweep(path)
        row = sweep.run_one(spec, sweep.plan(spec)[0])
        assert row["status"] == "ok"
        iae[target, error] = row["usv0.iae"]
    assert iae["added_mass", 0.3] != iae["added_mass", 0.0] == iae["damping", 0.5]


# --- running ---------------------------------------------------------------------------------
def test_rerun_command_reproduces_its_row(tmp_path, reference_rows, monkeypatch):
    path, rows = reference_rows
    row = next(r for r in rows if r["run_id"] == "00001-tsm-ftdo")
    argv = shlex.split(row["command"])
    assert argv[:3] == ["usv-mj", "sweep", str(path)]
    monkeypatch.chdir(tmp_path)
    assert run_cli(argv[1:] + ["--workers", "0", "--quiet"]) == 0
    out = Path(argv[argv.index("--out") + 1])
    (again,) = rows_of(out, drop=("wall_time", "command"))
    assert again == {k: v for k, v in row.items() if k != "command"}
    assert [p.name for p in (out / "logs").iterdir()] == ["00001-tsm-ftdo.mcap"]   # no temporary left
    from usv_mj import recording
    data = recording.read(out / "logs" / "00001-tsm-ftdo.mcap")
    assert float(data["usv0"]["t"][-1]) == pytest.approx(3.0)


def test_resume_after_an_interrupted_sweep_gives_the_same_rows(tmp_path, reference_rows):
    path, rows = reference_rows
    out = tmp_path / "out"
    out.mkdir()
    spec = sweep.load_sweep(path)
    sweep.run_sweep(spec, out, items=sweep.plan(spec)[:3], workers=0, out_label="OUT")
    results = out / sweep.RESULTS_NAME
    text = results.read_text()
    results.write_text(text[: text.rindex("\n", 0, len(text) - 1) + 40])   # a torn last row
    with pytest.raises(ScenarioError, match="already exists; pass --resume"):
        sweep.run_sweep(spec, out, workers=0)
    summary = sweep.run_sweep(spec, out, workers=0, resume=True, out_label="OUT")
    assert summary.skipped == 2 and summary.done == len(rows) - 2
    assert rows_of(out) == rows


_CHILD = """
import argparse, sys
from usv_mj import sweep
from usv_mj.cli import sweep_commands
parser = argparse.ArgumentParser()
sweep_commands.add_subcommands(parser.add_subparsers())
args = parser.parse_args(sys.argv[1:])
sys.exit(args.func(args))
"""


def test_resume_after_a_killed_sweep_gives_the_same_rows(tmp_path, reference_rows):
    """SIGKILL the sweep process once two rows are on disk, then --resume."""
    import os
    import signal
    import subprocess
    import sys
    import time
    path, rows = reference_rows
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    argv = [sys.executable, "-c", _CHILD, "sweep", str(path), "--out", "OUT", "--workers", "0", "--quiet"]
    child = subprocess.Popen(argv, cwd=tmp_path, env=env)
    results = tmp_path / "OUT" / sweep.RESULTS_NAME
    deadline = time.monotonic() + 60.0
    while child.poll() is None and time.monotonic() < deadline:
        if results.exists() and results.read_text().count("\n") >= 3:   # header + 2 rows
            child.send_signal(signal.SIGKILL)
            break
        time.sleep(0.01)
    child.wait()
    shutil.move(tmp_path / "OUT", out)
    summary = sweep.run_sweep(sweep.load_sweep(path), out, workers=0, resume=True, out_label="OUT")
    assert child.returncode == -signal.SIGKILL and summary.skipped >= 2
    assert rows_of(out) == rows


def test_resume_refuses_another_sweep(tmp_path, reference_rows):
    path, _ = reference_rows
    out = tmp_path / "out"
    spec = sweep.load_sweep(path)
    sweep.run_sweep(spec, out, items=sweep.plan(spec)[:1], workers=0)
    other = sweep.load_sweep(write_sweep(tmp_path, runs=5))
    with pytest.raises(ScenarioError, match="written by a different sweep"):
        sweep.run_sweep(other, out, workers=0, resume=True)


def test_diverging_and_failing_runs_are_rows(tmp_path):
    path = write_sweep(tmp_path, runs=3, controllers=f'["ftfism", {_UNSTABLE}]',
                       vary='[sweep.vary]\n"model.m" = { choice = [0.0, -2.0] }')
    summary = sweep.run_sweep(sweep.load_sweep(path), tmp_path / "out", workers=0)
    rows = rows_of(tmp_path / "out")
    assert summary.done == 6 and summary.counts["diverged"] >= 1 and summary.counts["error"] >= 1
    by_status = {}
    for r in rows:
        by_status.setdefault((r["controller"], r["usv0.model.m"]), r)
    for (controller, m_error), r in by_status.items():
        if m_error == "-2.0":   # m (1 - 2) < 0 in the laws' model: refused with the parameter's message
            assert r["status"] == "error" and "expected a mass" in r["error"]
            assert r["usv0.rms_position_error"] == ""
        elif controller == "pid_unstable":
            assert r["status"] == "diverged" and 0.0 < float(r["diverged_at"]) < 3.0
        else:
            assert r["status"] == "ok" and r["diverged_at"] == ""
    assert set(by_status) == {(c, m) for c in ("ftfism", "pid_unstable") for m in ("0.0", "-2.0")}


def test_local_pool_retries_a_dead_worker(tmp_path, reference_rows, monkeypatch):
    """A worker killed mid-batch (os._exit, as by a segfault) is resubmitted once: same rows."""
    path, rows = reference_rows
    monkeypatch.setenv(sweep.FAULT_ENV, f"crash-once:{tmp_path / 'crashed'}")
    spec = sweep.load_sweep(path)
    summary = sweep.run_sweep(spec, tmp_path / "out", workers=2, out_label="OUT")
    assert (tmp_path / "crashed").exists() and summary.counts["error"] == 0
    assert rows_of(tmp_path / "out") == rows


@pytest.mark.ray
def test_ray_gives_the_rows_of_local(tmp_path, reference_rows):
    """A local Ray instance on 127.0.0.1 (every Ray server on loopback), and the in-process rows."""
    pytest.importorskip("ray", reason="the optional Ray extra (pip install 'usv-mj[ray]') is not installed")
    path, rows = reference_rows
    with sweep.local_ray(2) as ray:
        assert ray.nodes()[0]["NodeManagerAddress"] == "127.0.0.1"
        assert ray.get_runtime_context().gcs_address.startswith("127.0.0.1:")
        summary = sweep.run_sweep(sweep.load_sweep(path), tmp_path / "out", backend="ray", workers=2,
                                  out_label="OUT")
    assert summary.counts == {"ok": len(rows), "diverged": 0, "error": 0}
    assert rows_of(tmp_path / "out") == rows


def test_report_has_plots_rates_and_worst_commands(tmp_path, reference_rows):
    path, rows = reference_rows
    out = tmp_path / "out"
    shutil.copytree(Path(path).parent / "out", out)
    assert run_cli(["sweep-report", str(out), "--html"]) == 0
    report = (out / "report.md").read_text()
    for name, *_ in __import__("usv_mj.sweep_report", fromlist=["PLOTS"]).PLOTS:
        assert (out / name).stat().st_size > 1000 and f"]({name})" in report
    assert "| ftfism + ftdo | 3 | 3 (100 %) | 0 | 0 |" in report
    assert rows[0]["command"] in report and (out / "report.html").is_file()
    with open(out / "results.csv", newline="") as f:
        assert len(list(csv.reader(f))) == len(rows) + 1


def test_cli_errors_are_one_line_exit_2(tmp_path, capsys):
    """Through ``usv_mj.cli.main``."""
    from usv_mj import cli
    bad = write_sweep(tmp_path, vary='[sweep.vary]\n"eta0[9]" = { uniform = [0, 1] }')
    assert cli.main(["sweep", str(bad), "--out", str(tmp_path / "out"), "--workers", "0"]) == cli.EXIT_USAGE
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "sweep.vary.eta0[9]: unknown target" in err
    assert cli.main(["sweep-report", str(tmp_path / "nowhere")]) == cli.EXIT_USAGE
    assert "no results.csv" in capsys.readouterr().err
