"""MCAP recording: round trip, schemas decodable by the official Foxglove classes, crash safety."""
from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from google.protobuf.descriptor_pb2 import FileDescriptorSet
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from usv_mj import recording
from usv_mj.recording import Recorder
from usv_mj.recording.mcap_writer import ZSTD_LEVEL, FastWriter

_REPO = Path(__file__).resolve().parents[1]
_VESSELS = ["usv0", "usv1", "usv2"]
_RATE_HZ = 100
_DURATION_S = 2.0
_N_STEPS = int(_DURATION_S * _RATE_HZ)
_RTOL_JSON = 1e-11  # 12 significant digits in the JSON state (recording.recorder.FLOAT_DIGITS)
_PROTO_CLASSES = {"foxglove.FrameTransforms": FrameTransforms,
                  "foxglove.PoseInFrame": PoseInFrame, "foxglove.SceneUpdate": SceneUpdate}
_SCENARIO = '[sim]\nduration_s = 2.0\nseed = 7\n'
# Crash test: a child logs at 100 Hz sim time, paced to real time, and is SIGKILLed.
_KILL_AFTER_SIM_S = 3.0
_LOSS_BOUND_S = 1.0  # what the brief allows a killed run to lose


def _states(n_steps: int, n: int = len(_VESSELS), seed: int = 0) -> list[dict[str, np.ndarray]]:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n_steps):
        eta = rng.normal(size=(n, 3)) * [10.0, 10.0, 3.0]  # headings beyond +-pi on purpose
        out.append({"eta": eta, "nu": rng.normal(size=(n, 3)), "tau": rng.normal(size=(n, 3)),
                    "eta_d": rng.normal(size=(n, 3)), "delta_hat": rng.normal(size=(n, 3)),
                    "s": rng.normal(size=(n, 1))})
    return out


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    path = tmp_path_factory.mktemp("rec") / "run.mcap"
    states = _states(_N_STEPS)
    with Recorder(path, vessels=_VESSELS, scenario_text=_SCENARIO,
                  metadata={"seed": "7", "command_line": "usv-mj run test.toml"}) as rec:
        rec.write_scene(0.0, hulls={v: (1.255, 0.29, 0.2) for v in _VESSELS},
                        references={"usv0": np.column_stack([np.linspace(0, 5, 50),
                                                             np.zeros(50)])},
                        obstacles=[{"kind": "cylinder", "pos": [3.0, 1.0], "radius": 0.4},
                                   {"kind": "box", "pos": [-2.0, 0.5], "size": [0.5, 1.0],
                                    "height": 0.4, "yaw_deg": 90.0},
                                   {"kind": "sphere", "pos": [0.0, 4.0], "radius": 0.3}])
        for k, state in enumerate(states):
            rec.write_state(k / _RATE_HZ, state)
        rec.write_event(1.0, "/events/contact", {"vessels": np.array([0, 1]), "depth": 0.01})
    return path, states


def _messages(path):
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        msgs = [(c.topic, s, m) for s, c, m in reader.iter_messages(log_time_order=False)]
    return summary, msgs


def test_message_counts_are_duration_times_rate(log):
    path, _ = log
    summary, msgs = _messages(path)
    counts: dict[str, int] = {}
    for topic, _, _ in msgs:
        counts[topic] = counts.get(topic, 0) + 1
    expected = {"/tf": _N_STEPS, "/scene": 1, "/events/contact": 1}
    for v in _VESSELS:
        expected[f"/{v}/state"] = _N_STEPS
        expected[f"/{v}/pose"] = _N_STEPS
    assert counts == expected
    assert summary.statistics.message_count == sum(expected.values())


def test_log_times_are_monotonic_per_channel_and_equal_sim_time(log):
    path, _ = log
    _, msgs = _messages(path)
    per_topic: dict[str, list[int]] = {}
    for topic, _, m in msgs:
        per_topic.setdefault(topic, []).append(m.log_time)
        assert m.publish_time == m.log_time
    for v in _VESSELS:
        times = np.array(per_topic[f"/{v}/state"])
        assert np.all(np.diff(times) > 0)
        np.testing.assert_array_equal(times, np.round(np.arange(_N_STEPS) / _RATE_HZ * 1e9))


def test_every_schema_is_present_and_decodes(log):
    path, states = log
    _, msgs = _messages(path)
    seen = set()
    for topic, schema, m in msgs:
        assert schema is not None, topic
        seen.add(schema.name)
        if schema.encoding == "protobuf":
            fds = FileDescriptorSet.FromString(schema.data)
            assert any(f"foxglove.{mt.name}" == schema.name
                       for fd in fds.file for mt in fd.message_type)
            _PROTO_CLASSES[schema.name].FromString(m.data)
        else:
            assert schema.encoding == "jsonschema" and m.channel_id
            props = json.loads(schema.data).get("properties", {})
            body = json.loads(m.data)
            if schema.name == recording.STATE_SCHEMA_NAME:
                assert set(body) == set(props) == {"t", *states[0]}, topic
            for key, spec in props.items():
                if spec.get("type") == "array":
                    assert len(body[key]) == spec["minItems"] == spec["maxItems"]
    assert seen == {"foxglove.FrameTransforms", "foxglove.PoseInFrame", "foxglove.SceneUpdate",
                    recording.STATE_SCHEMA_NAME, "usv_mj.event.events.contact"}


def test_tf_and_pose_carry_eta(log):
    path, states = log
    _, msgs = _messages(path)
    tfs = [FrameTransforms.FromString(m.data) for topic, _, m in msgs if topic == "/tf"]
    poses = [PoseInFrame.FromString(m.data) for topic, _, m in msgs if topic == "/usv2/pose"]
    k = 137
    eta = states[k]["eta"]
    for i, tf in enumerate(tfs[k].transforms):
        assert (tf.parent_frame_id, tf.child_frame_id) == ("world", _VESSELS[i])
        assert tf.timestamp.ToNanoseconds() == round(k / _RATE_HZ * 1e9)
        assert (tf.translation.x, tf.translation.y, tf.translation.z) == (eta[i, 0], eta[i, 1], 0)
        yaw = 2 * math.atan2(tf.rotation.z, tf.rotation.w)
        assert math.cos(yaw - eta[i, 2]) == pytest.approx(1.0, abs=1e-12)
        assert tf.rotation.x == tf.rotation.y == 0.0
    p = poses[k]
    assert p.frame_id == "world"
    assert (p.pose.position.x, p.pose.position.y) == (eta[2, 0], eta[2, 1])
    assert p.pose.orientation.z ** 2 + p.pose.orientation.w ** 2 == pytest.approx(1.0, rel=1e-15)


def test_scene_update_holds_hulls_references_obstacles(log):
    path, _ = log
    _, msgs = _messages(path)
    (scene,) = [SceneUpdate.FromString(m.data) for topic, _, m in msgs if topic == "/scene"]
    entities = {e.id: e for e in scene.entities}
    assert set(entities) == {"usv0/hull", "usv1/hull", "usv2/hull", "references", "obstacles"}
    hull = entities["usv1/hull"]
    assert hull.frame_id == "usv1" and hull.frame_locked
    assert (hull.cubes[0].size.x, hull.cubes[0].size.y, hull.cubes[0].size.z) == pytest.approx(
        (1.255, 0.29, 0.2))
    assert len(entities["references"].lines[0].points) == 50
    obstacles = entities["obstacles"]
    assert obstacles.cylinders[0].size.x == pytest.approx(0.8)
    box = obstacles.cubes[0]
    assert (box.size.x, box.size.y, box.size.z) == (1.0, 2.0, 0.4)  # half extents -> lengths
    assert 2 * math.atan2(box.pose.orientation.z, box.pose.orientation.w) == pytest.approx(
        math.pi / 2)
    assert obstacles.spheres[0].pose.position.y == 4.0


def test_read_round_trips_the_state(log):
    path, states = log
    data = recording.read(path)
    assert set(data) == set(_VESSELS)
    np.testing.assert_allclose(data["usv1"]["t"], np.arange(_N_STEPS) / _RATE_HZ, rtol=0, atol=0)
    for name in states[0]:
        expected = np.stack([s[name][1] for s in states])
        assert data["usv1"][name].shape == expected.shape
        np.testing.assert_allclose(data["usv1"][name], expected, rtol=_RTOL_JSON, atol=1e-300)


def test_metadata_and_scenario_attachment_reproduce_the_run(log):
    path, _ = log
    meta = recording.read_metadata(path)
    assert meta["seed"] == "7"
    assert meta["command_line"] == "usv-mj run test.toml"
    assert meta["vessels"] == "usv0,usv1,usv2"
    for key in ("usv_mj_version", "mujoco_version", "numpy_version", "python_version"):
        assert meta[key]
    assert meta["numpy_version"] == np.__version__
    assert recording.read_attachment(path, "scenario.toml").decode() == _SCENARIO
    assert recording.read_attachment(path, "missing.toml") is None


def test_info_summarises_the_log(log):
    path, _ = log
    text = recording.info(path)
    assert "status:    complete" in text
    assert f"/usv0/state {'':<17}{_N_STEPS:>8} msgs   100.00 Hz" in text
    assert "duration:  1.990 s" in text
    assert "scenario.toml" in text and "seed = 7" in text


def test_full_precision_is_bit_exact_and_nan_reads_back_as_nan(tmp_path):
    path = tmp_path / "exact.mcap"
    states = _states(5, n=2)
    states[3]["nu"][0, 1] = np.nan
    states[4]["tau"][1, 2] = np.inf
    with Recorder(path, vessels=["a", "b"], float_digits=17) as rec:
        for k, s in enumerate(states):
            rec.write_state(k * 0.01, s)
    data = recording.read(path)
    expected = np.stack([s["eta"][0] for s in states])
    np.testing.assert_array_equal(data["a"]["eta"], expected)
    assert np.isnan(data["a"]["nu"][3, 1]) and np.isnan(data["b"]["tau"][4, 2])
    assert np.isfinite(data["a"]["nu"][3, [0, 2]]).all()


def test_state_shape_errors_name_the_field(tmp_path):
    with Recorder(tmp_path / "bad.mcap", vessels=["a", "b"]) as rec:
        with pytest.raises(ValueError, match=r"state\['eta'\] has shape \(3, 3\)"):
            rec.write_state(0.0, {"eta": np.zeros((3, 3))})
        rec.write_state(0.0, {"eta": np.zeros((2, 3)), "nu": np.zeros((2, 3))})
        with pytest.raises(ValueError, match="differ from the first message"):
            rec.write_state(0.01, {"eta": np.zeros((2, 3)), "tau": np.zeros((2, 3))})
        with pytest.raises(ValueError, match="differ from the first message"):
            rec.write_state(0.02, {"eta": np.zeros((2, 3)), "nu": np.zeros((2, 2))})
    with pytest.raises(ValueError, match=r"obstacles\[0\].kind"):
        Recorder(tmp_path / "o.mcap", vessels=["a"]).write_scene(
            0.0, hulls={}, obstacles=[{"kind": "cone", "pos": [0, 0]}])


def test_close_is_idempotent_and_runs_on_exception(tmp_path):
    path = tmp_path / "exc.mcap"
    with pytest.raises(RuntimeError, match="boom"):
        with Recorder(path, vessels=["a"]) as rec:
            rec.write_state(0.0, {"eta": np.zeros((1, 3))})
            raise RuntimeError("boom")
    assert rec.closed
    rec.close()
    with open(path, "rb") as f:
        assert make_reader(f).get_summary().statistics.message_count == 3


def _write_sequence(writer) -> None:
    """Every call the recorder makes, in an awkward order: out-of-order times, a schema and a
    channel registered mid-chunk, metadata and an attachment between chunks, an explicit flush."""
    writer.start(profile="", library="test")
    writer.add_metadata("usv-mj", {"seed": "1"})
    s1 = writer.register_schema("a", "jsonschema", b"{}")
    c1 = writer.register_channel("/a", "json", s1)
    for k in range(2500):
        writer.add_message(c1, (k * 7919) % 3001, b'{"k":%d}' % k, k)
        if k == 1000:
            s2 = writer.register_schema("b", "protobuf", b"\x0a\x01b")
            c2 = writer.register_channel("/b", "protobuf", s2, {"m": "1"})
            writer.add_attachment(1, 2, "scenario.toml", "application/toml", b"[sim]")
        if k > 1000:
            writer.add_message(c2, k, bytes(k % 50), k + 1)
        if k == 2000:
            writer.flush()
    writer.finish()


def test_fast_writer_is_byte_identical_to_the_mcap_library(tmp_path):
    import io
    ours, theirs = io.BytesIO(), io.BytesIO()
    _write_sequence(FastWriter(ours, chunk_size=4096, zstd_level=3))  # the library's zstandard level
    _write_sequence(Writer(theirs, chunk_size=4096, compression=CompressionType.ZSTD))
    assert len(ours.getvalue()) > 20_000  # several chunks
    assert ours.getvalue() == theirs.getvalue()


def test_the_default_zstd_level_writes_the_same_records():
    """FastWriter's own level (1) changes only the chunks' compressed bytes: the library's reader
    gets the same schemas, channels, messages, attachments and statistics as from level 3."""
    import io
    files = {}
    for level in (ZSTD_LEVEL, 3):
        files[level] = io.BytesIO()
        _write_sequence(FastWriter(files[level], chunk_size=4096, zstd_level=level))
    assert ZSTD_LEVEL == 1 and files[1].getvalue() != files[3].getvalue()

    def content(stream):
        stream.seek(0)
        reader = make_reader(stream)
        messages = [(s.name, c.topic, c.metadata, m.log_time, m.publish_time, m.sequence, m.data)
                    for s, c, m in reader.iter_messages()]
        attachments = [(a.name, a.media_type, a.data) for a in reader.iter_attachments()]
        stats = reader.get_summary().statistics
        return messages, attachments, (stats.message_count, stats.chunk_count, stats.channel_message_counts)

    assert content(files[1]) == content(files[3])
    assert len(content(files[1])[0]) > 1000


# -- crash safety ---------------------------------------------------------------------------------
_CHILD = textwrap.dedent("""
    import sys, time
    import numpy as np
    from usv_mj.recording import Recorder
    rec = Recorder(sys.argv[1], vessels=["usv0", "usv1", "usv2"], scenario_text="[sim]\\n",
                   metadata={"seed": "3"})
    rec.write_scene(0.0, hulls={"usv0": (1.2, 0.3, 0.2)})
    k = 0
    while True:  # 100 Hz sim time, paced by the wall clock; only SIGKILL stops it
        t = k / 100
        eta = np.full((3, 3), t)
        rec.write_state(t, {"eta": eta, "nu": eta, "tau": eta})
        print(t, flush=True)
        time.sleep(0.01)
        k += 1
""")


def test_sigkilled_run_keeps_all_but_the_last_second(tmp_path):
    path = tmp_path / "killed.mcap"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [
        str(_REPO), os.environ.get("PYTHONPATH", "")]))}
    child = subprocess.Popen([sys.executable, "-c", _CHILD, str(path)], stdout=subprocess.PIPE,
                             text=True, env=env)
    last = -1.0
    deadline = time.monotonic() + 60
    try:
        for line in child.stdout:
            last = float(line)
            if last >= _KILL_AFTER_SIM_S or time.monotonic() > deadline:
                break
        child.send_signal(signal.SIGKILL)
    finally:
        child.kill()
        child.wait()
    assert child.returncode == -signal.SIGKILL
    assert last >= _KILL_AFTER_SIM_S

    data = recording.read(path)
    kept = data["usv1"]["t"]
    n_required = int(round((last - _LOSS_BOUND_S) * 100)) + 1
    assert len(kept) >= n_required
    np.testing.assert_allclose(kept, np.arange(len(kept)) / 100, rtol=0, atol=1e-12)  # no gaps
    np.testing.assert_array_equal(data["usv1"]["eta"][:, 0], kept)
    assert "TRUNCATED" in recording.info(path)
    assert recording.read_metadata(path)["seed"] == "3"
    assert recording.read_attachment(path, "scenario.toml") == b"[sim]\n"

    fixed = tmp_path / "recovered.mcap"
    n = recording.recover(path, fixed)
    # 3 state + 3 pose + 1 tf per step, and the scene; the kill may cut the last step between its
    # 7 messages (seen on a loaded machine: 3 short), so that step counts for 0 to 7 of them.
    assert abs(n - (7 * len(kept) + 1)) < 7
    with open(fixed, "rb") as f:
        reader = make_reader(f)
        assert reader.get_summary().statistics.message_count == n
        assert sum(1 for _ in reader.iter_messages(topics=["/usv1/state"])) == len(kept)
    assert "status:    complete" in recording.info(fixed)
    np.testing.assert_array_equal(recording.read(fixed)["usv1"]["t"], kept)
    assert recording.read_metadata(fixed)["seed"] == "3"
