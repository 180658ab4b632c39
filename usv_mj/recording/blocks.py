"""The recorder's block of log instants: states copied into one preallocated array, then every
state, pose and transform message of the block encoded at once (usv_mj.recording.bulk).
"""
from __future__ import annotations

import re
import struct

import numpy as np

from usv_mj.recording import bulk
from usv_mj.recording.channels import StateLayout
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


def usable(layout: StateLayout) -> bool:
    """True if the bulk encoder writes this layout's messages (else the per-record path does)."""
    return (fast_precision(layout.float_format) is not None and not layout.always_reference()
            and dict(layout.fields).get("eta") == 3)


class StateBlocks:
    """Up to ``capacity`` log instants of an ``n``-vessel fleet, encoded as one run of MCAP records.

    Args:
        layout: the state messages' layout (see :func:`usable`).
        vessels: vessel names, in row order.
        channels: the ``/<vessel>/state`` ids, the ``/<vessel>/pose`` ids, the ``/tf`` id.
        capacity: instants per block.
    """

    def __init__(self, layout: StateLayout, vessels: list[str], channels: list[int], capacity: int):
        n, width = layout.n, layout.width
        self.layout, self.capacity, self.n = layout, capacity, n
        self.values = np.empty((capacity, n, width))
        self.ns = np.empty(capacity, np.int64)
        self.t: list[float] = []
        self._precision = fast_precision(layout.float_format)
        literals = [piece.encode() for piece in layout.literals()]
        lit_off = np.concatenate([[0], np.cumsum([len(p) for p in literals])]).astype(np.int64)
        self._state_layout = (_bytes(b"".join(literals)), np.tile(lit_off, (n, 1)),
                              np.tile(np.arange(width, dtype=np.int64), (n, 1)), np.full(n, width, np.int64))
        frames = [frame_fields(v) for v in vessels]
        self._pose_parts = (_bytes(POSE_IN_WORLD), _bytes(POSE_BYTES), np.array(POSE_DOUBLE_OFFSETS, np.int64),
                            _bytes(b"".join(frames)),
                            np.concatenate([[0], np.cumsum([len(f) for f in frames])]).astype(np.int64))
        self._channels = np.array(channels, np.int64)
        self._eta = sum(k for name, k in layout.fields[:layout.keys.index("eta")])
        h = bulk.MESSAGE_HEADER
        per_instant = (n * (h + int(lit_off[-1]) + _MAX_NUMBER_BYTES * (width + 1))
                       + n * (h + _MAX_STAMP_BYTES + len(POSE_IN_WORLD) + len(POSE_BYTES))
                       + h + sum(3 + _MAX_STAMP_BYTES + len(f) + len(POSE_BYTES) for f in frames))
        self._out = np.empty(int(per_instant) * capacity, np.uint8)

    def __len__(self) -> int:
        return len(self.t)

    def clear(self) -> None:
        self.t = []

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
        doubles = pose_doubles(values[:, :, self._eta:self._eta + 3])
        end = bulk.encode_block(values, ns, _bytes("".join(t_text).encode()), t_off, self._state_layout,
                                self._precision, bulk.POW10, self._channels, doubles, self._pose_parts,
                                self._out, starts, flags)
        data = self._out[:end].tobytes()
        if flags.any():
            data, starts = self._splice(data, starts, flags, per)
        channels = np.tile(self._channels, m)
        times = np.repeat(ns, per)
        self.t = []
        return data, starts, channels, times

    def _splice(self, data: bytes, starts: np.ndarray, flags: np.ndarray, per: int):
        """Insert the flagged state messages, encoded by the reference (``null`` for non-finite)."""
        pieces, sizes, prev = [], np.diff(starts), 0
        for r, i in zip(*np.nonzero(flags)):
            k = r * per + i
            payload = self.layout.message(self.t[r], self.values[r, i].tolist())
            record = _MESSAGE.pack(0x05, 22 + len(payload), int(self._channels[i]), 0, int(self.ns[r]),
                                   int(self.ns[r])) + payload
            pieces += (data[prev:starts[k]], record)
            prev = starts[k]
            sizes[k] = len(record)
        pieces.append(data[prev:])
        return b"".join(pieces), np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
