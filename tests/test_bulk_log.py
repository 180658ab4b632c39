"""The bulk log encoder (usv_mj.recording.bulk, blocks, pending) writes exactly the messages the
per-record reference encoder writes (``Recorder(bulk=False)``), byte for byte."""
from __future__ import annotations

import math

import numba
import numpy as np
import pytest
from mcap.reader import make_reader

from usv_mj import run as usv_run
from usv_mj.recording import Recorder, bulk, recorder
from usv_mj.scenario import load
from usv_mj.sim import Simulation


@numba.njit
def _format_all(values, precision, out, ends):
    pos = 0
    for k in range(values.size):
        end = bulk._format_g(values[k], precision, bulk.POW10, out, pos)
        ends[k] = end
        if end >= 0:
            pos = end


def _hard_values(rng) -> np.ndarray:
    n = 200_000
    return np.concatenate([
        rng.normal(size=n) * 10.0 ** rng.integers(-300, 300, n),           # every decade
        rng.normal(size=n) * 10.0 ** rng.integers(-6, 6, n),               # what states hold
        rng.integers(0, 2**63, n, dtype=np.uint64).view(np.float64),       # any bit pattern
        [float(f"{rng.integers(10**11, 10**12)}5e{rng.integers(-20, 20)}") for _ in range(20_000)],  # near ties
        [float(f"{rng.integers(1, 10**6)}e{rng.integers(-30, 30)}") for _ in range(20_000)],  # short decimals
        rng.integers(-10**6, 10**6, 20_000).astype(float),
        [0.0, -0.0, 1e-5, 1e-4, 9.99999999999e-5, 1e11, 1e12, 1e16, 123456789012.5, 999999999999.5,
         999999999999.4, 9.999999999995, 0.1, 1 / 3, 5e-324, 2.2250738585072014e-308, 1.7976931348623157e308,
         math.pi * 1e250, math.pi * 1e-250, math.nan, math.inf, -math.inf]])


@pytest.mark.parametrize("precision", [12, 1, 6, 15])
def test_the_compiled_formatter_is_printf_or_hands_the_number_back(precision):
    values = _hard_values(np.random.default_rng(precision))
    out = np.empty(values.size * 32, np.uint8)
    ends = np.empty(values.size, np.int64)
    _format_all(values, precision, out, ends)
    ok = ends >= 0
    starts = np.concatenate([[0], ends[ok][:-1]])
    text = out.tobytes()
    got = [text[a:b].decode() for a, b in zip(starts, ends[ok])]
    expected = [f"%.{precision}g" % v for v in values[ok].tolist()]
    assert got == expected
    assert not ok[~np.isfinite(values)].any()
    # handed back: non-finite, beyond 1e+-250, or within 1e-9 of a tie: among state-like values
    # (second block) measured 0 of 200,000 for each precision
    states = slice(200_000, 400_000)
    assert (~ok[states]).mean() < 1e-4


def _messages(path) -> list[tuple]:
    with open(path, "rb") as f:
        return [(c.topic, m.log_time, m.publish_time, m.sequence, bytes(m.data))
                for _, c, m in make_reader(f).iter_messages(log_time_order=False)]


def _log(tmp_path, name: str, **options) -> list[tuple]:
    init = recorder.Recorder.__init__

    def with_options(self, *args, **kwargs):
        init(self, *args, **{**kwargs, **options})
    recorder.Recorder.__init__ = with_options
    try:
        sim = Simulation(load(name).with_simulation(duration=2.0))
        path = tmp_path / f"{name}-{'-'.join(f'{k}{v}' for k, v in options.items())}.mcap"
        usv_run.record(sim, path, {"seed": "1"})
    finally:
        recorder.Recorder.__init__ = init
    return _messages(path)


@pytest.mark.parametrize("name", ["paper_fig13_15_formation", "cybership2_los_formation"])
def test_a_bundled_scenario_logs_the_same_bytes_as_the_reference_encoder(tmp_path, name):
    reference = _log(tmp_path, name, bulk=False)
    assert _log(tmp_path, name) == reference  # bulk, writer thread
    assert _log(tmp_path, name, background=False) == reference
    topics = {topic for topic, *_ in reference}
    assert {"/tf", "/scene"} <= topics and any(t.endswith("/state") for t in topics)


def _write(path, states, **options):
    vessels = ["a", "b"]
    with Recorder(path, vessels=vessels, **options) as rec:
        for k, state in enumerate(states):
            rec.write_state(k / 100, state)
            if k in (5, 300):
                rec.write_event(k / 100, "/events/contact", {"body1": "a", "k": k})
            if k == 310:
                rec.write_scene(k / 100, hulls={"a": (1.0, 0.3, 0.2)})
    return _messages(path)


def test_non_finite_values_events_and_many_chunks_match_the_reference(tmp_path):
    rng = np.random.default_rng(3)
    states = []
    for k in range(700):
        eta = rng.normal(size=(2, 3)) * 10.0 ** rng.integers(-8, 8, (2, 3))
        extra = rng.normal(size=(2, 2))
        if k % 7 == 0:
            extra[k % 2, k % 3 % 2] = [math.nan, math.inf, -math.inf][k % 3]
        states.append({"eta": eta, "nu": -eta, "z_hat": extra, "s": rng.normal(size=2)})
    reference = _write(tmp_path / "ref.mcap", states, bulk=False, chunk_size=4096)
    assert _write(tmp_path / "bulk.mcap", states, chunk_size=4096) == reference
    assert _write(tmp_path / "sync.mcap", states, chunk_size=4096, background=False) == reference
    assert b"null" in b"".join(m[-1] for m in reference)


def test_a_failing_write_on_the_writer_thread_is_raised_in_the_caller(tmp_path, monkeypatch):
    from usv_mj.recording import mcap_writer
    calls = {"n": 0}
    real = mcap_writer.WriteThrough.write

    def fails_later(self, data):
        calls["n"] += 1
        if calls["n"] > 8:
            raise OSError(28, "No space left on device")
        return real(self, data)
    monkeypatch.setattr(mcap_writer.WriteThrough, "write", fails_later)
    state = {"eta": np.zeros((2, 3)), "nu": np.zeros((2, 3))}
    rec = Recorder(tmp_path / "full.mcap", vessels=["a", "b"], chunk_size=1024)
    with pytest.raises(OSError, match="No space"):
        for k in range(100_000):
            rec.write_state(k / 100, state)
    with pytest.raises(OSError):
        rec.close()
    assert rec.closed


def test_a_lower_state_rate_thins_the_log_not_the_metrics(tmp_path):
    from usv_mj import recording
    from usv_mj.scenario import ScenarioError
    scenario = load("paper_fig13_15_formation").with_simulation(duration=1.0, state_rate=20.0)
    result = usv_run.record(Simulation(scenario), tmp_path / "thin.mcap", {})
    logged = recording.read(tmp_path / "thin.mcap")
    assert len(result.arrays["t"]) == 101  # the history keeps log_rate (100 Hz)
    np.testing.assert_array_equal(logged["usv1"]["t"], result.arrays["t"][::5])
    np.testing.assert_allclose(logged["usv1"]["eta"], result.arrays["eta"][::5, 1], rtol=1e-11, atol=1e-12)
    counts = {}
    for topic, *_ in _messages(tmp_path / "thin.mcap"):
        counts[topic] = counts.get(topic, 0) + 1
    assert counts["/tf"] == counts["/usv0/pose"] == counts["/usv0/state"] == 21
    with pytest.raises(ScenarioError, match=r"simulation.state_rate = 30.0: expected log_rate 100 Hz divided"):
        load("paper_fig13_15_formation").with_simulation(state_rate=30.0)


def test_finite_records_refuse_a_non_finite_core_field_only():
    from usv_mj.sim import SimulationDiverged
    logged = []

    class Sink:
        def write_state(self, t, record):
            logged.append(t)
    records = usv_run.FiniteRecords(Sink(), ["a", "b"])
    ok = {"eta": np.zeros((2, 3)), "tau": np.full((2, 3), 1e308), "s": np.full((2, 1), math.nan)}
    records.write_state(0.0, ok)  # the core sum overflows to inf, yet every value is finite
    bad = {**ok, "tau": np.array([[0.0, 0.0, 0.0], [0.0, math.inf, 0.0]])}
    with pytest.raises(SimulationDiverged, match="non-finite tau of b"):
        records.write_state(0.01, bad)
    assert logged == [0.0]
