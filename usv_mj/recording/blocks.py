"""The recorder's block of log instants: states copied into one preallocated array, then every
state, pose and transform message of the block encoded at once (usv_mj.recording.bulk).
"""
from __future__ import annotations

import copy
import re
import struct

import numpy as np

from usv_mj.recording import bulk
from usv_mj.recording.channels import FULL_STATE, StateLayout
from usv_mj.recording.poses import POSE_BYTES, POSE_DOUBLE_OFFSETS, POSE_IN_WORLD, frame_fields, pose_doubles

_MESSAGE = struct.Struct("<BQHIQQ")  # as usv_mj.recording.mcap_writer writes a Message record
_MAX_NUMBER_BYTES = 32  # "%.17g" of a double: at most 24 characters
_MAX_STAMP_BYTES = 19


def _bytes(data) -> np.ndarray:
    return np.frombuffer(bytes(data), np.uint8).copy()


def fast_precision(float_format: str) -> int | None:
    """P of ``"%.<P>g"`` if the bulk encoder writes that format (1 <= P <= 15), else None."""
    match = re.fullmatch(r"%\.(\d+)g", float_format)
    return int(match.group(1)) if match and 1 <= int(match.group(1)) <= 15 else None


def usable(layout: StateLayout, full_layout: StateLayout | None = None) -> bool:
    """True if the bulk encoder writes this layout's messages (else the per-record path does);
    ``full_layout``: the 6-DOF rows' layout of a fleet with 6-DOF vessels (``layout`` the planar one)."""
    return all(fast_precision(lay.float_format) is not None and not lay.always_reference()
               and dict(lay.fields).get("eta") == k for lay, k in ((layout, 3), (full_layout, 6)) if lay)


def full_rows(record: StateLayout, planar: StateLayout, full_layout: StateLayout, full: np.ndarray) -> list:
    """Each vessel's ``(message layout, columns of its record row)`` of a fleet with 6-DOF vessels
    (``full`` its rows): as :func:`usv_mj.recording.channels.split_full_state` splits a record
    (``record`` its layout), a 6-DOF row's ``eta``, ``nu`` are the record's ``eta6``, ``nu6``."""
    offsets = dict(zip(record.keys, np.cumsum([0] + [k for _, k in record.fields]).tolist()))
    rename = dict(zip(("eta", "nu"), FULL_STATE))

    def cols(layout, names):
        return np.concatenate([np.arange(k) + offsets[names.get(name, name)] for name, k in layout.fields])
    rows = (cols(planar, {}), cols(full_layout, rename))
    return [(full_layout, rows[1]) if f else (planar, rows[0]) for f in full]


def _state_parts(messages: list) -> tuple:
    """``(lit, lit_off, cols, widths)`` of :func:`usv_mj.recording.bulk.encode_block` for the rows'
    ``(layout, cols)``, padded to the widest row."""
    buffers, base, size = [], {}, 0
    for layout, _ in messages:
        if id(layout) not in base:
            pieces = [piece.encode() for piece in layout.literals()]
            base[id(layout)] = (size, np.concatenate([[0], np.cumsum([len(p) for p in pieces])]))
            buffers.append(b"".join(pieces))
            size += len(buffers[-1])
    widest = max(len(c) for _, c in messages)
    lit_off = np.zeros((len(messages), widest + 3), np.int64)
    cols = np.zeros((len(messages), widest), np.int64)
    for i, (layout, c) in enumerate(messages):
        start, off = base[id(layout)]
        lit_off[i, :off.size], cols[i, :c.size] = start + off, c
    widths = np.array([c.size for _, c in messages], np.int64)
    return _bytes(b"".join(buffers)), lit_off, cols, widths


class StateBlocks:
    """Up to ``capacity`` log instants of an ``n``-vessel fleet, encoded as one run of MCAP records.

    Args:
        layout: the records' layout (see :func:`usable`).
        vessels: vessel names, in row order.
        channels: the ``/<vessel>/state`` ids, the ``/<vessel>/pose`` ids, the ``/tf`` id.
        capacity: instants per block.
        messages: each vessel's ``(message layout, columns of its record row)`` (:func:`full_rows`,
            a fleet with 6-DOF vessels); default every row's whole record in ``layout``.
        full: the 6-DOF rows, whose poses take z and roll, pitch from the record's ``eta6``.
    """

    def __init__(self, layout: StateLayout, vessels: list[str], channels: list[int], capacity: int,
                 messages: list | None = None, full: np.ndarray | None = None):
        n, width = layout.n, layout.width
        self.layout, self.capacity, self.n = layout, capacity, n
        self.values = np.empty((capacity, n, width))
        self.ns = np.empty(capacity, np.int64)
        self.t: list[float] = []
        self._precision = fast_precision(layout.float_format)
        self._messages = messages or [(layout, np.arange(width))] * n
        self._state_layout = _state_parts(self._messages)
        frames = [frame_fields(v) for v in vessels]
        self._pose_parts = (_bytes(POSE_IN_WORLD), _bytes(POSE_BYTES), np.array(POSE_DOUBLE_OFFSETS, np.int64),
                            _bytes(b"".join(frames)),
                            np.concatenate([[0], np.cumsum([len(f) for f in frames])]).astype(np.int64))
        self._channels = np.array(channels, np.int64)
        self._channel_rows = np.tile(self._channels, capacity)  # every instant's channels (read only, shared)
        column = dict(zip(layout.keys, np.cumsum([0] + [k for _, k in layout.fields]).tolist()))
        self._eta, self._eta6 = column["eta"], column.get(FULL_STATE[0])
        self._full = None if full is None or not np.any(full) else np.asarray(full, dtype=bool)
        h, (_, lit_off, _, widths) = bulk.MESSAGE_HEADER, self._state_layout
        per_instant = (int(np.sum(h + lit_off[np.arange(n), widths + 2] - lit_off[:, 0]
                                  + _MAX_NUMBER_BYTES * (widths + 1)))
                       + n * (h + _MAX_STAMP_BYTES + len(POSE_IN_WORLD) + len(POSE_BYTES))
                       + h + sum(3 + _MAX_STAMP_BYTES + len(f) + len(POSE_BYTES) for f in frames))
        self._out = np.empty(int(per_instant) * capacity, np.uint8)
        self._later: list[tuple] = []  # (instant it precedes, channel, ns, make)

    def __len__(self) -> int:
        return len(self.t) + len(self._later)

    def spare(self) -> StateBlocks:
        """An empty block like this one: the encoding's parts shared (read only), its own buffers."""
        other = copy.copy(self)
        other.values, other.ns, other._out = np.empty_like(self.values), np.empty_like(self.ns), np.empty_like(self._out)
        other.t, other._later = [], []
        return other

    def clear(self) -> None:
        self.t, self._later = [], []

    def later(self, channel: int, ns: int, make) -> None:
        """A message after the instants so far, its payload ``make()`` computed by :meth:`encode`."""
        self._later.append((len(self.t), channel, ns, make))

    def add(self, t: float, ns: int, state: dict[str, np.ndarray]) -> bool:
        """Copy one instant in; True when the block is full."""
        m = len(self.t)
        self.layout.into(state, self.values[m])
        self.ns[m] = ns
        self.t.append(float(t))
        return m + 1 == self.capacity

    def add_block(self, t, ns, fields: dict[str, np.ndarray], start: int) -> tuple[int, bool]:
        """Copy instants ``start`` .. of ``t``, ``ns`` (m,), ``fields`` (m, n, k) in, as many as fit;
        return (the next instant to copy, whether the block is full)."""
        m = len(self.t)
        stop = min(len(t), start + self.capacity - m)
        out = self.values[m:m + stop - start]
        try:
            if tuple(fields) != self.layout.keys:
                raise ValueError("keys")
            np.concatenate([v[start:stop] for v in fields.values()], axis=2, out=out)
        except (ValueError, TypeError, np.exceptions.AxisError):  # as add() would: one instant at a time
            for r in range(start, stop):
                self.layout.into({k: v[r] for k, v in fields.items()}, out[r - start])
        self.ns[m:m + stop - start] = ns[start:stop]
        self.t.extend(np.asarray(t[start:stop], dtype=float).tolist())
        return stop, m + stop - start == self.capacity

    def encode(self) -> tuple[bytes, np.ndarray, np.ndarray, np.ndarray]:
        """The block's records (and empty the block): ``(data, starts, channels, log_times)``,
        ``starts`` (K + 1,) each record's offset in ``data`` and the end, in the reference's order."""
        m, n = len(self.t), self.n
        values, ns = self.values[:m], self.ns[:m]
        t_text = [repr(t) for t in self.t]
        t_off = np.concatenate([[0], np.cumsum([len(s) for s in t_text])]).astype(np.int64)
        per = 2 * n + 1
        starts = np.empty(m * per + 1, np.int64)
        flags = np.zeros((m, n), np.bool_)
        eta6 = None if self._full is None else values[:, :, self._eta6:self._eta6 + 6]
        doubles = pose_doubles(values[:, :, self._eta:self._eta + 3], eta6, self._full)
        end = bulk.encode_block(values, ns, _bytes("".join(t_text).encode()), t_off, self._state_layout,
                                self._precision, bulk.POW10, self._channels, doubles, self._pose_parts,
                                self._out, starts, flags)
        data = self._out[:end].tobytes()
        if flags.any():
            data, starts = self._splice(data, starts, flags, per)
        channels = self._channel_rows[:m * per]
        times = np.repeat(ns, per)
        if self._later:
            data, starts, channels, times = self._insert_later(data, starts, channels, times, per)
        self.t = []
        return data, starts, channels, times

    def _insert_later(self, data: bytes, starts: np.ndarray, channels: np.ndarray, times: np.ndarray, per: int):
        """The :meth:`later` messages, each before the records of the instant it precedes."""
        later, self._later = self._later, []
        at = [r * per for r, *_ in later]
        records = []
        for _, channel, ns, make in later:
            payload = make()
            records.append(_MESSAGE.pack(0x05, 22 + len(payload), channel, 0, ns, ns) + payload)
        cuts = starts[at].tolist()
        pieces = [data[a:b] for a, b in zip([0, *cuts], [*cuts, len(data)])]
        data = b"".join(p for pair in zip(pieces, records) for p in pair) + pieces[-1]
        sizes = np.insert(np.diff(starts), at, [len(r) for r in records])
        return (data, np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64),
                np.insert(channels, at, [c for _, c, _, _ in later]), np.insert(times, at, [t for _, _, t, _ in later]))

    def _splice(self, data: bytes, starts: np.ndarray, flags: np.ndarray, per: int):
        """Insert the flagged state messages, encoded by the reference (``null`` for non-finite)."""
        pieces, sizes, prev = [], np.diff(starts), 0
        for r, i in zip(*np.nonzero(flags)):
            k = r * per + i
            layout, cols = self._messages[i]
            payload = layout.message(self.t[r], self.values[r, i, cols].tolist())
            record = _MESSAGE.pack(0x05, 22 + len(payload), int(self._channels[i]), 0, int(self.ns[r]),
                                   int(self.ns[r])) + payload
            pieces += (data[prev:starts[k]], record)
            prev = starts[k]
            sizes[k] = len(record)
        pieces.append(data[prev:])
        return b"".join(pieces), np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
