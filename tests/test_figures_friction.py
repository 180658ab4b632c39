"""The figures' friction points of issue 13: legends outside the data, units on every axis, the
run named by its controller (not its output folder), an aspect that fits a long track."""
import matplotlib

matplotlib.use("Agg")
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from usv_mj import plotting, run  # noqa: E402
from usv_mj.cli.common import load  # noqa: E402
from usv_mj.figures import paper_figures  # noqa: E402


@pytest.fixture
def drawn(monkeypatch):
    """Every figure paper_figures saves: (name, figure, renderer) as it is saved."""
    figures = []
    original = Figure.savefig

    def record(fig, path, *args, **kwargs):
        result = original(fig, path, *args, **kwargs)
        canvas = FigureCanvasAgg(fig)
        canvas.draw()
        figures.append((str(path), fig, canvas.get_renderer()))
        return result
    monkeypatch.setattr(Figure, "savefig", record)
    return figures


def _long_track_run():
    """A 250 m x 20 m track (the issue's example), two vessels."""
    t = np.linspace(0, 80, 401)
    base = np.stack([250 * t / 80, 20 * np.sin(t / 80 * np.pi), np.zeros_like(t)], -1)
    eta_d = np.stack([base, base + [0, 5, 0]], 1)
    return {"t": t, "eta": eta_d + 0.2, "nu": np.ones_like(eta_d), "eta_d": eta_d,
            "eta_d_dot": np.gradient(eta_d, t, axis=0), "tau": np.zeros_like(eta_d),
            "delta": np.ones_like(eta_d), "delta_hat": 0.9 * np.ones_like(eta_d)}


def test_legends_sit_outside_the_axes_and_every_axis_has_a_unit(drawn, tmp_path):
    paper_figures({"ftfism+ftdo": _long_track_run()}, tmp_path, names=["leader", "follower"])
    assert len(drawn) == 13  # 5 per vessel, 3 fleet figures
    for name, fig, renderer in drawn:
        for ax in fig.axes:
            assert "[" in ax.get_ylabel(), (name, ax.get_ylabel())  # a unit: "x [m]"
            legend = ax.get_legend()
            if legend is not None:  # before: inside, over the curves
                box, frame = legend.get_window_extent(renderer), ax.get_window_extent(renderer)
                assert box.x0 >= frame.x1 - 1, (name, box, frame)
                texts = [t.get_text() for t in legend.get_texts()]
                assert all(("leader" in s or "follower" in s) and "ftfism+ftdo" in s
                           or s.startswith(("leader", "follower")) for s in texts), (name, texts)
        assert any("[" in ax.get_xlabel() for ax in fig.axes), name


def test_a_long_track_gets_a_wide_axes_box_not_a_sliver(drawn, tmp_path):
    paper_figures({"ftfism+ftdo": _long_track_run()}, tmp_path, names=["leader", "follower"])
    (fig, renderer), = [(f, r) for n, f, r in drawn if n.endswith("fleet_track.png")]
    box = fig.axes[0].get_window_extent(renderer)
    # A 250 x 20 m track: the box takes the data's aspect, clipped to 4:1 (measured 3.82 with the
    # title and labels); equal
    # axes in a square figure (before) gave a box whose data filled a 250:20 sliver of it.
    assert 3.0 <= box.width / box.height <= 4.5, box


def test_figures_from_a_log_name_the_controller_not_the_folder(tmp_path, monkeypatch):
    folder = tmp_path / "my_output_folder"
    folder.mkdir()
    run.simulate(load("head_on", duration=0.3), folder)
    seen = {}
    monkeypatch.setattr(plotting, "paper_figures", lambda results, out: seen.update(results) or [])
    plotting.figures_from_log(folder / "run.mcap", tmp_path / "figs")
    (label,) = seen
    assert label == plotting.run_label(folder / "run.mcap") and "my_output_folder" not in label
    assert label == "ftfism", label  # head_on: both vessels FTFISM, no observer
