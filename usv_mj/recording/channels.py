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

    def schema(self) -> bytes:
        """The JSON schema ``usv_mj.VesselState`` of these fields."""
        props = {"t": {"type": "number", "description": "simulation time [s]"}}
        for name, k in self.fields:
            props[name] = {"type": "array", "items": {"type": ["number", "null"]},
                           "minItems": k, "maxItems": k}
        return json.dumps({"title": STATE_SCHEMA_NAME, "type": "object", "properties": props,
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
