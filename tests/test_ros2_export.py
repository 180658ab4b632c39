"""``usv-mj export --ros2``: a ROS 2 bag that an independent reader (``rosbags``) decodes in full,
with the log's numbers in REP-103/REP-105 frames."""
from pathlib import Path

import numpy as np
import pytest

from usv_mj import cli, recording

rosbags = pytest.importorskip("rosbags")
from rosbags.highlevel import AnyReader  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

_DURATION_S = 2.0  # s of the formation scenario: 201 samples at 100 Hz, three vessels


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    out = tmp_path_factory.mktemp("ros2")
    assert cli.main(["run", "paper_fig13_15_formation", "--out", str(out), "--duration", str(_DURATION_S),
                     "--quiet"]) == 0
    log, bag = out / "run.mcap", out / "ros2.mcap"
    assert cli.main(["export", str(log), "--ros2", "--out", str(bag)]) == 0
    return log, bag


def _decode_all(bag: Path, store: Stores) -> dict[str, list]:
    topics: dict[str, list] = {}
    with AnyReader([bag], default_typestore=get_typestore(store)) as reader:
        for connection, stamp, raw in reader.messages():
            message = reader.deserialize(raw, connection.msgtype)
            topics.setdefault(connection.topic, []).append((stamp, connection.msgtype, message))
    return topics


@pytest.mark.parametrize("store", [Stores.ROS2_HUMBLE, Stores.EMPTY])  # EMPTY: types from the bag's own schemas
def test_rosbags_reads_every_message(bag, store):
    log, path = bag
    topics = _decode_all(path, store)
    n = round(_DURATION_S * 100) + 1
    vessels = ["usv0", "usv1", "usv2"]
    expected = {"/tf": n, "/scene": 2, **{f"/{v}/odom": n for v in vessels}, **{f"/{v}/tau": n for v in vessels}}
    assert {t: len(m) for t, m in topics.items()} == expected
    assert {t: m[0][1] for t, m in topics.items()}["/usv1/odom"] == "nav_msgs/msg/Odometry"


def test_odometry_tf_and_wrench_carry_the_log_in_enu_flu(bag):
    log, path = bag
    states = recording.read(log)
    topics = _decode_all(path, Stores.ROS2_HUMBLE)
    for i, vessel in enumerate(["usv0", "usv1", "usv2"]):
        s = states[vessel]
        odom = [m for _, _, m in topics[f"/{vessel}/odom"]]
        assert {m.header.frame_id for m in odom} == {"map"} and {m.child_frame_id for m in odom} == {f"{vessel}/base_link"}
        xy = np.array([[m.pose.pose.position.x, m.pose.pose.position.y] for m in odom])
        q = np.array([[m.pose.pose.orientation.z, m.pose.pose.orientation.w] for m in odom])
        np.testing.assert_array_equal(xy, s["eta"][:, :2])
        np.testing.assert_allclose(np.arctan2(np.sin(2 * np.arctan2(q[:, 0], q[:, 1])),
                                              np.cos(2 * np.arctan2(q[:, 0], q[:, 1]))),
                                   np.arctan2(np.sin(s["eta"][:, 2]), np.cos(s["eta"][:, 2])), atol=1e-12)
        twist = np.array([[m.twist.twist.linear.x, m.twist.twist.linear.y, m.twist.twist.angular.z] for m in odom])
        np.testing.assert_array_equal(twist, s["nu"])  # FLU: u forward, v to port, r about z up
        tau = [m for _, _, m in topics[f"/{vessel}/tau"]]
        assert {m.header.frame_id for m in tau} == {f"{vessel}/base_link"}
        np.testing.assert_array_equal([[m.wrench.force.x, m.wrench.force.y, m.wrench.torque.z] for m in tau], s["tau"])
        tf = [m.transforms[i] for _, _, m in topics["/tf"]]
        assert tf[-1].header.frame_id == "map" and tf[-1].child_frame_id == f"{vessel}/base_link"
        np.testing.assert_array_equal([[t.transform.translation.x, t.transform.translation.y] for t in tf],
                                      s["eta"][:, :2])
        stamps = np.array([m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in odom])
        np.testing.assert_allclose(stamps, s["t"], atol=1e-9)  # sim time, ns resolution


def test_scene_markers_hulls_references_and_labels(bag):
    _, path = bag
    markers = _decode_all(path, Stores.ROS2_HUMBLE)["/scene"][0][2].markers
    by_type: dict[int, list] = {}
    for m in markers:
        by_type.setdefault(m.type, []).append(m)
    assert sorted(m.header.frame_id for m in by_type[1]) == ["usv0/base_link", "usv1/base_link", "usv2/base_link"]
    assert {m.header.frame_id for m in by_type[4]} == {"map"} and all(len(m.points) > 1 for m in by_type[4])
    assert sorted(m.text for m in by_type[9]) == ["usv0", "usv1", "usv2"]
    assert len({m.id for m in markers}) == len(markers)  # ids unique within the array


def test_export_refuses_bad_input_with_one_line(tmp_path, capsys, bag):
    log, _ = bag
    not_mcap = tmp_path / "metrics.json"
    not_mcap.write_text("{}")
    assert cli.main(["export", str(not_mcap), "--ros2", "--out", str(tmp_path / "x.mcap")]) == 2
    assert capsys.readouterr().err.strip() == f"usv-mj: error: {not_mcap}: not an MCAP file (no MCAP magic at its start)"
    assert cli.main(["export", str(log), "--ros2", "--out", str(tmp_path / "x.bag")]) == 2
    assert "expected a file name ending in .mcap" in capsys.readouterr().err
    existing = tmp_path / "exists.mcap"
    existing.write_bytes(b"")
    assert cli.main(["export", str(log), "--ros2", "--out", str(existing)]) == 2
    assert "already exists; use --force" in capsys.readouterr().err
