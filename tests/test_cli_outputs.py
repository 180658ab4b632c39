"""plot and replay work on a log written by an earlier run, without re-simulating."""
import imageio_ffmpeg
import numpy as np

from usv_mj import cli

SCENARIO = """
[simulation]
duration = 2.0
timestep = 0.001
log_rate = 50.0

[[vessels]]
name = "usv0"
eta0 = [0.0, 2.0, 0.0]
reference = { kind = "paper_td2" }
disturbance = { kind = "paper_leader" }
observer = { kind = "ftdo" }
controller = { kind = "ftfism" }

[[vessels]]
name = "usv1"
eta0 = [0.0, -6.0, 0.0]
controller = { kind = "open_loop", tau = [2.0, 0.0, 0.2] }
"""


def test_plot_and_replay_from_an_earlier_log(tmp_path, capsys):
    scenario = tmp_path / "two.toml"
    scenario.write_text(SCENARIO)
    out = tmp_path / "run"
    assert cli.main(["run", str(scenario), "--out", str(out), "--quiet"]) == 0
    scenario.unlink()  # the log alone must be enough from here on
    log = out / "run.mcap"

    figures = tmp_path / "figures"
    assert cli.main(["plot", str(log), "--out", str(figures)]) == 0
    names = {p.name for p in figures.glob("*.png")}
    assert {"usv0_track.png", "usv0_observer.png", "usv1_position.png", "fleet_track.png"} <= names
    assert all(p.stat().st_size > 10_000 for p in figures.glob("*.png"))

    video = tmp_path / "replay.mp4"
    assert cli.main(["replay", str(log), "--video", str(video), "--fps", "10", "--width", "320", "--height", "240"]) == 0
    reader = imageio_ffmpeg.read_frames(str(video))
    meta = next(reader)
    frames = [np.frombuffer(f, np.uint8) for f in reader]
    assert meta["size"] == (320, 240)
    assert len(frames) == 21  # 2 s at 10 fps, both ends
    assert frames[0].std() > 1.0 and np.abs(frames[0].astype(int) - frames[-1]).mean() > 0.1
    assert cli.main(["replay", str(log), "--video", str(video)]) == 2  # never overwrites
    assert "already exists" in capsys.readouterr().err


def test_bounds_report_shows_only_the_bounds_of_the_configured_laws():
    from usv_mj.compare import bounds_report, variant
    from usv_mj.scenario import load
    paper = load("paper_fig10_12_tsm").with_simulation(duration=4.0)
    report = bounds_report(paper)
    # every bound row names its gains: Table 2's and the scenario's own (the project `ftdo` default)
    assert "| eq. 20 as printed (Theorem 1) | Table 2 (alpha = 0.15, 0.15, 0.15; beta = 0.85, 1.15) | 44.50 s |" in report
    assert "| eq. 20 as printed (Theorem 1) | project `ftdo` default (alpha = 10, 10, 40;" in report
    assert "| 0.6676 s |" in report and "| 9.293 s |" in report  # eq. 36, Table 2
    other = bounds_report(variant(paper, "backstepping", "eso"))
    assert "## bounds" not in other and "| position error < 0.05 m (and stays) |" in other
