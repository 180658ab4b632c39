"""A log as a ROS 2 bag: MCAP with ``ros2msg`` schemas and CDR messages (``usv-mj export --ros2``).

Topics (every state sample of the log; stamps are the simulation time, so play it with
``ros2 bag play OUT.mcap --clock`` and ``use_sim_time:=true``):

- ``/tf``: ``tf2_msgs/msg/TFMessage``, ``map`` -> ``<vessel>/base_link`` for every vessel
- ``/<vessel>/odom``: ``nav_msgs/msg/Odometry``, pose in ``map``, twist in ``<vessel>/base_link``
- ``/<vessel>/tau``: ``geometry_msgs/msg/WrenchStamped``, the applied tau in ``<vessel>/base_link``
- ``/scene``: ``visualization_msgs/msg/MarkerArray``, the log's ``/scene`` (hulls, reference
  lines, obstacles) plus a name label over each hull, repeated every :data:`SCENE_PERIOD_S`
  so that a viewer joining late sees it

Frames (REP-103, REP-105): the project's world frame is right-handed with z up and the vessels
in the x/y plane, ``psi`` the yaw about z from x; it is ``map`` with x read as east and y as
north (ENU). The body frame is x forward, y to port, z up (FLU): ``nu = [u, v, r]`` is the
twist's linear x, y and angular z, ``tau = [X, Y, N]`` the wrench's force x, y and torque z.
The ``eta``/``nu`` equations are the same in this z-up convention as Fossen's NED ones, so no
sign changes: a NED reading (x north, y east, z down) would be the same numbers about another
axis and is not what is written. Covariances are zero (unknown: a simulation has no estimate).

Message definitions are ROS 2 Humble's, written out in ``ros2msg/`` (generated with
``rosbags``' type store); :mod:`mcap_ros2` serialises them.
"""
from __future__ import annotations

import math
from importlib import resources
from os import PathLike

import numpy as np
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate

from usv_mj.recording import reader
from usv_mj.recording.poses import WORLD_FRAME

MAP_FRAME = "map"
SCENE_PERIOD_S = 1.0  # s between repeats of /scene
_TYPES = ("tf2_msgs/msg/TFMessage", "nav_msgs/msg/Odometry", "geometry_msgs/msg/WrenchStamped",
          "visualization_msgs/msg/MarkerArray")
_CUBE, _SPHERE, _CYLINDER, _LINE_STRIP, _TEXT = 1, 2, 3, 4, 9  # visualization_msgs/Marker types
_LABEL_HEIGHT_M = 0.6  # text height of a vessel's name label [m]
_COVARIANCE = [0.0] * 36


def base_link(vessel: str) -> str:
    return f"{vessel}/base_link"


def msgdef(datatype: str) -> str:
    """The ``ros2msg`` text (with its dependencies) of ``datatype``, e.g. ``"nav_msgs/msg/Odometry"``
    (the MCAP schema name: a ROS 2 package resource name)."""
    package, _, name = datatype.split("/")
    return resources.files("usv_mj.recording").joinpath("ros2msg", f"{package}__{name}.msg").read_text()


def _stamp(ns: int) -> dict:
    sec, nanosec = divmod(int(ns), 1_000_000_000)
    return {"sec": sec, "nanosec": nanosec}


def _header(ns: int, frame: str) -> dict:
    return {"stamp": _stamp(ns), "frame_id": frame}


def _yaw_quaternion(psi: float) -> dict:
    return {"x": 0.0, "y": 0.0, "z": math.sin(0.5 * psi), "w": math.cos(0.5 * psi)}


def odometry(ns: int, vessel: str, eta, nu) -> dict:
    """``nav_msgs/Odometry``: ``eta`` [x, y, psi] in ``map``, ``nu`` [u, v, r] in base_link."""
    return {"header": _header(ns, MAP_FRAME), "child_frame_id": base_link(vessel),
            "pose": {"pose": {"position": {"x": float(eta[0]), "y": float(eta[1]), "z": 0.0},
                              "orientation": _yaw_quaternion(float(eta[2]))}, "covariance": _COVARIANCE},
            "twist": {"twist": {"linear": {"x": float(nu[0]), "y": float(nu[1]), "z": 0.0},
                                "angular": {"x": 0.0, "y": 0.0, "z": float(nu[2])}},
                      "covariance": _COVARIANCE}}


def transforms(ns: int, vessels: list[str], etas) -> dict:
    """``tf2_msgs/TFMessage``: ``map`` -> each ``<vessel>/base_link``."""
    return {"transforms": [
        {"header": _header(ns, MAP_FRAME), "child_frame_id": base_link(v),
         "transform": {"translation": {"x": float(e[0]), "y": float(e[1]), "z": 0.0},
                       "rotation": _yaw_quaternion(float(e[2]))}}
        for v, e in zip(vessels, etas)]}


def wrench(ns: int, vessel: str, tau) -> dict:
    """``geometry_msgs/WrenchStamped``: tau [X, Y, N] in ``<vessel>/base_link``."""
    return {"header": _header(ns, base_link(vessel)),
            "wrench": {"force": {"x": float(tau[0]), "y": float(tau[1]), "z": 0.0},
                       "torque": {"x": 0.0, "y": 0.0, "z": float(tau[2])}}}


def _marker(ns: int, frame: str, namespace: str, marker_id: int, kind: int, *, pose=None, scale=(1.0, 1.0, 1.0),
            color=(1.0, 1.0, 1.0, 1.0), points=(), text="", frame_locked=False) -> dict:
    pose = pose or {"position": {"x": 0.0, "y": 0.0, "z": 0.0}, "orientation": _yaw_quaternion(0.0)}
    return {"header": _header(ns, frame), "ns": namespace, "id": marker_id, "type": kind, "action": 0,
            "pose": pose, "scale": dict(zip("xyz", map(float, scale))),
            "color": dict(zip("rgba", map(float, color))), "lifetime": {"sec": 0, "nanosec": 0},
            "frame_locked": frame_locked, "points": list(points), "colors": [], "texture_resource": "",
            "texture": {"header": _header(0, ""), "format": "", "data": b""}, "uv_coordinates": [],
            "text": text, "mesh_resource": "", "mesh_file": {"filename": "", "data": b""},
            "mesh_use_embedded_materials": False}


def _pose_of(primitive) -> dict:
    p, q = primitive.pose.position, primitive.pose.orientation
    return {"position": {"x": p.x, "y": p.y, "z": p.z}, "orientation": {"x": q.x, "y": q.y, "z": q.z, "w": q.w}}


def _rgba(primitive) -> tuple:
    c = primitive.color
    return (c.r, c.g, c.b, c.a)


def scene_markers(ns: int, update: SceneUpdate, vessels: list[str]) -> dict:
    """``visualization_msgs/MarkerArray`` of a ``foxglove.SceneUpdate``: cubes, spheres,
    cylinders and line strips kept; frames renamed (``world`` -> ``map``, a vessel's frame ->
    ``<vessel>/base_link``); a name label above each vessel."""
    frames = {WORLD_FRAME: MAP_FRAME, **{v: base_link(v) for v in vessels}}
    markers = []
    for entity in update.entities:
        frame, locked = frames.get(entity.frame_id, entity.frame_id), entity.frame_locked
        for kind, primitives in ((_CUBE, entity.cubes), (_SPHERE, entity.spheres), (_CYLINDER, entity.cylinders)):
            for p in primitives:
                markers.append(_marker(ns, frame, entity.id, len(markers), kind, pose=_pose_of(p),
                                       scale=(p.size.x, p.size.y, p.size.z), color=_rgba(p), frame_locked=locked))
        for line in entity.lines:
            points = [{"x": q.x, "y": q.y, "z": q.z} for q in line.points]
            markers.append(_marker(ns, frame, entity.id, len(markers), _LINE_STRIP, pose=_pose_of(line),
                                   scale=(line.thickness, 0.0, 0.0), color=_rgba(line), points=points,
                                   frame_locked=locked))
    for vessel in vessels:
        above = {"position": {"x": 0.0, "y": 0.0, "z": 1.0}, "orientation": _yaw_quaternion(0.0)}
        markers.append(_marker(ns, base_link(vessel), f"{vessel}/label", len(markers), _TEXT, pose=above,
                               scale=(0.0, 0.0, _LABEL_HEIGHT_M), text=vessel, frame_locked=True))
    return {"markers": markers}


def _scene_of(path) -> SceneUpdate:
    """The log's first ``/scene`` message (an empty update if it has none)."""
    scan = reader.Scan()
    for message in reader.messages(path, scan):
        channel = scan.channels.get(message.channel_id)
        if channel is not None and channel.topic == "/scene":
            return SceneUpdate.FromString(message.data)
    return SceneUpdate()


def export(log: str | PathLike, out: str | PathLike) -> dict[str, int]:
    """Write the ROS 2 bag ``out`` from the usv-mj log ``log``; returns messages per topic.

    Raises ``ValueError`` (one line) if the log has no state channels.
    """
    from mcap_ros2.writer import Writer

    states = reader.read(log)
    if not states:
        raise ValueError(f"{log}: no /<vessel>/state channels: not a usv-mj log (or an empty one)")
    named = reader.read_metadata(log).get("vessels", "").split(",")
    vessels = [v for v in named if v in states] + sorted(set(states) - set(named))
    times = states[vessels[0]]["t"]
    update = _scene_of(log)
    counts: dict[str, int] = {}
    with open(out, "wb") as f:
        writer = Writer(f)
        schemas = {t: writer.register_msgdef(t, msgdef(t)) for t in _TYPES}

        def write(topic, datatype, message, ns):
            writer.write_message(topic, schemas[datatype], message, log_time=ns, publish_time=ns)
            counts[topic] = counts.get(topic, 0) + 1

        next_scene = -math.inf
        for k, t in enumerate(times):
            ns = round(float(t) * 1e9)
            if t >= next_scene:
                write("/scene", "visualization_msgs/msg/MarkerArray", scene_markers(ns, update, vessels), ns)
                next_scene = t + SCENE_PERIOD_S
            etas = [_row(states[v], "eta", k) for v in vessels]
            write("/tf", "tf2_msgs/msg/TFMessage", transforms(ns, vessels, etas), ns)
            for vessel, eta in zip(vessels, etas):
                write(f"/{vessel}/odom", "nav_msgs/msg/Odometry", odometry(ns, vessel, eta, _row(states[vessel], "nu", k)), ns)
                write(f"/{vessel}/tau", "geometry_msgs/msg/WrenchStamped", wrench(ns, vessel, _row(states[vessel], "tau", k)), ns)
        writer.finish()
    return counts


def _row(fields: dict[str, np.ndarray], name: str, k: int) -> np.ndarray:
    """Sample ``k`` of a state field; zeros when the log has no such field (e.g. ``tau``). A 6-DOF
    vessel's eta, nu (6-vectors) give their planar view [x, y, psi], [u, v, r] (z, roll, pitch not exported)."""
    values = fields.get(name)
    row = values[k] if values is not None and k < len(values) else np.zeros(3)
    return row[[0, 1, 5]] if name in ("eta", "nu") and len(row) == 6 else row
