"""The :class:`Recorder`: streams a run to an MCAP file while it runs."""
from __future__ import annotations

import os
import time
import weakref
from contextlib import contextmanager
from os import PathLike
from pathlib import Path

import numpy as np
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate

from usv_mj.recording import blocks
from usv_mj.recording.channels import (FULL_STATE, FULL_STATE_DOC, STATE6_SCHEMA_NAME, STATE_SCHEMA_NAME, Channels,
                                       StateLayout, event_payload, event_schema, split_full_state)
from usv_mj.recording.mcap_writer import FastWriter, WriteThrough, finish
from usv_mj.recording.pending import Pending, off_writer_thread
from usv_mj.recording.poses import PoseEncoder
from usv_mj.recording.provenance import METADATA_NAME, default_metadata, version
from usv_mj.recording.scene_update import scene_update

# Longest wall-clock time a message may sit in the in-memory chunk: bounds what SIGKILL loses.
FLUSH_INTERVAL_S = 0.5
# Significant digits of the JSON state: 1e-12 relative, far below anything a state means, and
# ~3x cheaper to format than repr(float). Pass float_digits=17 for a bit-exact round trip.
FLOAT_DIGITS = 12
_CHUNK_SIZE = 128 * 1024  # uncompressed bytes; what a killed run loses is bounded by FLUSH_INTERVAL_S
_BLOCK_MESSAGES = 4096  # messages per encoded block (states, poses, transforms), at most 256 instants


END_NAME = "usv-mj.end"


@contextmanager
def _signals_held():
    """Hold SIGINT and SIGTERM (delivered afterwards) in the main thread."""
    import signal
    import threading
    held = {signal.SIGINT, signal.SIGTERM}
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, held)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def _ns(t: float) -> int:
    return int(round(t * 1e9))


class _Slot:
    """The recorder's :class:`~usv_mj.recording.pending.Pending` once the state layout is known
    (held apart from the recorder so that its finalizer can write the pending instants)."""

    def __init__(self):
        self.pending: Pending | None = None

    def settle(self) -> None:
        if self.pending is not None:
            self.pending.settle()

    def close(self) -> None:
        if self.pending is not None:
            self.pending.close()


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
        bulk: encode the state, pose and transform messages a block of instants at a time in
            compiled code (:mod:`usv_mj.recording.blocks`); ``False``: one instant at a time in
            Python, the reference the bulk path is tested against (same messages, byte for byte).
        background: encode and write the blocks on a writer thread (:mod:`usv_mj.recording.pending`).
        partial: write to the visible name ``<path>.partial`` (a new file: ``O_EXCL |
            O_NOFOLLOW``) and rename it to ``path`` once finished, so ``path`` is always a
            complete log; a killed run leaves a readable, recoverable ``.partial``.

    The file is also finished if the recorder is garbage-collected or the interpreter exits.
    The last metadata record, ``usv-mj.end``, says how the run ended (:meth:`set_end`;
    ``status = interrupted`` unless told otherwise); SIGINT and SIGTERM are held off while
    the file is finished, so a second signal cannot leave it without its footer.
    """

    def __init__(self, path: str | PathLike, *, vessels: list[str], scenario_text: str = "",
                 scenario_name: str = "scenario.toml", metadata: dict[str, str] | None = None,
                 chunk_size: int = _CHUNK_SIZE, float_digits: int = FLOAT_DIGITS,
                 partial: bool = False, bulk: bool = True, background: bool = True):
        if not vessels:
            raise ValueError("Recorder needs at least one vessel, got vessels=[]")
        if len(set(vessels)) != len(vessels):
            raise ValueError(f"vessel names must be unique, got {vessels!r}")
        self.vessels = list(vessels)
        self._n = len(self.vessels)
        self._float_fmt = f"%.{int(float_digits)}g"
        final = Path(path)
        self.path = final.with_name(final.name + ".partial") if partial else final
        self._stream = WriteThrough(self.path, exclusive=partial)
        self._writer = FastWriter(self._stream, chunk_size=chunk_size)
        self.last_time: float | None = None
        self._end = {"status": "interrupted"}
        self._bulk, self._background = bulk, background
        self._pending = _Slot()  # the instants not yet written
        self._finalizer = weakref.finalize(self, off_writer_thread, finish, self._writer, self._stream,
                                           (END_NAME, self._end), (self.path, final) if partial else None,
                                           self._pending.close)
        self.final_path = final
        try:
            self._start(metadata, scenario_text, scenario_name)
        except BaseException:  # e.g. ENOSPC: no half-written header left behind, no finalizer
            self._finalizer.detach()
            self._stream.close()
            if partial:
                os.unlink(self.path)
            raise
        self._channels = Channels(self._writer)
        self._state: StateLayout | None = None
        self._full = None  # 6-DOF rows (bool (n,)) of a fleet that logs eta6/nu6
        self._state_channels: list[int] = []
        self._pose_channels = [self._channels.proto(f"/{v}/pose", PoseInFrame)
                               for v in self.vessels]
        self._tf_channel = self._channels.proto("/tf", FrameTransforms)
        self._poses = PoseEncoder(self.vessels)
        self._last_flush = time.monotonic()

    def _start(self, metadata, scenario_text: str, scenario_name: str) -> None:
        self._writer.start(profile="", library=f"usv-mj/{version('usv-mj')}")
        meta = default_metadata(self.vessels)
        meta.update({str(k): str(v) for k, v in (metadata or {}).items()})
        self._writer.add_metadata(METADATA_NAME, meta)
        if scenario_text:
            self._writer.add_attachment(create_time=time.time_ns(), log_time=0,
                                        name=scenario_name, media_type="application/toml",
                                        data=scenario_text.encode())

    def _register_state(self, state: dict[str, np.ndarray]) -> StateLayout:
        if FULL_STATE[0] in state:
            return self._register_full_state(state)
        layout = StateLayout(state, self._n, self._float_fmt)
        self._state_channels = self._channels.json([f"/{v}/state" for v in self.vessels],
                                                   STATE_SCHEMA_NAME, layout.schema())
        self._state = layout
        if self._bulk and blocks.usable(layout):
            self._start_blocks(layout)
        return layout

    def _start_blocks(self, layout: StateLayout, messages: list | None = None) -> None:
        """The bulk encoder's blocks of records of ``layout`` (``messages``: see ``StateBlocks``)."""
        capacity = max(4, min(256, _BLOCK_MESSAGES // (2 * self._n + 1)))
        channels = [*self._state_channels, *self._pose_channels, self._tf_channel]
        self._pending.pending = Pending(
            self._writer, lambda: blocks.StateBlocks(layout, self.vessels, channels, capacity, messages, self._full),
            background=self._background)

    def _register_full_state(self, state: dict[str, np.ndarray]) -> StateLayout:
        """A fleet with 6-DOF vessels (``eta6``, ``nu6`` finite in their rows at the first write):
        their messages carry eta, nu as 6-vectors (schema ``usv_mj.VesselState6``), the others' the
        planar fields; one channel per vessel either way."""
        self._full = np.isfinite(np.asarray(state[FULL_STATE[0]], dtype=float)).all(1)
        planar, full = split_full_state(state, self._full)
        self._state = StateLayout(planar, self._n, self._float_fmt)
        self._full_layout = StateLayout(full, int(self._full.sum()), self._float_fmt)
        channels = {}
        for rows, layout, name in ((~self._full, self._state, STATE_SCHEMA_NAME),
                                   (self._full, self._full_layout, STATE6_SCHEMA_NAME)):
            topics = [f"/{v}/state" for v, r in zip(self.vessels, rows) if r]
            if topics:
                schema = layout.schema(FULL_STATE_DOC if layout is self._full_layout else None)
                channels.update(zip(topics, self._channels.json(topics, name, schema)))
        self._state_channels = [channels[f"/{v}/state"] for v in self.vessels]
        if self._bulk and blocks.usable(self._state, self._full_layout):
            record = StateLayout(state, self._n, self._float_fmt)
            self._start_blocks(record, blocks.full_rows(record, self._state, self._full_layout, self._full))
        return self._state

    def _full_rows(self, state) -> tuple[list, dict]:
        """The rows of every vessel (6-DOF ones from the full layout) and the full fields."""
        planar, full = split_full_state(state, self._full)
        rows, full_rows = self._state.rows(planar), iter(self._full_layout.rows(full))
        return [next(full_rows) if f else row for row, f in zip(rows, self._full)], full

    def write_state(self, t: float, state: dict[str, np.ndarray]) -> None:
        """Log the fleet's state at time ``t`` [s].

        Args:
            t: simulation time [s].
            state: field name -> array ``(n_vessels, k)`` (or ``(n_vessels,)``); must hold
                ``"eta"`` ``(n, 3)`` = ``[x, y, psi]`` (m, m, rad). The fields and widths of the
                first call fix the schema.

        Writes ``/<vessel>/state`` (JSON), ``/tf`` and ``/<vessel>/pose``. The instant is copied
        (the caller may reuse its arrays); its messages are encoded and written with its block,
        on the writer thread (see the module :mod:`usv_mj.recording.pending`).
        """
        layout = self._state or self._register_state(state)
        t = float(t)
        ns = _ns(t)
        pending = self._pending.pending
        if pending is not None:
            pending.add(t, ns, state)
            self.last_time = self._end["last_logged_time"] = t
        else:
            self._write_one(layout, t, ns, state)
        self._maybe_flush(pending)

    def write_block(self, t, fields: dict[str, np.ndarray]) -> None:
        """:meth:`write_state` at each instant of ``t`` (m,), with ``fields`` (m, n, k): the same
        messages; on the bulk path the instants are copied into the writer's blocks at once."""
        pending, start = self._pending.pending, 0
        if self._state is None or pending is None:  # the first instant fixes the schema (and the path)
            self.write_state(float(t[0]), {k: v[0] for k, v in fields.items()})
            pending, start = self._pending.pending, 1
        if pending is None:
            for r in range(start, len(t)):
                self.write_state(float(t[r]), {k: v[r] for k, v in fields.items()})
            return
        if start < len(t):
            t = np.asarray(t, dtype=float)
            pending.add_block(t[start:], np.rint(t[start:] * 1e9).astype(np.int64), {k: v[start:] for k, v in fields.items()})
            self.last_time = self._end["last_logged_time"] = float(t[-1])
            self._maybe_flush(pending)
        pending.offer()  # a block of instants: the caller is about to compute the next one

    def _maybe_flush(self, pending) -> None:
        now = time.monotonic()
        if now - self._last_flush > FLUSH_INTERVAL_S:
            self._last_flush = now
            if pending is not None:  # on the writer thread, if any: the caller does not wait
                pending.hand_over(flush=True)
            else:
                self._writer.flush()

    def _write_one(self, layout: StateLayout, t: float, ns: int, state: dict[str, np.ndarray]) -> None:
        """One instant's messages, encoded in Python (the reference of the bulk encoder)."""
        full = self._full if FULL_STATE[0] in state else None
        rows, eta6 = (layout.rows(state), None) if full is None else self._full_rows(state)
        self.last_time = self._end["last_logged_time"] = t
        add = self._writer.add_message
        if full is None:
            for channel, row in zip(self._state_channels, rows):
                add(channel, ns, layout.message(t, row), ns)
        else:
            for channel, row, f in zip(self._state_channels, rows, full):
                add(channel, ns, (self._full_layout if f else layout).message(t, row), ns)
            eta6 = np.where(full[:, None], np.asarray(state[FULL_STATE[0]], dtype=float), np.nan)
        eta = np.asarray(state["eta"], dtype=float).reshape(self._n, 3)
        poses, tf = self._poses.encode(ns, eta, eta6)
        for channel, pose in zip(self._pose_channels, poses):
            add(channel, ns, pose, ns)
        add(self._tf_channel, ns, tf, ns)

    def write_scene(self, t: float, *, hulls: dict[str, tuple[float, float, float]],
                    references: dict[str, np.ndarray] | None = None,
                    obstacles: list[dict] | None = None) -> None:
        """Log the 3-D scene on ``/scene`` (``foxglove.SceneUpdate``); call once, or on change.

        Args:
            hulls: vessel -> ``(length, beam, height)`` [m]: a box in the vessel's frame, keel
                at z = 0. The caller takes them from the vessel definition.
            references: name -> array ``(T, 2)`` of world ``x, y`` [m], drawn as a line strip.
            obstacles: the scenario's obstacle dicts (as ``usv_mj.scene`` builds them):
                ``"kind"``, ``"pos"`` ``[x, y]`` [m], centred at z = 0; ``"cylinder"``:
                ``"radius"``, ``"height"``; ``"sphere"``: ``"radius"``; ``"box"``: ``"size"`` =
                half extents ``[hx, hy]``, ``"height"``; optional ``"yaw_deg"`` (or ``"yaw"``
                [rad]). A missing height defaults to 0.5 m, the scenario's default.
        """
        ns = _ns(float(t))
        self._pending.settle()  # messages stay in the order they were given
        data = scene_update(ns, hulls=hulls, references=references, obstacles=obstacles)
        if "/scene" not in self._channels:
            self._channels.proto("/scene", SceneUpdate)
        self._writer.add_message(self._channels["/scene"], ns, data, ns)

    def write_event(self, t: float, channel: str, payload: dict) -> None:
        """Log ``payload`` as one JSON message on ``channel`` (e.g. ``"/events/contact"``).

        numpy arrays and scalars in ``payload`` are converted; ``"t"`` is added if absent.
        """
        if not channel.startswith("/"):
            raise ValueError(f"channel must start with '/', got {channel!r}")
        self._pending.settle()  # first: the writer thread may be appending to the chunk
        if channel not in self._channels:
            self._channels.json([channel], *event_schema(channel))
        ns = _ns(float(t))
        self._writer.add_message(self._channels[channel], ns, event_payload(t, payload), ns)

    def write_json(self, t: float, topic: str, data: bytes, schema_name: str, schema: bytes) -> None:
        """Log ``data`` (JSON) on ``topic``, registered with its own JSON schema on first use
        (e.g. ``/sea/components``, :mod:`usv_mj.recording.sea`)."""
        self._pending.settle()
        if topic not in self._channels:
            self._channels.json([topic], schema_name, schema)
        ns = _ns(float(t))
        self._writer.add_message(self._channels[topic], ns, data, ns)

    def write_scene_update(self, t: float, topic: str, data: bytes) -> None:
        """Log a serialised ``foxglove.SceneUpdate`` on ``topic`` (e.g. ``/sea/surface``)."""
        self._pending.settle()
        if topic not in self._channels:
            self._channels.proto(topic, SceneUpdate)
        ns = _ns(float(t))
        self._writer.add_message(self._channels[topic], ns, data, ns)

    def write_scene_update_later(self, t: float, topic: str, make) -> None:
        """Log on ``topic`` the ``SceneUpdate`` bytes ``make()`` returns, where
        :meth:`write_scene_update` would (after the states logged so far); ``make`` is called when
        those states are encoded, on the writer thread if there is one: the caller does not wait."""
        pending = self._pending.pending
        if pending is None:
            self.write_scene_update(t, topic, make())
            return
        if topic not in self._channels:
            self._pending.settle()
            self._channels.proto(topic, SceneUpdate)
        pending.later(self._channels[topic], _ns(float(t)), make)

    def flush(self) -> None:
        """Encode the pending instants, cut the open chunk and hand it to the OS (done by itself
        every 0.5 s of wall time)."""
        self._pending.settle()
        self._writer.flush()
        self._last_flush = time.monotonic()

    def set_end(self, status: str, **details) -> None:
        """How the run ended, for the ``usv-mj.end`` metadata record: ``completed``,
        ``interrupted``, ``diverged`` or ``failed``, with e.g. ``time``, ``vessel``, ``reason``."""
        last = self._end.get("last_logged_time")
        self._end.clear()
        self._end.update(status=status, **{k: v for k, v in details.items() if v is not None})
        if last is not None:
            self._end["last_logged_time"] = last

    def close(self) -> None:
        """Write the end record, summary and footer and close the file (renaming a ``partial``
        file into place); idempotent; SIGINT/SIGTERM wait until it is done."""
        if not self._finalizer.alive:
            return
        with _signals_held():
            self._finalizer()

    @property
    def closed(self) -> bool:
        return not self._finalizer.alive

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
