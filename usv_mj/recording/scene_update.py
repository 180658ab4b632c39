"""The ``/scene`` message: hulls, reference lines and obstacles as a ``foxglove.SceneUpdate``."""
from __future__ import annotations

import math

import numpy as np
from foxglove_schemas_protobuf.Color_pb2 import Color
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate

from usv_mj.recording.poses import WORLD_FRAME

_HULL_RGBA = (0.85, 0.45, 0.1, 0.9)
_REFERENCE_RGBA = (0.1, 0.8, 0.3, 0.9)
_OBSTACLE_RGBA = (0.6, 0.6, 0.65, 0.9)
_REFERENCE_WIDTH_M = 0.03
_LINE_STRIP = 0  # foxglove.LinePrimitive.Type
_DEFAULT_OBSTACLE_HEIGHT_M = 0.5  # the scenario's default (usv_mj.scenario)
# LinePrimitive.points (field 5) entries, each a Point3 {x (field 1), y (field 2)}, packed by numpy
# and merged into the message: what points.add(x=, y=) per point would build, without ~2 us per point.
_POINTS = np.dtype([("tag", "u1"), ("len", "u1"), ("tx", "u1"), ("x", "<f8"), ("ty", "u1"), ("y", "<f8")])


_BUILT: dict[tuple, bytes] = {}  # the scenes built lately, by content (a run repeated in one process)
_BUILT_MAX = 4


def scene_update(ns: int, *, hulls: dict[str, tuple[float, float, float]],
                 references: dict[str, np.ndarray] | None = None,
                 obstacles: list[dict] | None = None) -> bytes:
    """The serialised ``SceneUpdate`` at ``ns`` [ns]; see :meth:`Recorder.write_scene`. The same
    content again is the same bytes, built once (100 hulls' tracks: ~6 ms of protobuf)."""
    tracks = tuple((name, np.shape(xy), np.asarray(xy, dtype=float).tobytes()) for name, xy in (references or {}).items())
    key = (int(ns), repr(list(hulls.items())), tracks, repr(obstacles))
    data = _BUILT.get(key)
    if data is None:
        data = _build(ns, hulls, references, obstacles)
        while len(_BUILT) >= _BUILT_MAX:
            _BUILT.pop(next(iter(_BUILT)))
        _BUILT[key] = data
    return data


def _build(ns: int, hulls, references, obstacles) -> bytes:
    update = SceneUpdate()
    for vessel, size in hulls.items():
        _add_hull(_entity(update, ns, vessel, f"{vessel}/hull", frame_locked=True), size)
    if references:
        entity = _entity(update, ns, WORLD_FRAME, "references")
        for name, xy in references.items():
            _add_reference(entity, name, xy)
    if obstacles:
        entity = _entity(update, ns, WORLD_FRAME, "obstacles")
        for i, obstacle in enumerate(obstacles):
            _add_obstacle(entity, i, obstacle)
    return update.SerializeToString()


def _entity(update: SceneUpdate, ns: int, frame_id: str, entity_id: str, **kwargs):
    entity = update.entities.add(frame_id=frame_id, id=entity_id, **kwargs)
    entity.timestamp.FromNanoseconds(ns)
    return entity


def _color(rgba: tuple[float, float, float, float]) -> Color:
    return Color(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3])


def _add_hull(entity, size: tuple[float, float, float]) -> None:
    """A box ``(length, beam, height)`` [m] in the vessel's frame, keel at z = 0."""
    length, beam, height = size
    cube = entity.cubes.add()
    cube.pose.position.z = 0.5 * height
    cube.pose.orientation.w = 1.0
    cube.size.x, cube.size.y, cube.size.z = float(length), float(beam), float(height)
    cube.color.CopyFrom(_color(_HULL_RGBA))


def _add_reference(entity, name: str, xy) -> None:
    xy = np.asarray(xy, dtype=float)
    if xy.ndim != 2 or xy.shape[1] < 2:
        raise ValueError(f"references[{name!r}] has shape {xy.shape}, expected (T, 2)")
    line = entity.lines.add(type=_LINE_STRIP, thickness=_REFERENCE_WIDTH_M)
    line.pose.orientation.w = 1.0
    line.color.CopyFrom(_color(_REFERENCE_RGBA))
    points = np.zeros(len(xy), _POINTS)
    points["tag"], points["len"], points["tx"], points["ty"] = 5 << 3 | 2, _POINTS.itemsize - 2, 0x09, 0x11
    points["x"], points["y"] = xy[:, 0], xy[:, 1]
    line.MergeFromString(points.tobytes())


def _add_obstacle(entity, i: int, obstacle: dict) -> None:
    kind = obstacle.get("kind")
    try:
        x, y = (float(v) for v in obstacle["pos"][:2])
    except (KeyError, TypeError, ValueError):
        raise ValueError(f"obstacles[{i}].pos must be [x, y], got "
                         f"{obstacle.get('pos')!r}") from None
    height = float(obstacle.get("height", _DEFAULT_OBSTACLE_HEIGHT_M))
    if kind == "cylinder":
        r = float(obstacle["radius"])
        prim, size = entity.cylinders.add(), (2 * r, 2 * r, height)
    elif kind == "sphere":
        r = float(obstacle["radius"])
        prim, size = entity.spheres.add(), (2 * r, 2 * r, 2 * r)
    elif kind == "box":
        hx, hy = (float(v) for v in obstacle["size"][:2])
        prim, size = entity.cubes.add(), (2 * hx, 2 * hy, height)
    else:
        raise ValueError(f"obstacles[{i}].kind must be 'cylinder', 'box' or 'sphere', "
                         f"got {kind!r}")
    yaw = (math.radians(float(obstacle["yaw_deg"])) if "yaw_deg" in obstacle
           else float(obstacle.get("yaw", 0.0)))
    prim.pose.position.x, prim.pose.position.y = x, y
    prim.pose.orientation.z, prim.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
    prim.size.x, prim.size.y, prim.size.z = size
    prim.color.CopyFrom(_color(_OBSTACLE_RGBA))
