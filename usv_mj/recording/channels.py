"""Channels and schemas of a log: the state message layout, protobuf and JSON channels.

A state message is one JSON object per vessel and time, ``{"t": t, "<field>": [...], ...}``;
its fields and widths are fixed by the first :meth:`usv_mj.recording.Recorder.write_state`
and published as the JSON schema ``usv_mj.VesselState``. Non-finite numbers are written as
``null`` (JSON has no NaN).
"""
from __future__ import annotations

import functools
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

_PER_AXIS = "per axis x, y, psi"
# What each state field of a run means, with units (the schema's ``description``s); a field not
# listed here (a library caller's own) is described as such.
FIELDS = {
    "eta": "position and heading [x, y, psi] in the world frame (m, m, rad)",
    "nu": "body-frame velocity [u, v, r] (m/s, m/s, rad/s)",
    "tau": "generalized force applied to the hull, body frame [X, Y, N] (N, N, N m)",
    "tau_cmd": "generalized force the controller commanded, before actuator limits, body frame [X, Y, N] (N, N, N m)",
    "eta_d": "reference position and heading [x_d, y_d, psi_d] in the world frame (m, m, rad)",
    "eta_d_dot": "reference velocity, world frame [x_d', y_d', psi_d'] (m/s, m/s, rad/s)",
    "delta": "true lumped disturbance Delta = eta'' - R M^-1 tau, world frame (m/s^2, m/s^2, rad/s^2)",
    "delta_hat": "the observer's estimate of Delta, world frame (m/s^2, m/s^2, rad/s^2); 0 without an observer",
    "ctrl": "MuJoCo controls of the vessel's actuators in model order (N for a thruster or force motor, "
            "N m for a moment motor)",
    "eta6": "6-DOF pose [x, y, z, phi, theta, psi], world frame z up (m, m, m, rad, rad, rad); null for a planar vessel",
    "nu6": "6-DOF body velocity [u, v, w, p, q, r], body FLU (m/s, m/s, m/s, rad/s, rad/s, rad/s); null for a planar vessel",
    "eta_meas": "measured position and heading [x, y, psi] from the sensors (m, m, rad)",
    "nu_meas": "measured body-frame velocity [u, v, r] from the sensors (m/s, m/s, rad/s)",
    "s": f"sliding variable S of FTFISM or TSM, {_PER_AXIS} (units of eta': m/s, m/s, rad/s)",
    "integral": f"controller integral state: FTFISM's I (m/s, m/s, rad/s), PID's integral of the "
                f"position error (m s, m s, rad s), {_PER_AXIS}",
    "z2": "backstepping error z2 = eta' - alpha, world frame (m/s, m/s, rad/s)",
    "steer_sign": "zig-zag maneuver's steering sign (+1 port, -1 starboard)",
    "psi_d": "autopilot's desired heading (rad)",
    "r_d": "autopilot's desired yaw rate (rad/s)",
    "u_d": "autopilot's desired surge speed (m/s)",
    "saturated": "1 where the autopilot's [surge, yaw] command saturated, else 0",
    "phi_e": f"FT-DO's measured Phi_e = eta' - Phi, {_PER_AXIS} (m/s, m/s, rad/s)",
    "phi_e_hat": f"FT-DO's estimate of Phi_e, {_PER_AXIS} (m/s, m/s, rad/s)",
    "z_hat": f"FT-DO's second state z_hat, {_PER_AXIS} (m/s^2, m/s^2, rad/s^2)",
    "x2_hat": "ESO's estimate of x2 = eta', world frame (m/s, m/s, rad/s)",
    "cross_track": "LOS cross-track error y_e to the active leg (m)",
    "along_track": "LOS along-track distance from the path's start (m)",
    "los_state": "LOS guidance state: ILOS integral of y_e (m s) or ALOS crab-angle estimate beta_hat (rad)",
}
_OWN_FIELD = "a state field of the caller's own (not a usv-mj field), one row per vessel"

_NUMBER = {"type": ["number", "null"]}
# The event channels usv-mj writes: property -> (JSON type, description with unit).
EVENTS = {
    "/events/contact": {
        "t": ("number", "simulation time the two bodies started touching [s]"),
        "body1": ("string", "MJCF name of the first body (the lower body id)"),
        "body2": ("string", "MJCF name of the second body"),
        "impact_speed": ("number", "relative speed of the two bodies along the contact normal at first contact [m/s]"),
    },
}
_EVENT_T = "simulation time of the event [s]"
# Any other event channel (e.g. /trials/results): each further property is a number whose key names it.
_EVENT_OTHER = ("a quantity named by its key; /trials/results: lengths in m, times in s, overshoots in deg, "
                "yaw rates in rad/s, *_L in ship lengths, speed_loss a fraction (usv-mj trials, trials.json)")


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
            data = _descriptor_set(cls)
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


@functools.cache
def _descriptor_set(cls) -> bytes:
    """The serialized FileDescriptorSet of protobuf class ``cls`` (built once per process)."""
    return build_file_descriptor_set(cls).SerializeToString()


def event_schema(topic: str) -> tuple[str, bytes]:
    """Schema name and JSON schema of the event channel ``topic`` (e.g. ``/events/contact``):
    every property described, with its unit (:data:`EVENTS`)."""
    schema: dict = {"title": topic, "type": "object"}
    if topic in EVENTS:
        schema["properties"] = {k: {"type": kind, "description": doc} for k, (kind, doc) in EVENTS[topic].items()}
        schema["required"] = list(EVENTS[topic])
    else:
        schema["properties"] = {"t": {"type": "number", "description": _EVENT_T}}
        schema["additionalProperties"] = {**_NUMBER, "description": _EVENT_OTHER}
    return f"usv_mj.event{topic.replace('/', '.')}", json.dumps(schema).encode()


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
        self.float_format = float_format

    def literals(self) -> list[str]:
        """The template's text around its numbers: ``width + 2`` pieces, before ``t``, before each
        number, after the last (what the bulk encoder, usv_mj.recording.bulk, writes)."""
        return self._template.replace("%r", "\0").replace(self.float_format, "\0").split("\0")

    def always_reference(self) -> bool:
        """True if the template's own text trips :meth:`message`'s non-finite check (a field name
        holding ``nan`` or ``inf``): every message then takes the ``null`` template's path."""
        text = "".join(self.literals())
        return "nan" in text or "inf" in text

    def into(self, state: dict[str, np.ndarray], out: np.ndarray) -> None:
        """Write the state's rows (as :meth:`rows`) into ``out`` (n, width), no Python floats."""
        if tuple(state) != self.keys:
            self.check(state)
        try:
            np.concatenate(list(state.values()), axis=1, out=out)
        except (ValueError, TypeError, np.exceptions.AxisError):
            out[:] = self.rows(state)

    def schema(self, descriptions: dict[str, str] | None = None) -> bytes:
        """The JSON schema ``usv_mj.VesselState`` of these fields (``usv_mj.VesselState6`` with
        ``descriptions`` of fields, e.g. :data:`FULL_STATE_DOC`)."""
        props = {"t": {"type": "number", "description": "simulation time [s]"}}
        for name, k in self.fields:
            props[name] = {"type": "array", "items": {"type": ["number", "null"]},
                           "minItems": k, "maxItems": k,
                           "description": (descriptions or {}).get(name) or FIELDS.get(name, _OWN_FIELD)}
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
