"""The bulk log encoder for fleets with 6-DOF vessels (mixed fleets included) and the deferred
``/sea/surface`` messages write the very file the per-record reference encoder writes
(``Recorder(bulk=False)``), byte for byte."""
from __future__ import annotations

import math

import numba
import numpy as np
import pytest
from test_bulk_log import _hard_values

from usv_mj import run as usv_run
from usv_mj.recording import Recorder, blocks, bulk, recorder
from usv_mj.scenario import load
from usv_mj.sim import Simulation


@numba.njit
def _repr_all(values, out, ends):
    pos = 0
    for k in range(values.size):
        end = bulk._format_repr(values[k], bulk.POW10, out, pos)
        ends[k] = end
        if end >= 0:
            pos = end


def test_the_compiled_repr_is_pythons_or_hands_the_number_back():
    """What a state message with a non-finite number holds (the reference's ``null`` template)."""
    rng = np.random.default_rng(11)
    hard = _hard_values(rng)
    ties = np.concatenate([rng.integers(2**50, 2**53, 20_000) + 0.5, rng.integers(2**49, 2**52, 20_000) + 0.25,
                           rng.integers(1, 2**20, 20_000) * 2.0 ** rng.integers(-30, 30, 20_000)])
    short = np.array([float(f"{rng.integers(1, 10**4)}e{rng.integers(-8, 8)}") for _ in range(20_000)])
    values = np.concatenate([hard[np.isfinite(hard)], ties, -ties, short, 10.0 ** np.arange(-249, 16)])
    out = np.empty(values.size * 32, np.uint8)
    ends = np.empty(values.size, np.int64)
    _repr_all(values, out, ends)
    ok = ends >= 0
    text = out.tobytes()
    got = [text[a:b].decode() for a, b in zip(np.concatenate([[0], ends[ok][:-1]]), ends[ok])]
    assert got == [repr(v) for v in values[ok].tolist()]
    # handed back: beyond 1e+-250, or within 1e-12 (units of the 17th digit) of an end of the
    # rounding interval (e.g. integers beyond 2^53); measured: none among state-like values, short
    # decimals, ties, powers of ten up to 1e15; 0.07 % of the rest in range
    assert ok[200_000:400_000].all() and ok[-(2 * ties.size + short.size + 265):].all()
    in_range = ((np.abs(values) >= 1e-250) & (np.abs(values) <= 1e250)) | (values == 0.0)
    assert (~ok[in_range]).mean() < 0.002 and not ok[~in_range].any()


@pytest.fixture
def reproducible(monkeypatch):
    """Files that depend on nothing but their content: no wall-clock flush, a fixed creation time."""
    monkeypatch.setattr(recorder, "FLUSH_INTERVAL_S", math.inf)
    monkeypatch.setattr(recorder.time, "time_ns", lambda: 1_700_000_000_000_000_000)
    return {"created_utc": "2026-12-23T00:00:00+00:00", "command_line": "usv-mj run x.toml"}


def _record(tmp_path, name: str, duration: float, metadata: dict, **options) -> bytes:
    init = recorder.Recorder.__init__

    def with_options(self, *args, **kwargs):
        init(self, *args, **{**kwargs, **options})
    recorder.Recorder.__init__ = with_options
    try:
        sim = Simulation(load(name).with_simulation(duration=duration))
        path = tmp_path / f"{name}-{'-'.join(f'{k}{v}' for k, v in options.items())}.mcap"
        usv_run.record(sim, path, metadata)
    finally:
        recorder.Recorder.__init__ = init
    return path.read_bytes()


@pytest.mark.parametrize("name, duration", [("otter_step", 1.0), ("mixed_fleet", 1.0), ("otter_waves", 1.2)])
def test_a_6dof_scenario_logs_the_reference_file_byte_for_byte(tmp_path, reproducible, name, duration):
    reference = _record(tmp_path, name, duration, reproducible, bulk=False)
    assert _record(tmp_path, name, duration, reproducible) == reference  # bulk, writer thread
    assert _record(tmp_path, name, duration, reproducible, background=False) == reference
    assert b"usv_mj.VesselState6" in reference
    assert (b"/sea/surface" in reference) == (name == "otter_waves")


def test_the_bulk_encoder_takes_6dof_and_mixed_fleets():
    sim = Simulation(load("mixed_fleet"))
    used = []
    real = blocks.StateBlocks.__init__

    def spy(self, *args, **kwargs):
        used.append(args[4] is not None)  # the per-row message layouts
        real(self, *args, **kwargs)
    blocks.StateBlocks.__init__ = spy
    try:
        with Recorder("/dev/null", vessels=sim.names) as rec:
            n = len(sim.names)
            rec.write_state(0.0, {"eta": np.zeros((n, 3)), "nu": np.zeros((n, 3)),
                                  "eta6": np.full((n, 6), [[0.0]] * 2 + [[math.nan]] * (n - 2)),
                                  "nu6": np.full((n, 6), [[0.0]] * 2 + [[math.nan]] * (n - 2))})
    finally:
        blocks.StateBlocks.__init__ = real
    assert used and all(used)


def _mixed_states(rng, count: int) -> list[dict]:
    """Vessel a 6-DOF, b planar, c 6-DOF; angles of any size; non-finite values here and there,
    among them a 6-DOF row's eta6 (its pose then falls back to the planar one, as the reference's),
    and numbers the compiled formatters hand back (``StateBlocks._splice``)."""
    states = []
    for k in range(count):
        eta6 = rng.normal(size=(3, 6)) * [5.0, 5.0, 0.3, 2.0, 2.0, 7.0]
        nu6 = rng.normal(size=(3, 6))
        eta6[1] = nu6[1] = math.nan
        extra = rng.normal(size=(3, 2)) * 10.0 ** rng.integers(-8, 8, (3, 2))
        if k % 5 == 0:
            extra[k % 3, k % 2] = [math.nan, math.inf, -math.inf][k % 3]
        if k % 11 == 0:
            eta6[2 * (k % 2), 3 + k % 3] = math.nan if k % 3 else math.inf
        if k % 13 == 0:
            nu6[0, k % 6] = -math.inf
        if k % 17 == 0:  # beyond the compiled formatters' range: the message is the reference's own
            extra[1, 0] = 1e300
        if k % 19 == 0:
            nu6[2, 1] = -1.5e-300
        eta = eta6[:, [0, 1, 5]].copy()
        eta[1] = rng.normal(size=3) * 4.0
        states.append({"eta": eta, "nu": rng.normal(size=(3, 3)), "eta6": eta6, "nu6": nu6, "z_hat": extra})
    return states


def _write(path, states, metadata, **options) -> bytes:
    with Recorder(path, vessels=["a", "b", "c"], metadata=metadata, chunk_size=8192, **options) as rec:
        for k, state in enumerate(states):
            rec.write_state(k / 100, state)
            if k in (0, 150, 300, 400, 599):  # 4096 // 7 = 585 -> 256 instants a block: at its ends too
                rec.write_scene_update_later(k / 100, "/sea/surface", lambda k=k: bytes([k % 256]) * (100 + k))
            if k in (150, 256, 599):
                rec.write_event(k / 100, "/events/contact", {"body1": "a", "k": k})
    return path.read_bytes()


def test_non_finite_6dof_values_and_deferred_messages_write_the_reference_file(tmp_path, reproducible):
    states = _mixed_states(np.random.default_rng(5), 600)
    reference = _write(tmp_path / "ref.mcap", states, reproducible, bulk=False)
    assert _write(tmp_path / "bulk.mcap", states, reproducible) == reference
    assert _write(tmp_path / "sync.mcap", states, reproducible, background=False) == reference
    assert b"null" in reference and b"usv_mj.VesselState6" in reference
