"""A run served live over the Foxglove WebSocket protocol (``foxglove-sdk``), as it simulates.

:class:`LivePublisher` has the recorder's writing methods (``write_state``, ``write_scene``,
``write_event``), so :meth:`usv_mj.sim.Simulation.run` takes it as its ``recorder``; it
publishes the same channels as a log, with the same encodings, schemas and bytes
(``/<vessel>/state`` JSON, ``/<vessel>/pose`` and ``/tf`` protobuf, ``/scene``, ``/events/...``),
stamped with the simulation time; ``/scene`` is also sent again every :data:`SCENE_REPEAT_S` of
simulated time for clients that connect late. The server listens on 127.0.0.1 only. Connect Foxglove to
``ws://127.0.0.1:PORT``.

:class:`Tee` sends a run to a recorder and a publisher at once (``usv-mj run --live``);
:class:`Pacer` paces a run to the wall clock (``--realtime``, ``usv-mj view``).
"""
from __future__ import annotations

import time

import numpy as np
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from mcap_protobuf.schema import build_file_descriptor_set

from usv_mj.recording.channels import STATE_SCHEMA_NAME, StateLayout, event_payload, event_schema
from usv_mj.recording.poses import PoseEncoder
from usv_mj.recording.recorder import FLOAT_DIGITS
from usv_mj.recording.scene_update import scene_update

HOST = "127.0.0.1"
DEFAULT_PORT = 8765
# Messages buffered per client before the oldest data message is dropped (the SDK's default is
# 1024, ~4 s of a 3-vessel run at 50 Hz): a client stalled by a busy machine loses nothing of a
# run up to ~2 min; ~0.5 kB a state message, so at most ~30 MB a client.
BACKLOG = 1 << 16
_POLL_S = 0.01  # s between checks for a subscribed client
# The one difference from the log: /scene (logged once, at t = 0) is sent again every this many
# simulated seconds, same bytes, so that a client that connects late still sees the scene.
SCENE_REPEAT_S = 1.0


def _ns(t: float) -> int:
    return round(float(t) * 1e9)


class LivePublisher:
    """A Foxglove WebSocket server on 127.0.0.1 and the log's channels on it.

    Args:
        vessels: the fleet's names (topics ``/<vessel>/...``).
        port: TCP port; 0 picks a free one (read it back from :attr:`port`).
        float_digits: significant digits of the JSON state, as the log's
            (:data:`usv_mj.recording.recorder.FLOAT_DIGITS`): the same bytes as the log.
        wait_for_client: hold the run after its first log instant until a client has
            subscribed to a state channel, then send that instant (and ``/scene`` and whatever
            came before it) again; and hold :meth:`close` until no client is subscribed to any
            channel: a client sees the whole run, from t = 0 to the end.
        ready: called with the port once the first instant is done, so every channel it made
            exists (before the wait): a client that connects then is told of every channel when
            it connects (the SDK 0.30 server can refuse a subscription to a channel advertised
            while a client is connected, "attempted to subscribe to unknown channel", if it
            comes too soon). Only with ``wait_for_client``.
    """

    def __init__(self, vessels: list[str], *, port: int = DEFAULT_PORT, name: str = "usv-mj",
                 float_digits: int = FLOAT_DIGITS, wait_for_client: bool = False, ready=None):
        import foxglove
        self._foxglove = foxglove
        self.vessels = list(vessels)
        self._float_format = f"%.{int(float_digits)}g"
        self.wait_for_client, self._ready = wait_for_client, ready
        self._holding = wait_for_client  # the run's first instant is kept until a client subscribes
        self._context = foxglove.Context()
        self._server = foxglove.start_server(name=name, host=HOST, port=port, context=self._context,
                                             message_backlog_size=BACKLOG)
        self._layout: StateLayout | None = None
        self._state: list = []
        self._poses = [self._proto(f"/{v}/pose", PoseInFrame) for v in self.vessels]
        self._tf = self._proto("/tf", FrameTransforms)
        self._encoder = PoseEncoder(self.vessels)
        self._scene = None
        self._scene_message: tuple[int, bytes] | None = None  # (log time [ns], bytes) of the last /scene
        self._scene_sent = 0.0  # sim time [s] /scene was last sent
        self._events: dict[str, object] = {}
        self._early: list[tuple[object, bytes, int]] = []  # (channel, data, ns) logged before the wait

    @property
    def port(self) -> int:
        return self._server.port

    def _channel(self, topic: str, encoding: str, schema_name: str, schema_encoding: str, data: bytes):
        schema = self._foxglove.Schema(name=schema_name, encoding=schema_encoding, data=data)
        return self._foxglove.Channel(topic, schema=schema, message_encoding=encoding, context=self._context)

    def _proto(self, topic: str, cls):
        data = build_file_descriptor_set(cls).SerializeToString()
        return self._channel(topic, "protobuf", cls.DESCRIPTOR.full_name, "protobuf", data)

    def write_state(self, t: float, state: dict[str, np.ndarray]) -> None:
        """Publish the fleet's state at ``t`` [s] (see :meth:`usv_mj.recording.Recorder.write_state`)."""
        if self._layout is None:
            self._layout = StateLayout(state, len(self.vessels), self._float_format)
            schema = self._layout.schema()
            self._state = [self._channel(f"/{v}/state", "json", STATE_SCHEMA_NAME, "jsonschema", schema)
                           for v in self.vessels]
        elif self._holding:  # the first instant is done, its channels all exist: now the client
            self._release()
        ns = _ns(t)
        if self._scene_message is not None and t - self._scene_sent >= SCENE_REPEAT_S:
            self._log(self._scene, self._scene_message[1], ns)
            self._scene_sent = float(t)
        for channel, row in zip(self._state, self._layout.rows(state)):
            self._log(channel, self._layout.message(float(t), row), ns)
        eta = np.asarray(state["eta"], dtype=float).reshape(len(self.vessels), 3)
        poses, tf = self._encoder.encode(ns, eta)
        for channel, pose in zip(self._poses, poses):
            self._log(channel, pose, ns)
        self._log(self._tf, tf, ns)

    def _release(self) -> None:
        """``wait_for_client``: tell ``ready`` (every channel of the first instant exists: a client
        that connects now is told of them all at once), wait for a subscription to a state
        channel, then send again everything logged so far, as it was."""
        self._holding = False
        if self._ready is not None:
            self._ready(self.port)
        self._wait(lambda: any(c.has_sinks() for c in self._state))
        for channel, data, ns in self._early:
            channel.log(data, log_time=ns)
        self._early = []

    def write_scene(self, t: float, **scene) -> None:
        """Publish ``/scene`` (``hulls``, ``references``, ``obstacles``: as the recorder's)."""
        if self._scene is None:
            self._scene = self._proto("/scene", SceneUpdate)
        ns = _ns(t)
        self._scene_message = (ns, scene_update(ns, **scene))
        self._scene_sent = float(t)
        self._log(self._scene, self._scene_message[1], ns)

    def write_event(self, t: float, channel: str, payload: dict) -> None:
        """Publish ``payload`` as one JSON message on ``channel`` (e.g. ``"/events/contact"``)."""
        if channel not in self._events:
            schema_name, schema = event_schema(channel)
            self._events[channel] = self._channel(channel, "json", schema_name, "jsonschema", schema)
        self._log(self._events[channel], event_payload(t, payload), _ns(t))

    def write_json(self, t: float, topic: str, data: bytes, schema_name: str, schema: bytes) -> None:
        """Publish ``data`` (JSON) on ``topic`` with its own JSON schema (e.g. ``/sea/components``;
        the recorder's method of the same name)."""
        if topic not in self._events:
            self._events[topic] = self._channel(topic, "json", schema_name, "jsonschema", schema)
        self._log(self._events[topic], data, _ns(t))

    def write_scene_update(self, t: float, topic: str, data: bytes) -> None:
        """Publish a serialised ``foxglove.SceneUpdate`` on ``topic`` (e.g. ``/sea/surface``)."""
        if topic not in self._events:
            self._events[topic] = self._proto(topic, SceneUpdate)
        self._log(self._events[topic], data, _ns(t))

    def _log(self, channel, data: bytes, ns: int) -> None:
        """Log a message; while the run is held (``wait_for_client``), keep it instead, to send
        once a client has subscribed (``/scene``, ``/sea/components``, the first instant)."""
        if self._holding:  # no client can have subscribed yet: sent at the release
            self._early.append((channel, data, ns))
            return
        channel.log(data, log_time=ns)

    def _channels(self) -> list:
        return [*self._state, *self._poses, self._tf, *([self._scene] if self._scene else []),
                *self._events.values()]

    @staticmethod
    def _wait(done) -> None:
        while not done():
            time.sleep(_POLL_S)

    def close(self, *, linger: bool = True) -> None:
        """Stop the server; with ``wait_for_client`` and ``linger`` (not when the run failed or was
        interrupted), once no client is subscribed any more."""
        try:
            if linger and self._holding and self._layout is not None:  # a run of one instant
                self._release()
            if linger and self.wait_for_client and self._layout is not None:
                self._wait(lambda: not any(c.has_sinks() for c in self._channels()))
        finally:
            self._server.stop()

    def __enter__(self) -> LivePublisher:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close(linger=exc_type is None)


class Tee:
    """A recorder and a live publisher as one sink: every ``write_*`` goes to both (the publisher
    where it has the method); anything else (``set_end``, ``flush``, ...) is the recorder's."""

    def __init__(self, recorder, publisher):
        self._recorder, self._publisher = recorder, publisher

    def __getattr__(self, name):
        first = getattr(self._recorder, name)
        second = getattr(self._publisher, name, None) if name.startswith("write_") else None
        if second is None:
            return first

        def both(*args, **kwargs):
            first(*args, **kwargs)
            second(*args, **kwargs)
        return both

    def write_block(self, t, fields) -> None:
        """Many instants to both (one ``write_state`` each to a sink without ``write_block``)."""
        from usv_mj.fastloop_records import write_block
        write_block(self._recorder, t, fields)
        write_block(self._publisher, t, fields)


class Pacer:
    """A progress callback ``(t, duration)`` that sleeps so that simulated time ``t`` [s] keeps
    pace with the wall clock at ``speed`` simulated seconds per second.

    The clock starts at the first call; when the run falls more than ``max_lag`` [s] behind (a
    JIT compile, a busy machine) it is re-anchored: no catch-up burst.
    """

    def __init__(self, speed: float = 1.0, *, max_lag: float = 0.5, clock=time.perf_counter, sleep=time.sleep):
        if not speed > 0:
            raise ValueError(f"speed must be > 0, got {speed!r}")
        self.speed, self.max_lag = speed, max_lag
        self._clock, self._sleep = clock, sleep
        self._zero: float | None = None  # wall time of sim time 0

    def __call__(self, t: float, duration: float = 0.0) -> None:
        wall = t / self.speed
        if self._zero is None:
            self._zero = self._clock() - wall
        ahead = wall - (self._clock() - self._zero)
        if ahead > 0:
            self._sleep(ahead)
        elif ahead < -self.max_lag:
            self._zero -= ahead
