"""The CLI friction points of issue 13, one test each (the rest: test_cli_catalog.py for
--version, scenarios and help markup; test_metrics_json.py; test_channel_schemas.py)."""
import argparse
import json

import pytest

from usv_mj import cli, run
from usv_mj.cli import commands, common
from usv_mj.cli.common import load
from usv_mj.sweep import execute

from kinds import GOOD  # the shared short open-loop scenario


@pytest.fixture
def scenario_file(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(GOOD)
    return path


def test_a_bad_chase_camera_fails_before_the_run(scenario_file, tmp_path, capsys):
    out = tmp_path / "out"
    code = cli.main(["run", str(scenario_file), "--out", str(out), "--video", "--camera", "chase:usv9", "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "Traceback" not in err  # before: a traceback, exit 1
    assert err.startswith("usv-mj: error: --camera chase:usv9: no vessel 'usv9'; expected chase:<one of usv0>")
    assert not (out / "run.mcap").exists() and not (out / "run.mcap.partial").exists()  # nothing simulated


@pytest.mark.parametrize("command", [["info"], ["plot", "--out", "figs"], ["replay", "--video", "v.mp4"],
                                     ["recover", "--out", "r.mcap"], ["export", "--ros2", "--out", "r.mcap"]])
def test_a_non_mcap_file_is_refused_by_every_log_command(command, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "metrics.json").write_text('{"duration": 1.0}\n')
    argv = [command[0], "metrics.json", *command[1:]]
    assert cli.main(argv) == 2  # before: info printed "TRUNCATED" and exited 0; plot said "min() arg is an empty sequence"
    assert capsys.readouterr().err == "usv-mj: error: metrics.json: not an MCAP file (no MCAP magic at its start)\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["metrics.json"]  # nothing written


def test_every_argument_of_every_command_has_help():
    parser = cli._parser()
    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    missing = [f"{name} {a.option_strings or a.dest}" for name, p in sub.choices.items() for a in p._actions
               if not isinstance(a, argparse._HelpAction) and not (a.help or "").strip()]
    assert not missing, missing  # before: --width/--height/--fps, compare --controllers, ...
    run_help = sub.choices["run"].format_help()
    assert "frame width [px]" in run_help and "frames per second" in run_help


# 0.3 s is shorter than head_on's settle_after (5 s): compare's RMS over an empty window warns
# (numpy's "Mean of empty slice", re-shown by the CLI after the command; noted, not this test's
# subject, and not silenced: a filter cannot reach the CLI's warnings.showwarning).
def test_compare_takes_no_video_options_and_writes_no_table4_for_other_scenarios(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:  # argparse: unknown option, exit 2
        cli.main(["compare", "head_on", "--out", str(tmp_path / "c"), "--video"])
    assert exc.value.code == 2
    assert cli.main(["compare", "head_on", "--controllers", "ftfism", "--duration", "0.3", "--out",
                     str(tmp_path / "c"), "--quiet"]) == 0
    assert sorted(p.name for p in (tmp_path / "c").iterdir() if p.suffix in (".md", ".json")) == [
        "comparison.json", "comparison.md"]  # before: table4.md for any scenario


def test_the_console_summary_says_what_metrics_json_says(tmp_path):
    _, report = run.simulate(load("paper_fig13_15_formation", duration=1.0), tmp_path)
    text = commands.summary(report, tmp_path)
    written = json.loads((tmp_path / "metrics.json").read_text())
    for name, f in written["formation"]["followers"].items():  # before: no formation line, no collisions
        assert f"{name}: formation settling" in text and "final formation error" in text
    assert f"fleet: {written['fleet']['collisions']} collisions, minimum separation" in text
    assert f"{written['fleet']['min_separation']:.4g} m" in text
    for e in written["envelope_excursions"]:
        assert f"{e['vessel']}: {e['quantity']}" in text


def test_progress_lines_when_stderr_is_not_a_terminal(scenario_file, tmp_path, capsys):
    assert cli.main(["run", str(scenario_file), "--out", str(tmp_path / "o")]) == 0
    lines = capsys.readouterr().err.splitlines()  # pytest's capture: not a terminal
    assert lines == [f"simulating: {p:3d}%" for p in range(10, 101, 10)], lines  # before: nothing at all
    assert cli.main(["run", str(scenario_file), "--out", str(tmp_path / "q"), "--quiet"]) == 0
    assert capsys.readouterr().err == ""


def test_sweep_progress_lines_when_stderr_is_not_a_terminal(capsys, monkeypatch):
    monkeypatch.delenv("USV_MJ_PROGRESS", raising=False)
    bar = execute._bar(False, 40, 0)
    for _ in range(20):
        bar.set_postfix_str("diverged 0, error 0")
        bar.update(2)
    bar.close()
    lines = capsys.readouterr().err.splitlines()
    assert lines == [f"sweep: {4 * k}/40 runs ({10 * k}%), diverged 0, error 0" for k in range(1, 11)], lines
    assert execute._bar(True, 40, 0).disable  # --quiet: tqdm, disabled


def test_progress_of_a_video_run_is_split_between_simulation_and_encoding(capsys):
    progress = common.Progress(False, "simulating", split=50.0)
    for t in range(11):
        progress.simulation(t / 10, 1.0)
    for frames in range(0, 31, 3):
        progress.video(frames, 30)
    lines = capsys.readouterr().err.splitlines()
    assert lines[:5] == [f"simulating: {p:3d}%" for p in (10, 20, 30, 40, 50)]
    assert lines[5:] == [f"encoding video: {p:3d}%" for p in (60, 70, 80, 90, 100)], lines


@pytest.mark.parametrize("argv, message", [
    (["run", "head_on", "--duration", "-1"], "simulation.duration = -1.0: expected a number > 0"),
    (["run", "head_on", "--duration", "nan"], "simulation.duration = nan: expected a number > 0"),
    (["run", "no_such_scenario"], "no_such_scenario"),
    (["run", "head_on", "--out", "a_file"], "--out a_file: exists and is not a folder"),
    (["run", "head_on", "--video", "--width", "-5"], "--width -5"),
])
def test_bad_arguments_fail_before_the_run_with_one_line(argv, message, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "a_file").write_text("")
    if "--out" not in argv:
        argv = [*argv, "--out", "o"]
    assert cli.main([*argv, "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err and "Traceback" not in err, err
    assert not (tmp_path / "o" / "run.mcap").exists() and not (tmp_path / "o" / "run.mcap.partial").exists()
