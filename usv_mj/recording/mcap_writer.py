"""The MCAP file writer: ``mcap.Writer``'s output at a fifth of its per-message cost.

:class:`WriteThrough` is the file (no user-space buffer, so a killed run loses only the open
chunk); :class:`FastWriter` writes zstd chunks with every index, CRC and summary record, in
the library's order, so readers see a file ``mcap.Writer`` could have made.
"""
from __future__ import annotations

import functools
import struct
import zlib

import numpy as np
import zstandard
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (Attachment, AttachmentIndex, Channel, Chunk, ChunkIndex, DataEnd, Footer,
                          Header, Metadata, MetadataIndex, Schema, Statistics, SummaryOffset)
from mcap.writer import MCAP0_MAGIC

ZSTD_LEVEL = 1  # the chunks' zstd level (FastWriter)

from usv_mj.recording.files import open_new

_OP_MESSAGE = int(Opcode.MESSAGE)
_OP_MESSAGE_INDEX = int(Opcode.MESSAGE_INDEX)
_MESSAGE = struct.Struct("<BQHIQQ")  # opcode, record length, channel, sequence, log, publish
_MESSAGE_FIXED_BYTES = 22  # channel (2) + sequence (4) + log_time (8) + publish_time (8)


class WriteThrough:
    """A file with no user-space buffer: every chunk the writer emits reaches the OS at once.

    It is deliberately not an ``io.RawIOBase``, which ``mcap.Writer`` would wrap in a buffer.
    """

    def __init__(self, path, *, exclusive: bool = False):
        # exclusive: a new file only (O_EXCL | O_NOFOLLOW), never a symlink's target
        self._file = open(open_new(path), "wb", buffering=0) if exclusive else open(path, "wb", buffering=0)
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


class FastWriter:
    """``mcap.writer.Writer`` (zstd chunks, all indexes, CRCs) with a cheap ``add_message``.

    The library's ``add_message`` costs ~5 us in Python (a dataclass, eight small writes, index
    bookkeeping); a run logs 2n + 1 messages per step, so this one appends one packed header
    and the payload to the open chunk instead. Everything else is written with the library's
    own record classes, in the library's order: the output is byte-identical to
    ``mcap.Writer(stream, chunk_size=..., compression=ZSTD)`` given the same calls and
    ``zstd_level=3`` (the library's zstandard level; ``tests/test_recording.py`` checks it), so
    readers see a file the library could have made. The default ``zstd_level`` is 1: on the
    bundled scenarios' logs it compresses their chunks in half of level 3's time and to 2-8 %
    fewer bytes (``python bench/bench_compression.py``); a chunk of any level is read alike.
    """

    def __init__(self, stream, chunk_size: int, zstd_level: int = ZSTD_LEVEL):
        self._stream = stream
        self._chunk_size = chunk_size
        self._rb = RecordBuilder()
        self._chunk = bytearray()
        self._chunk_index: dict[int, list[int]] = {}  # channel -> [log_time, offset, ...]
        self._chunk_bulk: list[tuple] = []  # add_encoded's (channels, log times, offsets) of the open chunk
        self._zstd = zstandard.ZstdCompressor(level=zstd_level)
        self._chunk_messages = 0
        self._chunk_start = self._chunk_end = 0
        self._schemas: dict[int, bytes] = {}  # id -> the serialized record
        self._channels: dict[int, bytes] = {}
        self._chunk_indexes: list[ChunkIndex] = []
        self._attachment_indexes: list[AttachmentIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._counts: dict[int, int] = {}
        self._counted = 0  # channels in _counts before the open chunk
        self._n_messages = self._n_chunks = self._n_metadata = self._n_attachments = 0
        self._start_time = self._end_time = 0

    def _flush_records(self) -> None:
        self._stream.write(self._rb.end())

    def _chunk_record(self, data: bytes) -> None:
        """Append a schema or channel record to the open chunk (cut if it is full)."""
        self._chunk += data
        if len(self._chunk) > self._chunk_size:
            self._finalize_chunk()

    def _write_outside_chunks(self, record) -> tuple[int, int]:
        """Write ``record`` between chunks; its (offset, length) for the summary's index."""
        self._flush_records()
        offset = self._stream.tell()
        record.write(self._rb)
        length = self._rb.count
        self._flush_records()
        return offset, length

    def start(self, profile: str, library: str) -> None:
        self._stream.write(MCAP0_MAGIC)
        Header(profile, library).write(self._rb)
        self._flush_records()

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        schema_id = len(self._schemas) + 1
        self._schemas[schema_id] = record = _schema_record(schema_id, data, encoding, name)
        self._chunk_record(record)
        return schema_id

    def register_channel(self, topic: str, message_encoding: str, schema_id: int,
                         metadata: dict[str, str] | None = None) -> int:
        channel_id = len(self._channels) + 1
        self._channels[channel_id] = record = _channel_record(channel_id, topic, message_encoding, schema_id,
                                                              tuple((metadata or {}).items()))
        self._chunk_record(record)
        return channel_id

    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int) -> None:
        chunk = self._chunk
        index = self._chunk_index.get(channel_id)
        if index is None:
            index = self._chunk_index[channel_id] = []
        index += (log_time, len(chunk))
        chunk += _MESSAGE.pack(_OP_MESSAGE, _MESSAGE_FIXED_BYTES + len(data), channel_id, 0,
                               log_time, publish_time)
        chunk += data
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

    def add_encoded(self, data: bytes, starts: np.ndarray, channels: np.ndarray, times: np.ndarray) -> None:
        """Message records encoded elsewhere (usv_mj.recording.blocks): record k is
        ``data[starts[k]:starts[k + 1]]`` on ``channels[k]`` at ``times[k]``. The chunks are cut
        exactly where ``add_message`` would cut them, given the same messages one by one."""
        k, total = 0, len(channels)
        ends = starts[1:]
        while k < total:
            room = self._chunk_size - len(self._chunk)
            last = int(np.searchsorted(ends, starts[k] + room, side="right"))  # first record that overflows
            stop = min(last + 1, total)
            self._append_records(data, starts, channels[k:stop], times[k:stop], k, stop)
            if last < total:
                self._finalize_chunk()
            k = stop

    def _append_records(self, data, starts, channels, times, k: int, stop: int) -> None:
        """Records k .. stop - 1 into the open chunk; their index entries wait for the chunk's end."""
        base = len(self._chunk) - int(starts[k])
        self._chunk += data[starts[k]:starts[stop]]
        self._chunk_bulk.append((channels, times, starts[k:stop] + base))
        lo, hi = int(times.min()), int(times.max())
        if self._chunk_messages == 0:
            self._chunk_start, self._chunk_end = lo, hi
        else:
            self._chunk_start, self._chunk_end = min(self._chunk_start, lo), max(self._chunk_end, hi)
        self._chunk_messages += stop - k
        self._n_messages += stop - k

    def _merge_bulk_index(self) -> None:
        """The open chunk's bulk records into its per-channel index (in offset order) and counts."""
        if not self._chunk_bulk:
            return
        channels, times, offsets = (np.concatenate(parts) for parts in zip(*self._chunk_bulk))
        self._chunk_bulk = []
        order = np.lexsort((offsets, channels))
        ids, first, counts = np.unique(channels[order], return_index=True, return_counts=True)
        pairs = np.column_stack((times[order], offsets[order])).ravel().tolist()
        for cid, a, c in zip(ids.tolist(), first.tolist(), counts.tolist()):
            index = self._chunk_index.get(cid)
            entries = pairs[2 * a:2 * (a + c)]
            if index is None:
                self._chunk_index[cid] = entries
            else:  # the channel also has add_message entries in this chunk: merge by offset
                merged = sorted(zip(index[::2] + entries[::2], index[1::2] + entries[1::2]), key=lambda e: e[1])
                self._chunk_index[cid] = [v for pair in merged for v in pair]
            self._counts[cid] = self._counts.get(cid, 0) + c
        self._in_first_order()

    def _in_first_order(self) -> None:
        """The open chunk's index, and the counts of the channels new in it, in the order of their
        first message in the chunk: where ``add_message``, one message at a time, puts them."""
        first = {cid: entries[1] for cid, entries in self._chunk_index.items()}
        self._chunk_index = dict(sorted(self._chunk_index.items(), key=lambda item: item[1][1]))
        items = list(self._counts.items())
        new = sorted(items[self._counted:], key=lambda item: first[item[0]])
        self._counts = dict(items[:self._counted] + new)

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        self._n_metadata += 1
        offset, length = self._write_outside_chunks(Metadata(name=name, metadata=data))
        self._metadata_indexes.append(MetadataIndex(offset=offset, length=length, name=name))

    def add_attachment(self, create_time: int, log_time: int, name: str, media_type: str,
                       data: bytes) -> None:
        self._n_attachments += 1
        offset, length = self._write_outside_chunks(Attachment(
            create_time=create_time, log_time=log_time, name=name, media_type=media_type,
            data=data))
        self._attachment_indexes.append(AttachmentIndex(
            offset=offset, length=length, create_time=create_time, log_time=log_time,
            data_size=len(data), name=name, media_type=media_type))

    def _finalize_chunk(self) -> None:
        if self._chunk_messages == 0:
            return
        self._merge_bulk_index()
        if self._n_chunks == 0:  # the file's time span, for the summary's statistics
            self._start_time, self._end_time = self._chunk_start, self._chunk_end
        else:
            self._start_time = min(self._start_time, self._chunk_start)
            self._end_time = max(self._end_time, self._chunk_end)
        self._n_chunks += 1
        data = bytes(self._chunk)
        compressed = self._zstd.compress(data)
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
        self._write_message_indexes(index)
        self._chunk_indexes.append(index)
        self._chunk = bytearray()
        self._chunk_index = {}
        self._counted = len(self._counts)
        self._chunk_messages = 0
        self._chunk_start = self._chunk_end = 0

    def _write_message_indexes(self, index: ChunkIndex) -> None:
        """One MessageIndex record per channel of the chunk just written; fills ``index``."""
        index_start = self._stream.tell()
        for channel_id, entries in self._chunk_index.items():
            index.message_index_offsets[channel_id] = index_start + self._rb.count
            n = len(entries)
            self._rb.write(struct.pack(f"<BQHI{n}Q", _OP_MESSAGE_INDEX, 6 + 8 * n, channel_id,
                                       8 * n, *entries))
        index.message_index_length = self._rb.count
        self._flush_records()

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
        for opcode, records in self._summary_groups():
            start = summary.count
            for record in records:  # a schema or channel record is its bytes
                summary.write(record) if isinstance(record, bytes) else record.write(summary)
            offsets.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + start,
                                         group_length=summary.count - start))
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

    def _summary_groups(self) -> list[tuple[Opcode, list]]:
        """The summary section's record groups, in ``mcap.Writer``'s order."""
        stats = Statistics(attachment_count=self._n_attachments, channel_count=len(self._channels),
                           channel_message_counts=self._counts, chunk_count=self._n_chunks,
                           message_count=self._n_messages, metadata_count=self._n_metadata,
                           message_start_time=self._start_time,
                           message_end_time=self._end_time, schema_count=len(self._schemas))
        return [(Opcode.SCHEMA, list(self._schemas.values())),
                (Opcode.CHANNEL, list(self._channels.values())),
                (Opcode.STATISTICS, [stats]),
                (Opcode.CHUNK_INDEX, self._chunk_indexes),
                (Opcode.ATTACHMENT_INDEX, self._attachment_indexes),
                (Opcode.METADATA_INDEX, self._metadata_indexes)]


@functools.lru_cache(maxsize=64)
def _schema_record(schema_id: int, data: bytes, encoding: str, name: str) -> bytes:
    """The serialized Schema record, as ``mcap`` writes it (once per process: a run repeated in
    one process registers the same schemas)."""
    rb = RecordBuilder()
    Schema(id=schema_id, data=data, encoding=encoding, name=name).write(rb)
    return rb.end()


@functools.lru_cache(maxsize=1024)
def _channel_record(channel_id: int, topic: str, encoding: str, schema_id: int, metadata: tuple) -> bytes:
    """The serialized Channel record (``metadata`` its items), as ``mcap`` writes it (once per process)."""
    rb = RecordBuilder()
    Channel(id=channel_id, topic=topic, message_encoding=encoding, schema_id=schema_id,
            metadata=dict(metadata)).write(rb)
    return rb.end()


def finish(writer: FastWriter, stream: WriteThrough, end: dict | None = None,
           rename: tuple | None = None, before=None) -> None:
    """Finish the file and close it, even if finishing fails (the recorder's finalizer).

    ``end``: a metadata record ``(name, {key: str})`` written last (how the run ended);
    ``rename``: ``(partial, final)``: the finished file is moved to its final name; ``before()``
    writes what is still pending (the recorder's block of instants).
    """
    try:
        if before is not None:
            before()
        if end is not None:
            writer.add_metadata(end[0], {str(k): f"{v:.9g}" if isinstance(v, float) else str(v)
                                        for k, v in end[1].items()})
        writer.finish()
    finally:
        stream.close()
    if rename is not None:
        import os
        os.replace(*rename)
