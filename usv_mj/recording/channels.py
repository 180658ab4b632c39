"""Channels and schemas of a log: the state message layout, protobuf and JSON channels.

A state message is one JSON object per vessel and time, ``{"t": t, "<field>": [...], ...}``;
its fields and widths are fixed by the first :meth:`usv_mj.recording.Recorder.write_state`
and published as the JSON schema ``usv_mj.VesselState``. Non-finite numbers are written as
``null`` (JSON has no NaN).
"""
from __future__ import annotations

import json
import math

import numpy as np
from mcap_protobuf.schema import build_file_descriptor_set

STATE_SCHEMA_NAME = "usv_mj.VesselState"
STATE6_SCHEMA_NAME = "usv_mj.VesselState6"
# A record holding these fields (n, 6) (NaN rows: planar vessels) logs a 6-DOF vessel's eta and nu as
# 6-vectors: /<vessel>/state then has eta = eta6[i], nu = nu6[i] and no eta6/nu6 field.
FULL_STATE = ("eta6", "nu6")
FULL_STATE_DOC = {
    "eta": "[x, y, z, phi, theta, psi] (m, m, m, rad, rad, rad): MuJoCo's world frame (z up; x north, y west), "
           "ZYX angles of the body (FLU) to world rotation; Fossen's NED eta = (x, -y, -z, phi, -theta, -psi); "
           "ROS ENU position = (-y, x, z), yaw_ENU = psi + pi/2",
    "nu": "[u, v, w, p, q, r] (m/s, m/s, m/s, rad/s, rad/s, rad/s): body frame FLU (x forward, y port, z up; "
          "= ROS base_link); Fossen's FRD nu = (u, -v, -w, p, -q, -r)",
}


def split_full_state(state: dict, full: np.ndarray) -> tuple[dict, dict]:
    """(planar fields of every vessel, fields of the 6-DOF rows ``full`` with eta, nu the 6-vectors)."""
    planar = {k: v for k, v in state.items() if k not in FULL_STATE}
    rows = {k: np.asarray(v, dtype=float).reshape(len(full), -1)[full] for k, v in planar.items()}
    rows["eta"], rows["nu"] = (np.asarray(state[k], dtype=float)[full] for k in FULL_STATE)
    return planar, rows


class Channels:
    """Topic -> channel id of one file; each protobuf schema is registered once."""

    def __init__(self, writer):
        self._writer = writer
        self._proto_schemas: dict[str, int] = {}
        self._ids: dict[str, int] = {}

    def __contains__(self, topic: str) -> bool:
        return topic in self._ids

    def __getitem__(self, topic: str) -> int:
        return self._ids[topic]

    def proto(self, topic: str, cls) -> int:
        """A protobuf channel for message class ``cls`` (e.g. ``foxglove.SceneUpdate``)."""
        name = cls.DESCRIPTOR.full_name
        if name not in self._proto_schemas:
            data = build_file_descriptor_set(cls).SerializeToString()
            self._proto_schemas[name] = self._writer.register_schema(name, "protobuf", data)
        return self._register(topic, "protobuf", self._proto_schemas[name])

    def json(self, topics: list[str], schema_name: str, schema: bytes) -> list[int]:
        """JSON channels on ``topics`` sharing one JSON schema, registered first."""
        schema_id = self._writer.register_schema(schema_name, "jsonschema", schema)
        return [self._register(topic, "json", schema_id) for topic in topics]

    def _register(self, topic: str, encoding: str, schema_id: int) -> int:
        channel = self._writer.register_channel(topic, encoding, schema_id)
        self._ids[topic] = channel
        return channel


def event_schema(topic: str) -> tuple[str, bytes]:
    """Schema name and JSON schema of the event channel ``topic`` (e.g. ``/events/contact``)."""
    return (f"usv_mj.event{topic.replace('/', '.')}",
            json.dumps({"title": topic, "type": "object"}).encode())


def event_payload(t: float, payload: dict) -> bytes:
    """``payload`` as JSON with ``"t"`` added if absent; numpy arrays and scalars converted."""
    return json.dumps({"t": float(t), **payload}, default=_json_default).encode()


def _json_default(obj):
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"cannot encode {type(obj).__name__} as JSON")


def _layout_of(state: dict[str, np.ndarray]) -> tuple[tuple[str, int], ...]:
    return tuple((name, 1 if np.ndim(v) == 1 else np.shape(v)[1]) for name, v in state.items())


class StateLayout:
    """The fields and widths of the state messages, fixed by the first state written.

    Args:
        state: field name -> array ``(n, k)`` or ``(n,)``, one row per vessel.
        n: number of vessels.
        float_format: printf format of each number (``"%.12g"``).
    """

    def __init__(self, state: dict[str, np.ndarray], n: int, float_format: str):
        fields = []
        for name, value in state.items():
            if name == "t":
                raise ValueError("state field 't' is reserved for the time stamp")
            shape = np.shape(value)
            if len(shape) not in (1, 2) or shape[0] != n:
                raise ValueError(f"state[{name!r}] has shape {shape}, expected "
                                 f"({n}, k) for {n} vessels")
            fields.append((name, 1 if len(shape) == 1 else shape[1]))
        self.fields = tuple(fields)
        self.keys = tuple(name for name, _ in fields)
        self.n = n
        self.width = sum(k for _, k in fields)
        self._template = '{"t":%r,' + ",".join(
            f'"{name}":[' + ",".join([float_format] * k) + "]" for name, k in fields) + "}"
        self._null_template = self._template.replace(float_format, "%s")

    def schema(self, descriptions: dict[str, str] | None = None) -> bytes:
        """The JSON schema ``usv_mj.VesselState`` of these fields (``usv_mj.VesselState6`` with
        ``descriptions`` of fields, e.g. :data:`FULL_STATE_DOC`)."""
        props = {"t": {"type": "number", "description": "simulation time [s]"}}
        for name, k in self.fields:
            props[name] = {"type": "array", "items": {"type": ["number", "null"]},
                           "minItems": k, "maxItems": k}
            if descriptions and name in descriptions:
                props[name]["description"] = descriptions[name]
        title = STATE6_SCHEMA_NAME if descriptions else STATE_SCHEMA_NAME
        return json.dumps({"title": title, "type": "object", "properties": props,
                           "required": ["t", *self.keys]}).encode()

    def check(self, state: dict[str, np.ndarray]) -> None:
        """Raise if ``state``'s fields or widths differ from the first state's."""
        layout = _layout_of(state)
        if layout != self.fields:
            raise ValueError(f"state fields {layout} differ from the first message's "
                             f"{self.fields}; the schema is fixed at the first write")

    def rows(self, state: dict[str, np.ndarray]) -> list[list[float]]:
        """The state as one row of ``width`` numbers per vessel, fields in layout order."""
        if tuple(state) != self.keys:
            self.check(state)
        n = self.n
        try:
            block = np.concatenate(list(state.values()), axis=1)
        except (ValueError, np.exceptions.AxisError):  # a field of shape (n,), or a wrong shape
            self.check(state)
            block = np.concatenate([np.reshape(v, (n, -1)) for v in state.values()], axis=1)
        if block.shape != (n, self.width):
            self.check(state)
            raise ValueError(f"state arrays must have {n} rows (one per vessel), got "
                             f"{ {k: np.shape(v) for k, v in state.items()} }")
        return block.tolist()

    def message(self, t: float, row: list[float]) -> bytes:
        """The JSON state message of one vessel; non-finite numbers as ``null``."""
        text = self._template % (t, *row)
        if "nan" in text or "inf" in text:  # JSON has no NaN: write null (false hits cost time)
            text = self._null_template % (
                t, *("null" if not math.isfinite(v) else repr(v) for v in row))
        return text.encode()
