"""Reading a log, tolerant of truncated files: state arrays, metadata, attachments, a summary.

A run killed mid-write leaves a file with no summary or footer and a cut last chunk; every
reader here takes every record of every complete chunk and stops quietly at the cut.
"""
from __future__ import annotations

import io
import json
import math
import struct
from collections.abc import Iterator
from dataclasses import dataclass, field
from os import PathLike

import numpy as np
import zstandard
from mcap.exceptions import McapError
from mcap.records import Attachment, Channel, Chunk, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk

from usv_mj.recording.provenance import METADATA_NAME

# Errors that mean "the file ends here" when a killed run left it truncated.
_TRUNCATION_ERRORS = (McapError, struct.error, zstandard.ZstdError, ValueError, EOFError)
# Hostile files: no chunk may decompress to more than this (ours are 128 KiB; mcap's default is
# 1 MiB), and no record may claim more than MAX_RECORD_BYTES, whatever its header declares.
MAX_CHUNK_BYTES = 64 * 1024 * 1024
MAX_RECORD_BYTES = 256 * 1024 * 1024


class LogError(ValueError):
    """A log whose content cannot be what usv-mj wrote: a bomb, a malformed state message."""


def _decompress(chunk: Chunk) -> bytes:
    """The chunk's records, decompressed to at most MAX_CHUNK_BYTES (a zstd/lz4 bomb is refused)."""
    if chunk.uncompressed_size > MAX_CHUNK_BYTES:
        raise LogError(f"a chunk declares {chunk.uncompressed_size} uncompressed bytes "
                       f"(more than the {MAX_CHUNK_BYTES} a reader accepts)")
    if chunk.compression == "zstd":
        reader = zstandard.ZstdDecompressor().stream_reader(io.BytesIO(chunk.data))
        data = reader.read(MAX_CHUNK_BYTES + 1)
    elif chunk.compression == "lz4":
        import lz4.frame
        data = lz4.frame.LZ4FrameDecompressor().decompress(chunk.data, max_length=MAX_CHUNK_BYTES + 1)
    elif chunk.compression == "":
        data = chunk.data
    else:
        raise LogError(f"a chunk has unknown compression {chunk.compression!r}")
    if len(data) > MAX_CHUNK_BYTES or len(data) != chunk.uncompressed_size:
        raise LogError(f"a chunk decompresses to {'more than ' if len(data) > MAX_CHUNK_BYTES else ''}"
                       f"{len(data)} bytes, not the {chunk.uncompressed_size} it declares")
    return data


def _records(f) -> Iterator:
    """The file's records, chunks broken up by :func:`_decompress` (capped)."""
    for record in StreamReader(f, validate_crcs=True, emit_chunks=True,
                               record_size_limit=MAX_RECORD_BYTES).records:
        if isinstance(record, Chunk):
            plain = Chunk(compression="", data=_decompress(record), message_start_time=record.message_start_time,
                          message_end_time=record.message_end_time, uncompressed_crc=record.uncompressed_crc,
                          uncompressed_size=record.uncompressed_size)
            yield from breakup_chunk(plain, validate_crc=True)
        else:
            yield record


@dataclass
class Scan:
    """What a pass over a possibly truncated file saw."""

    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    metadata: list[Metadata] = field(default_factory=list)
    attachments: list[Attachment] = field(default_factory=list)
    complete: bool = False
    error: str = ""


def messages(path: str | PathLike, scan: Scan) -> Iterator[Message]:
    """Yield every message of every complete chunk; note schemas, channels, metadata on ``scan``.

    Stops quietly at the first truncated or corrupt record (recorded in ``scan.error``).
    """
    with open(path, "rb") as f:
        records = _records(f)
        while True:
            try:
                record = next(records)
            except StopIteration:
                return
            except LogError:
                raise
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


def _scan(path: str | PathLike) -> Scan:
    """Everything but the messages."""
    scan = Scan()
    for _ in messages(path, scan):
        pass
    return scan


def _state_topic(topic: str) -> str | None:
    parts = topic.split("/")
    return parts[1] if len(parts) == 3 and parts[0] == "" and parts[2] == "state" else None


def read(path: str | PathLike) -> dict[str, dict[str, np.ndarray]]:
    """Read the state channels: vessel -> field -> array ``(T, k)``, plus ``"t"`` ``(T,)``.

    Works on a truncated file (a killed run): every message of every complete chunk is returned.
    JSON ``null`` (a non-finite value at write time) reads back as NaN.
    """
    scan = Scan()
    rows: dict[str, list[dict]] = {}
    for message in messages(path, scan):
        channel = scan.channels.get(message.channel_id)
        vessel = _state_topic(channel.topic) if channel else None
        if vessel is not None and channel.message_encoding == "json":
            rows.setdefault(vessel, []).append(_state_message(message.data, channel.topic))
    out: dict[str, dict[str, np.ndarray]] = {}
    for vessel, msgs in rows.items():
        msgs.sort(key=lambda m: m["t"])
        fields = {"t": np.array([m["t"] for m in msgs], dtype=float)}
        for name in msgs[0]:
            if name != "t":
                try:
                    fields[name] = np.array([m[name] for m in msgs], dtype=float)
                except (KeyError, TypeError, ValueError) as exc:
                    raise LogError(f"/{vessel}/state: field {name!r} is not one array of numbers ({exc})") from None
                if fields[name].ndim > 2:
                    raise LogError(f"/{vessel}/state: field {name!r} is nested more than one level deep")
        out[vessel] = fields
    return out


def _state_message(data: bytes, topic: str) -> dict:
    """One state message: a JSON object with a finite ``t`` (deep nesting refused, not recursed)."""
    try:
        message = json.loads(data)
    except RecursionError:
        raise LogError(f"{topic}: a message nested too deeply to be a state") from None
    except ValueError as exc:
        raise LogError(f"{topic}: a message is not JSON ({exc})") from None
    t = message.get("t") if isinstance(message, dict) else None
    if not isinstance(t, (int, float)) or isinstance(t, bool) or not math.isfinite(t):
        raise LogError(f"{topic}: a message has no finite time t (got {t!r})")
    return message


def read_metadata(path: str | PathLike, name: str = METADATA_NAME) -> dict[str, str]:
    """The metadata record ``name`` (default ``usv-mj``); ``{}`` if the file has none."""
    for record in _scan(path).metadata:
        if record.name == name:
            return dict(record.metadata)
    return {}


def read_attachment(path: str | PathLike, name: str) -> bytes | None:
    """The data of attachment ``name`` (e.g. ``"scenario.toml"``), or ``None``."""
    for record in _scan(path).attachments:
        if record.name == name:
            return bytes(record.data)
    return None


def info(path: str | PathLike) -> str:
    """A human-readable summary: duration, channels, counts, schemas, metadata, attachments."""
    scan = Scan()
    counts: dict[int, int] = {}
    first: dict[int, int] = {}
    last: dict[int, int] = {}
    for message in messages(path, scan):
        c = message.channel_id
        counts[c] = counts.get(c, 0) + 1
        first[c] = min(first.get(c, message.log_time), message.log_time)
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
    return "\n".join(lines + _info_records(scan))


def _info_records(scan: Scan) -> list[str]:
    """The schemas, metadata and attachments section of :func:`info`."""
    lines = ["schemas:"]
    lines += [f"  {s.id}: {s.name} ({s.encoding}, {len(s.data)} B)"
              for s in sorted(scan.schemas.values(), key=lambda s: s.id)]
    lines.append("metadata:")
    for record in scan.metadata:
        lines.append(f"  [{record.name}]")
        lines += [f"    {k} = {v}" for k, v in record.metadata.items()]
    lines.append("attachments:")
    lines += [f"  {a.name} ({a.media_type}, {len(a.data)} B)" for a in scan.attachments]
    return lines
