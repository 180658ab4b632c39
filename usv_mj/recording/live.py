"""A run served live over the Foxglove WebSocket protocol (``foxglove-sdk``), as it simulates.

:class:`LivePublisher` has the recorder's writing methods (``write_state``, ``write_scene``,
``write_event``), so :meth:`usv_mj.sim.Simulation.run` takes it as its ``recorder``; it
publishes the same channels as a log, with the same encodings, schemas and bytes
(``/<vessel>/state`` JSON, ``/<vessel>/pose`` and ``/tf`` protobuf, ``/scene``, ``/events/...``),
stamped with the simulation time. The server listens on 127.0.0.1 only. Connect Foxglove to
``ws://127.0.0.1:PORT``.
"""
from __future__ import annotations

import numpy as np
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from mcap_protobuf.schema import build_file_descriptor_set

from usv_mj.recording.channels import STATE_SCHEMA_NAME, StateLayout, event_payload, event_schema
from usv_mj.recording.poses import PoseEncoder
from usv_mj.recording.scene_update import scene_update

HOST = "127.0.0.1"
DEFAULT_PORT = 8765
_FLOAT_FORMAT = "%.17g"  # as the log's default: round-trips a float64


def _ns(t: float) -> int:
    return round(float(t) * 1e9)


class LivePublisher:
    """A Foxglove WebSocket server on 127.0.0.1 and the log's channels on it.

    Args:
        vessels: the fleet's names (topics ``/<vessel>/...``).
        port: TCP port; 0 picks a free one (read it back from :attr:`port`).
    """

    def __init__(self, vessels: list[str], *, port: int = DEFAULT_PORT, name: str = "usv-mj"):
        import foxglove
        self._foxglove = foxglove
        self.vessels = list(vessels)
        self._context = foxglove.Context()
        self._server = foxglove.start_server(name=name, host=HOST, port=port, context=self._context)
        self._layout: StateLayout | None = None
        self._state: list = []
        self._poses = [self._proto(f"/{v}/pose", PoseInFrame) for v in self.vessels]
        self._tf = self._proto("/tf", FrameTransforms)
        self._encoder = PoseEncoder(self.vessels)
        self._scene = None
        self._events: dict[str, object] = {}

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
            self._layout = StateLayout(state, len(self.vessels), _FLOAT_FORMAT)
            schema = self._layout.schema()
            self._state = [self._channel(f"/{v}/state", "json", STATE_SCHEMA_NAME, "jsonschema", schema)
                           for v in self.vessels]
        ns = _ns(t)
        for channel, row in zip(self._state, self._layout.rows(state)):
            channel.log(self._layout.message(float(t), row), log_time=ns)
        eta = np.asarray(state["eta"], dtype=float).reshape(len(self.vessels), 3)
        poses, tf = self._encoder.encode(ns, eta)
        for channel, pose in zip(self._poses, poses):
            channel.log(pose, log_time=ns)
        self._tf.log(tf, log_time=ns)

    def write_scene(self, t: float, **scene) -> None:
        """Publish ``/scene`` (``hulls``, ``references``, ``obstacles``: as the recorder's)."""
        if self._scene is None:
            self._scene = self._proto("/scene", SceneUpdate)
        ns = _ns(t)
        self._scene.log(scene_update(ns, **scene), log_time=ns)

    def write_event(self, t: float, channel: str, payload: dict) -> None:
        """Publish ``payload`` as one JSON message on ``channel`` (e.g. ``"/events/contact"``)."""
        if channel not in self._events:
            schema_name, schema = event_schema(channel)
            self._events[channel] = self._channel(channel, "json", schema_name, "jsonschema", schema)
        self._events[channel].log(event_payload(t, payload), log_time=_ns(t))

    def close(self) -> None:
        self._server.stop()

    def __enter__(self) -> LivePublisher:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
