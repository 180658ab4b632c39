"""MCAP recording of a run, streamed while it runs and readable after a crash.

One file holds everything needed to look at, analyse and reproduce a run:

- ``/<vessel>/state``: JSON (schema ``usv_mj.VesselState``), ``{"t": t, "eta": [x, y, psi], ...}``
- ``/tf``: ``foxglove.FrameTransforms`` (protobuf), ``world`` -> each vessel frame
- ``/<vessel>/pose``: ``foxglove.PoseInFrame``, the vessel's pose in ``world``
- ``/scene``: ``foxglove.SceneUpdate``, hulls, reference lines, obstacles
- ``/events/...``: JSON, whatever :meth:`Recorder.write_event` is given

plus a metadata record ``usv-mj`` (versions, seed, command line) and the scenario file as an
attachment. ``log_time`` and ``publish_time`` are the simulation time in nanoseconds.

Crash safety: the ``mcap`` writer keeps the open chunk in memory, so chunks are small
(``chunk_size``, 32 KiB) and are also cut every :data:`FLUSH_INTERVAL_S` of wall-clock time, and
the file is written through with no user-space buffer. A run killed with SIGKILL therefore loses at
most the last ~0.5 s; :func:`read` and :func:`recover` take every complete chunk of such a file.

Cost: the per-step path (:meth:`Recorder.write_state`) formats the JSON from one template and
packs the pose protobufs by hand; :class:`_FastWriter` writes the same bytes as ``mcap.Writer``
at a fifth of its per-message cost (``bench/bench_logging.py``).
"""
from __future__ import annotations

import json
import math
import platform
import shlex
import struct
import subprocess
import sys
import time
import tomllib
import weakref
import zlib
from collections.abc import Iterator
from dataclasses import dataclass, field
from datetime import datetime, timezone
from importlib import metadata as _pkg_metadata
from os import PathLike
from pathlib import Path

import numpy as np
import zstandard
from foxglove_schemas_protobuf.Color_pb2 import Color
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from mcap.exceptions import McapError
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (Attachment, AttachmentIndex, Channel, Chunk, ChunkIndex, DataEnd, Footer,
                          Header, Message, Metadata, MetadataIndex, Schema, Statistics,
                          SummaryOffset)
from mcap.stream_reader import StreamReader
from mcap.writer import MCAP0_MAGIC, CompressionType, Writer
from mcap_protobuf.schema import build_file_descriptor_set

__all__ = ["Recorder", "read", "info", "recover", "read_attachment", "read_metadata",
           "METADATA_NAME", "STATE_SCHEMA_NAME"]

METADATA_NAME = "usv-mj"
STATE_SCHEMA_NAME = "usv_mj.VesselState"
WORLD_FRAME = "world"
# Longest wall-clock time a message may sit in the in-memory chunk: bounds what SIGKILL loses.
FLUSH_INTERVAL_S = 0.5
# Significant digits of the JSON state: 1e-12 relative, far below anything a state means, and
# ~3x cheaper to format than repr(float). Pass float_digits=17 for a bit-exact round trip.
_FLOAT_DIGITS = 12
_HULL_RGBA = (0.85, 0.45, 0.1, 0.9)
_REFERENCE_RGBA = (0.1, 0.8, 0.3, 0.9)
_OBSTACLE_RGBA = (0.6, 0.6, 0.65, 0.9)
_REFERENCE_WIDTH_M = 0.03
_DEFAULT_OBSTACLE_HEIGHT_M = 0.5  # the scenario's default (usv_mj.scenario)
# Errors that mean "the file ends here" when a killed run left it truncated.
_TRUNCATION_ERRORS = (McapError, struct.error, zstandard.ZstdError, ValueError, EOFError)


# Hand-encoded protobuf for the per-step pose messages (3x cheaper than filling message objects;
# tests decode them with the official foxglove classes). Wire format: tag = field << 3 | type.
# Pose / FrameTransform tail: Vector3 (x, y, z doubles) then Quaternion (x, y, z, w doubles).
_POSE = struct.Struct("<2sBdBdBd2sBdBdBdBd")


def _varint(value: int) -> bytes:
    out = bytearray()
    while value > 0x7F:
        out.append((value & 0x7F) | 0x80)
        value >>= 7
    out.append(value)
    return bytes(out)


def _field_bytes(number: int, payload: bytes) -> bytes:
    """A length-delimited protobuf field (wire type 2)."""
    return _varint(number << 3 | 2) + _varint(len(payload)) + payload


def _timestamp_field(ns: int) -> bytes:
    """Field 1 = google.protobuf.Timestamp{seconds, nanos}, as in PoseInFrame and FrameTransform."""
    sec, nsec = divmod(ns, 1_000_000_000)
    stamp = b"\x08" + _varint(sec) + b"\x10" + _varint(nsec)
    return b"\x0a" + bytes([len(stamp)]) + stamp


_POSE_IN_WORLD = _field_bytes(2, WORLD_FRAME.encode()) + b"\x1a\x43"  # frame_id; pose, 67 bytes


def _ns(t: float) -> int:
    return int(round(t * 1e9))


_REPO = Path(__file__).resolve().parents[1]


def _version(package: str) -> str:
    try:
        return _pkg_metadata.version(package)
    except _pkg_metadata.PackageNotFoundError:
        pass
    if package == "usv-mj":  # running from a source tree that is not installed
        try:
            with open(_REPO / "pyproject.toml", "rb") as f:
                return str(tomllib.load(f)["project"]["version"])
        except (OSError, KeyError, tomllib.TOMLDecodeError):
            pass
    return "unknown"


def _git_commit() -> str:
    """The source tree's commit (+ "-dirty" with local changes), or "" outside a checkout."""
    if not (_REPO / ".git").exists():
        return ""
    try:
        head = subprocess.run(["git", "-C", str(_REPO), "rev-parse", "HEAD"], capture_output=True,
                              text=True, timeout=5, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(_REPO), "diff", "--quiet", "HEAD", "--",
                                "usv_mj"], capture_output=True, timeout=5).returncode != 0
    except (OSError, subprocess.SubprocessError):
        return ""
    return head + ("-dirty" if dirty else "")


def _default_metadata(vessels: list[str]) -> dict[str, str]:
    """Versions and provenance; MuJoCo's version is read without importing it."""
    return {
        "usv_mj_version": _version("usv-mj"),
        "git_commit": _git_commit(),
        "mujoco_version": _version("mujoco"),
        "numpy_version": np.__version__,
        "python_version": platform.python_version(),
        "mcap_version": _version("mcap"),
        "platform": platform.platform(),
        "command_line": shlex.join(sys.argv),
        "vessels": ",".join(vessels),
        "created_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
    }


class _WriteThrough:
    """A file with no user-space buffer: every chunk the writer emits reaches the OS at once.

    It is deliberately not an ``io.RawIOBase``, which ``mcap.Writer`` would wrap in a buffer.
    """

    def __init__(self, path):
        self._file = open(path, "wb", buffering=0)
        self._pos = 0

    def write(self, data) -> int:
        view = memoryview(data)
        while view:
            n = self._file.write(view)
            view = view[n:]
        self._pos += len(data)
        return len(data)

    def tell(self) -> int:
        return self._pos

    def flush(self) -> None:
        pass

    def close(self) -> None:
        self._file.close()


_OP_MESSAGE = int(Opcode.MESSAGE)
_OP_MESSAGE_INDEX = int(Opcode.MESSAGE_INDEX)


class _FastWriter:
    """``mcap.writer.Writer`` (zstd chunks, all indexes, CRCs) with a cheap ``add_message``.

    The library's ``add_message`` costs ~5 us in Python (a dataclass, eight small writes, index
    bookkeeping); a run logs 2n + 1 messages per step, so this one appends one packed header
    and the payload to the open chunk instead. Everything else is written with the library's
    own record classes, in the library's order: the output is byte-identical to
    ``mcap.Writer(stream, chunk_size=..., compression=ZSTD)`` given the same calls
    (``tests/test_recording.py`` checks it), so readers see a file the library could have made.
    """

    _MESSAGE = struct.Struct("<BQHIQQ")  # opcode, record length, channel, sequence, log, publish

    def __init__(self, stream, chunk_size: int):
        self._stream = stream
        self._chunk_size = chunk_size
        self._rb = RecordBuilder()
        self._chunk = bytearray()
        self._chunk_index: dict[int, list[int]] = {}  # channel -> [log_time, offset, ...]
        self._chunk_messages = 0
        self._chunk_start = self._chunk_end = 0
        self._schemas: dict[int, Schema] = {}
        self._channels: dict[int, Channel] = {}
        self._chunk_indexes: list[ChunkIndex] = []
        self._attachment_indexes: list[AttachmentIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._counts: dict[int, int] = {}
        self._n_messages = self._n_chunks = self._n_metadata = self._n_attachments = 0
        self._start_time = self._end_time = 0

    def _flush_records(self) -> None:
        self._stream.write(self._rb.end())

    def _chunk_record(self, record) -> None:
        rb = RecordBuilder()
        record.write(rb)
        self._chunk += rb.end()

    def start(self, profile: str, library: str) -> None:
        self._stream.write(MCAP0_MAGIC)
        Header(profile, library).write(self._rb)
        self._flush_records()

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        schema = Schema(id=len(self._schemas) + 1, data=data, encoding=encoding, name=name)
        self._schemas[schema.id] = schema
        self._chunk_record(schema)
        self._maybe_finalize_chunk()
        return schema.id

    def register_channel(self, topic: str, message_encoding: str, schema_id: int,
                         metadata: dict[str, str] | None = None) -> int:
        channel = Channel(id=len(self._channels) + 1, topic=topic,
                          message_encoding=message_encoding, schema_id=schema_id,
                          metadata=dict(metadata or {}))
        self._channels[channel.id] = channel
        self._chunk_record(channel)
        self._maybe_finalize_chunk()
        return channel.id

    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int) -> None:
        chunk = self._chunk
        index = self._chunk_index.get(channel_id)
        if index is None:
            index = self._chunk_index[channel_id] = []
        index += (log_time, len(chunk))
        chunk += self._MESSAGE.pack(_OP_MESSAGE, 22 + len(data), channel_id, 0, log_time,
                                    publish_time)
        chunk += data
        if self._n_messages == 0:
            self._start_time = self._end_time = log_time
        elif log_time < self._start_time:
            self._start_time = log_time
        elif log_time > self._end_time:
            self._end_time = log_time
        self._n_messages += 1
        self._counts[channel_id] = self._counts.get(channel_id, 0) + 1
        if self._chunk_messages == 0:
            self._chunk_start = self._chunk_end = log_time
        elif log_time < self._chunk_start:
            self._chunk_start = log_time
        elif log_time > self._chunk_end:
            self._chunk_end = log_time
        self._chunk_messages += 1
        if len(chunk) > self._chunk_size:
            self._finalize_chunk()

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        self._flush_records()
        offset = self._stream.tell()
        self._n_metadata += 1
        Metadata(name=name, metadata=data).write(self._rb)
        self._metadata_indexes.append(MetadataIndex(offset=offset, length=self._rb.count,
                                                    name=name))
        self._flush_records()

    def add_attachment(self, create_time: int, log_time: int, name: str, media_type: str,
                       data: bytes) -> None:
        self._flush_records()
        offset = self._stream.tell()
        self._n_attachments += 1
        Attachment(create_time=create_time, log_time=log_time, name=name, media_type=media_type,
                   data=data).write(self._rb)
        self._attachment_indexes.append(AttachmentIndex(
            offset=offset, length=self._rb.count, create_time=create_time, log_time=log_time,
            data_size=len(data), name=name, media_type=media_type))
        self._flush_records()

    def _maybe_finalize_chunk(self) -> None:
        if len(self._chunk) > self._chunk_size:
            self._finalize_chunk()

    def _finalize_chunk(self) -> None:
        if self._chunk_messages == 0:
            return
        self._n_chunks += 1
        data = bytes(self._chunk)
        compressed = zstandard.compress(data)
        chunk = Chunk(compression="zstd", data=compressed, message_start_time=self._chunk_start,
                      message_end_time=self._chunk_end, uncompressed_crc=zlib.crc32(data),
                      uncompressed_size=len(data))
        self._flush_records()
        chunk_offset = self._stream.tell()
        chunk.write(self._rb)
        index = ChunkIndex(message_start_time=self._chunk_start, message_end_time=self._chunk_end,
                           chunk_start_offset=chunk_offset, chunk_length=self._rb.count,
                           message_index_offsets={}, message_index_length=0,
                           compression="zstd", compressed_size=len(compressed),
                           uncompressed_size=len(data))
        self._flush_records()
        index_start = self._stream.tell()
        for channel_id, entries in self._chunk_index.items():
            index.message_index_offsets[channel_id] = index_start + self._rb.count
            n = len(entries)
            self._rb.write(struct.pack(f"<BQHI{n}Q", _OP_MESSAGE_INDEX, 6 + 8 * n, channel_id,
                                       8 * n, *entries))
        index.message_index_length = self._rb.count
        self._flush_records()
        self._chunk_indexes.append(index)
        self._chunk = bytearray()
        self._chunk_index = {}
        self._chunk_messages = 0
        self._chunk_start = self._chunk_end = 0

    def flush(self) -> None:
        self._finalize_chunk()
        self._flush_records()
        self._stream.flush()

    def finish(self) -> None:
        """Data end, the summary (schemas, channels, statistics, indexes, offsets), footer."""
        self._finalize_chunk()
        DataEnd(0).write(self._rb)
        self._flush_records()
        summary_start = self._stream.tell()
        summary = RecordBuilder()
        offsets = []

        def group(opcode, records) -> None:
            start = summary.count
            for record in records:
                record.write(summary)
            offsets.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + start,
                                         group_length=summary.count - start))

        stats = Statistics(attachment_count=self._n_attachments, channel_count=len(self._channels),
                           channel_message_counts=self._counts, chunk_count=self._n_chunks,
                           message_count=self._n_messages, metadata_count=self._n_metadata,
                           message_start_time=self._start_time,
                           message_end_time=self._end_time, schema_count=len(self._schemas))
        group(Opcode.SCHEMA, self._schemas.values())
        group(Opcode.CHANNEL, self._channels.values())
        group(Opcode.STATISTICS, [stats])
        group(Opcode.CHUNK_INDEX, self._chunk_indexes)
        group(Opcode.ATTACHMENT_INDEX, self._attachment_indexes)
        group(Opcode.METADATA_INDEX, self._metadata_indexes)
        offset_start = summary_start + summary.count
        for offset in offsets:
            offset.write(summary)
        data = summary.end()
        crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 20, summary_start if data else 0,
                                     offset_start), zlib.crc32(data))
        self._stream.write(data)
        Footer(summary_start=summary_start if data else 0, summary_offset_start=offset_start,
               summary_crc=crc).write(self._rb)
        self._flush_records()
        self._stream.write(MCAP0_MAGIC)

def _finish(writer: _FastWriter, stream: _WriteThrough) -> None:
    try:
        writer.finish()
    finally:
        stream.close()


def _state_schema(fields: dict[str, int]) -> bytes:
    props = {"t": {"type": "number", "description": "simulation time [s]"}}
    for name, k in fields.items():
        props[name] = {"type": "array", "items": {"type": ["number", "null"]},
                       "minItems": k, "maxItems": k}
    return json.dumps({"title": STATE_SCHEMA_NAME, "type": "object", "properties": props,
                       "required": ["t", *fields]}).encode()


def _json_default(obj):
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"cannot encode {type(obj).__name__} as JSON")


def _finite_or_none(row: list[float]) -> list[float | None]:
    return [v if math.isfinite(v) else None for v in row]


class Recorder:
    """Streams a run to an MCAP file; a context manager whose ``__exit__`` calls :meth:`close`.

    Args:
        path: output file (``.mcap``).
        vessels: vessel names, in the row order of every state array.
        scenario_text: the scenario file's text, stored as attachment ``scenario_name``.
        metadata: extra ``usv-mj`` metadata (seed, command line, ...); values are stringified and
            override the defaults (library versions, ``sys.argv``, vessel names, creation time).
        chunk_size: uncompressed chunk size [bytes]; small, so that a killed run loses little.
        float_digits: significant digits of the JSON state (17 round-trips a float64 exactly).

    The file is also finished if the recorder is garbage-collected or the interpreter exits.
    """

    def __init__(self, path: str | PathLike, *, vessels: list[str], scenario_text: str = "",
                 scenario_name: str = "scenario.toml", metadata: dict[str, str] | None = None,
                 chunk_size: int = 32 * 1024, float_digits: int = _FLOAT_DIGITS):
        if not vessels:
            raise ValueError("Recorder needs at least one vessel, got vessels=[]")
        if len(set(vessels)) != len(vessels):
            raise ValueError(f"vessel names must be unique, got {vessels!r}")
        self.vessels = list(vessels)
        self._n = len(self.vessels)
        self._float_fmt = f"%.{int(float_digits)}g"
        self._stream = _WriteThrough(path)
        self._writer = _FastWriter(self._stream, chunk_size=chunk_size)
        self._finalizer = weakref.finalize(self, _finish, self._writer, self._stream)
        self._writer.start(profile="", library=f"usv-mj/{_version('usv-mj')}")
        meta = _default_metadata(self.vessels)
        meta.update({str(k): str(v) for k, v in (metadata or {}).items()})
        self._writer.add_metadata(METADATA_NAME, meta)
        if scenario_text:
            self._writer.add_attachment(create_time=time.time_ns(), log_time=0,
                                        name=scenario_name, media_type="application/toml",
                                        data=scenario_text.encode())
        self._proto_schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._state_layout: tuple[tuple[str, int], ...] | None = None
        self._state_keys: tuple[str, ...] = ()
        self._state_width = 0
        self._state_template = ""
        self._state_channels: list[int] = []
        self._pose_channels = [self._proto_channel(f"/{v}/pose", PoseInFrame)
                               for v in self.vessels]
        self._tf_channel = self._proto_channel("/tf", FrameTransforms)
        self._tf_frames = [_field_bytes(2, WORLD_FRAME.encode()) + _field_bytes(3, v.encode())
                           for v in self.vessels]
        self._last_flush = time.monotonic()

    # -- channels ---------------------------------------------------------------------------------
    def _proto_channel(self, topic: str, cls) -> int:
        name = cls.DESCRIPTOR.full_name
        if name not in self._proto_schemas:
            data = build_file_descriptor_set(cls).SerializeToString()
            self._proto_schemas[name] = self._writer.register_schema(name, "protobuf", data)
        channel = self._writer.register_channel(topic, "protobuf", self._proto_schemas[name])
        self._channels[topic] = channel
        return channel

    def _json_channel(self, topic: str, schema_name: str, schema: bytes) -> int:
        schema_id = self._writer.register_schema(schema_name, "jsonschema", schema)
        channel = self._writer.register_channel(topic, "json", schema_id)
        self._channels[topic] = channel
        return channel

    def _register_state(self, state: dict[str, np.ndarray]) -> None:
        layout = []
        for name, value in state.items():
            if name == "t":
                raise ValueError("state field 't' is reserved for the time stamp")
            shape = np.shape(value)
            if len(shape) not in (1, 2) or shape[0] != self._n:
                raise ValueError(f"state[{name!r}] has shape {shape}, expected "
                                 f"({self._n}, k) for {self._n} vessels")
            layout.append((name, 1 if len(shape) == 1 else shape[1]))
        self._state_layout = tuple(layout)
        self._state_keys = tuple(name for name, _ in layout)
        self._state_width = sum(k for _, k in layout)
        f = self._float_fmt
        self._state_template = '{"t":%r,' + ",".join(
            f'"{name}":[' + ",".join([f] * k) + "]" for name, k in layout) + "}"
        schema = _state_schema(dict(layout))
        self._state_schema_id = self._writer.register_schema(STATE_SCHEMA_NAME, "jsonschema",
                                                             schema)
        self._state_channels = []
        for v in self.vessels:
            topic = f"/{v}/state"
            channel = self._writer.register_channel(topic, "json", self._state_schema_id)
            self._channels[topic] = channel
            self._state_channels.append(channel)

    def _check_layout(self, state: dict[str, np.ndarray]) -> None:
        layout = tuple((name, 1 if np.ndim(v) == 1 else np.shape(v)[1])
                       for name, v in state.items())
        if layout != self._state_layout:
            raise ValueError(f"state fields {layout} differ from the first message's "
                             f"{self._state_layout}; the schema is fixed at the first write")

    # -- writing ----------------------------------------------------------------------------------
    def write_state(self, t: float, state: dict[str, np.ndarray]) -> None:
        """Log the fleet's state at time ``t`` [s].

        Args:
            t: simulation time [s].
            state: field name -> array ``(n_vessels, k)`` (or ``(n_vessels,)``); must hold
                ``"eta"`` ``(n, 3)`` = ``[x, y, psi]`` (m, m, rad). The fields and widths of the
                first call fix the schema.

        Writes ``/<vessel>/state`` (JSON), ``/tf`` and ``/<vessel>/pose``; costs ~0.1 ms for
        3 vessels (``bench/bench_logging.py``).
        """
        if self._state_layout is None:
            self._register_state(state)
        elif tuple(state) != self._state_keys:
            self._check_layout(state)
        t = float(t)
        ns = _ns(t)
        n = self._n
        try:
            block = np.concatenate(list(state.values()), axis=1)
        except (ValueError, np.exceptions.AxisError):  # a field of shape (n,), or a wrong shape
            self._check_layout(state)
            block = np.concatenate([np.reshape(v, (n, -1)) for v in state.values()], axis=1)
        if block.shape != (n, self._state_width):
            self._check_layout(state)
            raise ValueError(f"state arrays must have {n} rows (one per vessel), got "
                             f"{ {k: np.shape(v) for k, v in state.items()} }")
        rows = block.tolist()
        add = self._writer.add_message
        template = self._state_template
        for channel, row in zip(self._state_channels, rows):
            text = template % (t, *row)
            if "nan" in text or "inf" in text:  # JSON has no NaN: write null (false hits cost time)
                text = template.replace(self._float_fmt, "%s") % (
                    t, *("null" if v is None else repr(v) for v in _finite_or_none(row)))
            add(channel, ns, text.encode(), ns)
        self._write_poses(ns, np.asarray(state["eta"], dtype=float).reshape(n, 3))
        now = time.monotonic()
        if now - self._last_flush > FLUSH_INTERVAL_S:
            self._writer.flush()
            self._last_flush = now

    def _write_poses(self, ns: int, eta: np.ndarray) -> None:
        half = 0.5 * eta[:, 2]
        xs, ys = eta[:, 0].tolist(), eta[:, 1].tolist()
        qz, qw = np.sin(half).tolist(), np.cos(half).tolist()
        stamp = _timestamp_field(ns)
        add = self._writer.add_message
        transforms = []
        for i, channel in enumerate(self._pose_channels):
            pose = _POSE.pack(b"\x0a\x1b", 0x09, xs[i], 0x11, ys[i], 0x19, 0.0,
                              b"\x12\x24", 0x09, 0.0, 0x11, 0.0, 0x19, qz[i], 0x21, qw[i])
            add(channel, ns, stamp + _POSE_IN_WORLD + pose, ns)
            transform = stamp + self._tf_frames[i] + b"\x22" + pose[1:29] + b"\x2a" + pose[30:]
            transforms.append(_field_bytes(1, transform))
        add(self._tf_channel, ns, b"".join(transforms), ns)

    def write_scene(self, t: float, *, hulls: dict[str, tuple[float, float, float]],
                    references: dict[str, np.ndarray] | None = None,
                    obstacles: list[dict] | None = None) -> None:
        """Log the 3-D scene on ``/scene`` (``foxglove.SceneUpdate``); call once, or on change.

        Args:
            hulls: vessel -> ``(length, beam, height)`` [m]: a box in the vessel's frame, keel
                at z = 0.
            references: name -> array ``(T, 2)`` of world ``x, y`` [m], drawn as a line strip.
            obstacles: the scenario's obstacle dicts (as ``usv_mj.scene`` builds them):
                ``"kind"``, ``"pos"`` ``[x, y]`` [m], centred at z = 0; ``"cylinder"``:
                ``"radius"``, ``"height"``; ``"sphere"``: ``"radius"``; ``"box"``: ``"size"`` =
                half extents ``[hx, hy]``, ``"height"``; optional ``"yaw_deg"`` (or ``"yaw"``
                [rad]). A missing height defaults to 0.5 m, the scenario's default.
        """
        ns = _ns(float(t))
        update = SceneUpdate()
        for vessel, (length, beam, height) in hulls.items():
            entity = update.entities.add(frame_id=vessel, id=f"{vessel}/hull", frame_locked=True)
            entity.timestamp.FromNanoseconds(ns)
            cube = entity.cubes.add()
            cube.pose.position.z = 0.5 * height
            cube.pose.orientation.w = 1.0
            cube.size.x, cube.size.y, cube.size.z = float(length), float(beam), float(height)
            cube.color.CopyFrom(Color(r=_HULL_RGBA[0], g=_HULL_RGBA[1], b=_HULL_RGBA[2],
                                      a=_HULL_RGBA[3]))
        if references:
            entity = update.entities.add(frame_id=WORLD_FRAME, id="references")
            entity.timestamp.FromNanoseconds(ns)
            for name, xy in references.items():
                xy = np.asarray(xy, dtype=float)
                if xy.ndim != 2 or xy.shape[1] < 2:
                    raise ValueError(f"references[{name!r}] has shape {xy.shape}, expected (T, 2)")
                line = entity.lines.add(type=0, thickness=_REFERENCE_WIDTH_M)  # 0 = LINE_STRIP
                line.pose.orientation.w = 1.0
                line.color.CopyFrom(Color(r=_REFERENCE_RGBA[0], g=_REFERENCE_RGBA[1],
                                          b=_REFERENCE_RGBA[2], a=_REFERENCE_RGBA[3]))
                for x, y in xy[:, :2].tolist():
                    line.points.add(x=x, y=y)
        if obstacles:
            entity = update.entities.add(frame_id=WORLD_FRAME, id="obstacles")
            entity.timestamp.FromNanoseconds(ns)
            for i, obstacle in enumerate(obstacles):
                self._add_obstacle(entity, i, obstacle)
        data = update.SerializeToString()
        if "/scene" not in self._channels:
            self._proto_channel("/scene", SceneUpdate)
        self._writer.add_message(self._channels["/scene"], ns, data, ns)

    @staticmethod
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
        prim.color.CopyFrom(Color(r=_OBSTACLE_RGBA[0], g=_OBSTACLE_RGBA[1], b=_OBSTACLE_RGBA[2],
                                  a=_OBSTACLE_RGBA[3]))

    def write_event(self, t: float, channel: str, payload: dict) -> None:
        """Log ``payload`` as one JSON message on ``channel`` (e.g. ``"/events/contact"``).

        numpy arrays and scalars in ``payload`` are converted; ``"t"`` is added if absent.
        """
        if not channel.startswith("/"):
            raise ValueError(f"channel must start with '/', got {channel!r}")
        if channel not in self._channels:
            schema = json.dumps({"title": channel, "type": "object"}).encode()
            self._json_channel(channel, f"usv_mj.event{channel.replace('/', '.')}", schema)
        ns = _ns(float(t))
        body = {"t": float(t), **payload}
        self._writer.add_message(self._channels[channel], ns,
                                 json.dumps(body, default=_json_default).encode(), ns)

    def flush(self) -> None:
        """Cut the open chunk and hand it to the OS (done by itself every 0.5 s of wall time)."""
        self._writer.flush()
        self._last_flush = time.monotonic()

    def close(self) -> None:
        """Write the summary and footer and close the file; idempotent."""
        self._finalizer()

    @property
    def closed(self) -> bool:
        return not self._finalizer.alive

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


# -- reading (tolerant of truncated files) --------------------------------------------------------
@dataclass
class _Scan:
    """What a pass over a possibly truncated file saw."""

    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    metadata: list[Metadata] = field(default_factory=list)
    attachments: list[Attachment] = field(default_factory=list)
    complete: bool = False
    error: str = ""


def _records(path, scan: _Scan) -> Iterator[Message]:
    """Yield every message of every complete chunk; note schemas, channels, metadata on ``scan``.

    Stops quietly at the first truncated or corrupt record (recorded in ``scan.error``).
    """
    with open(path, "rb") as f:
        records = StreamReader(f, validate_crcs=True).records
        while True:
            try:
                record = next(records)
            except StopIteration:
                return
            except _TRUNCATION_ERRORS as err:
                scan.error = f"{type(err).__name__}: {err}" if str(err) else type(err).__name__
                return
            if isinstance(record, Message):
                yield record
            elif isinstance(record, Schema):
                scan.schemas.setdefault(record.id, record)
            elif isinstance(record, Channel):
                scan.channels.setdefault(record.id, record)
            elif isinstance(record, Metadata):
                scan.metadata.append(record)
            elif isinstance(record, Attachment):
                scan.attachments.append(record)
            elif isinstance(record, Footer):
                scan.complete = True


def _state_topic(topic: str) -> str | None:
    parts = topic.split("/")
    return parts[1] if len(parts) == 3 and parts[0] == "" and parts[2] == "state" else None


def read(path: str | PathLike) -> dict[str, dict[str, np.ndarray]]:
    """Read the state channels: vessel -> field -> array ``(T, k)``, plus ``"t"`` ``(T,)``.

    Works on a truncated file (a killed run): every message of every complete chunk is returned.
    JSON ``null`` (a non-finite value at write time) reads back as NaN.
    """
    scan = _Scan()
    rows: dict[str, list[dict]] = {}
    for message in _records(path, scan):
        channel = scan.channels.get(message.channel_id)
        vessel = _state_topic(channel.topic) if channel else None
        if vessel is not None and channel.message_encoding == "json":
            rows.setdefault(vessel, []).append(json.loads(message.data))
    out: dict[str, dict[str, np.ndarray]] = {}
    for vessel, msgs in rows.items():
        msgs.sort(key=lambda m: m["t"])
        fields = {"t": np.array([m["t"] for m in msgs], dtype=float)}
        for name in msgs[0]:
            if name != "t":
                fields[name] = np.array([m[name] for m in msgs], dtype=float)
        out[vessel] = fields
    return out


def read_metadata(path: str | PathLike, name: str = METADATA_NAME) -> dict[str, str]:
    """The metadata record ``name`` (default ``usv-mj``); ``{}`` if the file has none."""
    scan = _Scan()
    for _ in _records(path, scan):
        pass
    for record in scan.metadata:
        if record.name == name:
            return dict(record.metadata)
    return {}


def read_attachment(path: str | PathLike, name: str) -> bytes | None:
    """The data of attachment ``name`` (e.g. ``"scenario.toml"``), or ``None``."""
    scan = _Scan()
    for _ in _records(path, scan):
        pass
    for record in scan.attachments:
        if record.name == name:
            return bytes(record.data)
    return None


def info(path: str | PathLike) -> str:
    """A human-readable summary: duration, channels, counts, schemas, metadata, attachments."""
    scan = _Scan()
    counts: dict[int, int] = {}
    first: dict[int, int] = {}
    last: dict[int, int] = {}
    for message in _records(path, scan):
        c = message.channel_id
        counts[c] = counts.get(c, 0) + 1
        first.setdefault(c, message.log_time)
        first[c] = min(first[c], message.log_time)
        last[c] = max(last.get(c, 0), message.log_time)
    t0 = min(first.values(), default=0) * 1e-9
    t1 = max(last.values(), default=0) * 1e-9
    status = "complete" if scan.complete else f"TRUNCATED ({scan.error or 'no footer'})"
    lines = [f"file:      {path}", f"status:    {status}",
             f"messages:  {sum(counts.values())}",
             f"duration:  {t1 - t0:.3f} s  ({t0:.3f} .. {t1:.3f} s sim time)", "channels:"]
    for cid, channel in sorted(scan.channels.items()):
        n = counts.get(cid, 0)
        span = (last.get(cid, 0) - first.get(cid, 0)) * 1e-9
        rate = f"{(n - 1) / span:8.2f} Hz" if n > 1 and span > 0 else " " * 11
        schema = scan.schemas.get(channel.schema_id)
        lines.append(f"  {channel.topic:<28} {n:>8} msgs {rate}  "
                     f"{channel.message_encoding}/{schema.name if schema else '-'}")
    lines.append("schemas:")
    lines += [f"  {s.id}: {s.name} ({s.encoding}, {len(s.data)} B)"
              for s in sorted(scan.schemas.values(), key=lambda s: s.id)]
    lines.append("metadata:")
    for record in scan.metadata:
        lines.append(f"  [{record.name}]")
        lines += [f"    {k} = {v}" for k, v in record.metadata.items()]
    lines.append("attachments:")
    lines += [f"  {a.name} ({a.media_type}, {len(a.data)} B)" for a in scan.attachments]
    return "\n".join(lines)


def recover(path: str | PathLike, out_path: str | PathLike) -> int:
    """Rewrite a (possibly truncated) log as a complete, indexed one; returns messages recovered.

    Schemas, channels, metadata and attachments are carried over; a message whose chunk was cut
    by the crash is lost (at most the last ~0.5 s of wall time of the run).
    """
    if str(path) == str(out_path):
        raise ValueError(f"recover() cannot overwrite its input {path!r}")
    scan = _Scan()
    with open(out_path, "wb") as f:
        writer = Writer(f, compression=CompressionType.ZSTD)
        writer.start(profile="", library=f"usv-mj/{_version('usv-mj')} recover")
        schema_ids: dict[int, int] = {}
        channel_ids: dict[int, int] = {}
        n = 0
        for message in _records(path, scan):
            cid = message.channel_id
            if cid not in channel_ids:
                channel = scan.channels[cid]
                sid = channel.schema_id
                if sid and sid not in schema_ids:
                    s = scan.schemas[sid]
                    schema_ids[sid] = writer.register_schema(s.name, s.encoding, s.data)
                channel_ids[cid] = writer.register_channel(
                    channel.topic, channel.message_encoding, schema_ids.get(sid, 0),
                    dict(channel.metadata))
            writer.add_message(channel_ids[cid], message.log_time, message.data,
                               message.publish_time, message.sequence)
            n += 1
        for record in scan.metadata:
            writer.add_metadata(record.name, dict(record.metadata))
        for a in scan.attachments:
            writer.add_attachment(a.create_time, a.log_time, a.name, a.media_type, a.data)
        writer.finish()
    return n

