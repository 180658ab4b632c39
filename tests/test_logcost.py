"""What keeps logging off the run's critical path changes no byte of the log: the writer thread
shared by a process's recorders (and a forked child's own), blocks offered to the idle thread,
schema and channel records serialized once, the sea's components JSON and grid factors kept."""
from __future__ import annotations

import json
import multiprocessing
import os
import threading

import numpy as np
import pytest
from mcap.reader import make_reader

from usv_mj import run as usv_run
from usv_mj.environment.waves import Waves
from usv_mj.recording import Recorder, pending
from usv_mj.recording import sea as sea_log
from usv_mj.scenario import load
from usv_mj.sim import Simulation


def _states(k: int, n: int = 2) -> list[dict]:
    rng = np.random.default_rng(k)
    return [{"eta": rng.normal(size=(n, 3)), "nu": rng.normal(size=(n, 3)), "s": rng.normal(size=n)}
            for _ in range(k)]


def _log(path, states, **kwargs) -> list[tuple]:
    """``states`` logged in blocks of 7 instants; the messages read back."""
    with Recorder(path, vessels=["a", "b"], **kwargs) as rec:
        t = np.arange(len(states)) / 100
        for s in range(0, len(states), 7):
            rec.write_block(t[s:s + 7], {k: np.stack([x[k] for x in states[s:s + 7]]) for k in states[0]})
    with open(path, "rb") as f:
        return [(c.topic, m.log_time, m.data) for _, c, m in make_reader(f).iter_messages()]


def test_offered_blocks_and_the_shared_thread_write_the_reference_bytes(tmp_path):
    states = _states(600)
    reference = _log(tmp_path / "ref.mcap", states, bulk=False, chunk_size=4096)
    for k in range(3):  # three recorders, one after the other, on the process's one thread
        assert _log(tmp_path / f"bulk{k}.mcap", states, chunk_size=4096) == reference
    assert pending._Thread.jobs is not None


def test_a_block_is_offered_to_the_idle_thread_once_it_holds_a_few_instants(tmp_path):
    rec = Recorder(tmp_path / "offer.mcap", vessels=["a", "b"])
    rec._pending.settle()
    fields = {"eta": np.zeros((3, 2, 3)), "nu": np.zeros((3, 2, 3))}
    rec.write_block(np.arange(3) / 100, fields)  # the first instant fixes the layout; 3 < capacity // OFFER_FRACTION
    block = rec._pending.pending.block
    assert len(block) == 3 and block.capacity // pending.OFFER_FRACTION > 3
    few = block.capacity // pending.OFFER_FRACTION
    fields = {k: np.zeros((few, 2, 3)) for k in fields}
    rec.write_block(np.arange(3, 3 + few) / 100, fields)
    assert rec._pending.pending.block is not block  # handed over (the thread was idle)
    rec.close()
    assert len(list(make_reader(open(tmp_path / "offer.mcap", "rb")).iter_messages())) == (3 + few) * 5


def _child(path, states, out) -> None:
    out.put(_log(path, states, chunk_size=4096))


def test_a_forked_child_writes_its_log_on_its_own_thread(tmp_path):
    states = _states(200)
    reference = _log(tmp_path / "parent.mcap", states, chunk_size=4096)  # the parent's thread is running
    if "fork" not in multiprocessing.get_all_start_methods():
        pytest.skip("no fork on this platform")
    ctx = multiprocessing.get_context("fork")
    out = ctx.Queue()
    child = ctx.Process(target=_child, args=(tmp_path / "child.mcap", states, out))
    child.start()
    got = out.get(timeout=60)
    child.join(timeout=60)
    assert child.exitcode == 0 and got == reference
    assert os.path.getsize(tmp_path / "child.mcap") == os.path.getsize(tmp_path / "parent.mcap")


def test_the_components_message_is_json_dumps_of_the_seas():
    sim = Simulation(load("station_keeping_storm").with_simulation(duration=0.1))
    found = sea_log.seas(sim)
    expected = json.dumps({"t": 0.0, "seas": [s.to_dict() for s in found]}).encode()
    assert sea_log.components_message(0.0, found) == expected
    assert sea_log.components_message(0.0, found + found) == json.dumps(
        {"t": 0.0, "seas": [s.to_dict() for s in found + found]}).encode()
    again = sea_log.seas(sim)
    assert again[0] is found[0]  # the same sea: its factors and JSON kept
    waves = next(model for model, _ in sim.environment.forces if isinstance(model, Waves))
    waves.reset(np.random.default_rng(5))  # new phases: another sea
    other = sea_log.seas(sim)[0]
    assert other is not found[0] and not np.array_equal(other.phase, found[0].phase)


def test_a_repeated_logged_run_writes_the_same_messages(tmp_path):
    sim = Simulation(load("station_keeping_storm").with_simulation(duration=1.0))
    logs = []
    for k in range(2):
        sim.reset()
        usv_run.record(sim, tmp_path / f"run{k}.mcap", {"bench": True})
        with open(tmp_path / f"run{k}.mcap", "rb") as f:
            logs.append([(c.topic, m.log_time, m.data) for _, c, m in make_reader(f).iter_messages()])
    assert logs[0] == logs[1]
    assert sum(topic == sea_log.SURFACE_TOPIC for topic, *_ in logs[0]) == 3


def test_a_scene_built_again_is_the_same_bytes_and_new_content_is_built_anew():
    from usv_mj.recording import scene_update as scene
    hulls = {"a": (2.0, 1.0, 0.5)}
    track = np.column_stack([np.linspace(0, 5, 50), np.zeros(50)])
    first = scene.scene_update(0, hulls=hulls, references={"a": track}, obstacles=[{"kind": "sphere", "pos": [1, 2], "radius": 0.5}])
    assert first == scene._build(0, hulls, {"a": track}, [{"kind": "sphere", "pos": [1, 2], "radius": 0.5}])
    assert scene.scene_update(0, hulls=dict(hulls), references={"a": track.copy()},
                              obstacles=[{"kind": "sphere", "pos": [1, 2], "radius": 0.5}]) == first
    moved = track.copy()
    moved[7, 1] = 1e-9
    assert scene.scene_update(0, hulls=hulls, references={"a": moved}, obstacles=[
        {"kind": "sphere", "pos": [1, 2], "radius": 0.5}]) == scene._build(0, hulls, {"a": moved}, [
        {"kind": "sphere", "pos": [1, 2], "radius": 0.5}]) != first
    with pytest.raises(ValueError, match="expected"):
        scene.scene_update(0, hulls=hulls, references={"a": np.zeros(3)})


def test_a_recorder_finalized_on_the_writer_thread_does_not_wait_for_itself(tmp_path):
    """The garbage collector may finish a recorder on the writer thread while that recorder's
    blocks wait behind the running job: its finish is queued behind them, not waited for."""
    rec = Recorder(tmp_path / "gc.mcap", vessels=["a", "b"])
    states = _states(40)
    for k, state in enumerate(states):
        rec.write_state(k / 100, state)
    go, finished = threading.Event(), threading.Event()

    def job():  # a job ahead of the recorder's block, in which the recorder is finalized
        go.wait(10)
        rec._finalizer()
        finished.set()
    pending._Thread.submit(job)
    rec._pending.pending.hand_over(flush=False)  # the block, queued behind the job
    go.set()
    assert finished.wait(10)
    done = threading.Event()
    pending._Thread.submit(done.set)  # after the queued finish
    assert done.wait(10) and rec.closed
    with open(tmp_path / "gc.mcap", "rb") as f:
        assert sum(1 for _ in make_reader(f).iter_messages()) == 40 * 5
