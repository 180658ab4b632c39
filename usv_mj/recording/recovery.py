"""Recovery of a truncated log (a killed run) into a complete, indexed MCAP file."""
from __future__ import annotations

import os
from os import PathLike

from mcap.writer import CompressionType, Writer

from usv_mj.recording.files import open_new, replacing
from usv_mj.recording.provenance import version
from usv_mj.recording.recorder import END_NAME
from usv_mj.recording.reader import Scan, messages


def recover(path: str | PathLike, out_path: str | PathLike) -> int:
    """Rewrite a (possibly truncated) log as a complete, indexed one; returns messages recovered.

    Schemas, channels, metadata and attachments are carried over; a message whose chunk was cut
    by the crash is lost (at most the last ~0.5 s of wall time of the run).
    """
    if str(path) == str(out_path):
        raise ValueError(f"recover() cannot overwrite its input {path!r}")
    with replacing(out_path) as tmp:
        with open(open_new(tmp), "wb") as f:
            n = _rewrite(path, f)
    return n


def _rewrite(path, f) -> int:
    """Every complete record of ``path`` into the open file ``f``; the messages copied."""
    scan = Scan()
    writer = Writer(f, compression=CompressionType.ZSTD)
    writer.start(profile="", library=f"usv-mj/{version('usv-mj')} recover")
    schema_ids: dict[int, int] = {}
    channel_ids: dict[int, int] = {}
    n = 0
    for message in messages(path, scan):
        cid = message.channel_id
        if cid not in channel_ids:
            channel_ids[cid] = _copy_channel(writer, scan, cid, schema_ids)
        writer.add_message(channel_ids[cid], message.log_time, message.data,
                           message.publish_time, message.sequence)
        n += 1
    for record in scan.metadata:
        writer.add_metadata(record.name, dict(record.metadata))
    if not any(record.name == END_NAME for record in scan.metadata):  # killed: it never said
        writer.add_metadata(END_NAME, {"status": "killed", "reason": "recovered from a truncated log",
                                       "messages_recovered": str(n)})
    for a in scan.attachments:
        writer.add_attachment(a.create_time, a.log_time, a.name, a.media_type, a.data)
    writer.finish()
    f.flush()
    os.fsync(f.fileno())
    return n


def _copy_channel(writer: Writer, scan: Scan, cid: int, schema_ids: dict[int, int]) -> int:
    """Register channel ``cid`` of ``scan`` (and its schema, once) with ``writer``; its new id."""
    channel = scan.channels[cid]
    sid = channel.schema_id
    if sid and sid not in schema_ids:
        s = scan.schemas[sid]
        schema_ids[sid] = writer.register_schema(s.name, s.encoding, s.data)
    return writer.register_channel(channel.topic, channel.message_encoding,
                                   schema_ids.get(sid, 0), dict(channel.metadata))
