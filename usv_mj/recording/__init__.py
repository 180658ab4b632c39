"""MCAP recording of a run, streamed while it runs and readable after a crash.

One file holds everything needed to look at, analyse and reproduce a run:

- ``/<vessel>/state``: JSON (schema ``usv_mj.VesselState``), ``{"t": t, "eta": [x, y, psi], ...}``
  (a 6-DOF vessel: schema ``usv_mj.VesselState6``, eta = [x, y, z, phi, theta, psi] and nu = [u, v, w,
  p, q, r], world z up / body FLU; a record's ``eta6``, ``nu6`` fields: ``recording.channels.FULL_STATE``)
- ``/tf``: ``foxglove.FrameTransforms`` (protobuf), ``world`` -> each vessel frame
- ``/<vessel>/pose``: ``foxglove.PoseInFrame``, the vessel's pose in ``world``
- ``/scene``: ``foxglove.SceneUpdate``, hulls, reference lines, obstacles
- ``/events/...``: JSON, whatever :meth:`Recorder.write_event` is given
- ``/sea/components``, ``/sea/surface``: a run with waves, the sea's components (JSON, once) and
  its surface around the fleet (``foxglove.SceneUpdate``, 2 Hz) (:mod:`~usv_mj.recording.sea`)

plus a metadata record ``usv-mj`` (versions, seed, command line) and the scenario file as an
attachment. ``log_time`` and ``publish_time`` are the simulation time in nanoseconds.

Crash safety: the writer keeps the open chunk in memory, so chunks are small (``chunk_size``,
128 KiB) and are also cut every :data:`FLUSH_INTERVAL_S` of wall-clock time, and the file is
written through with no user-space buffer. A run killed with SIGKILL therefore loses at most
the last ~0.5 s (measured 0.09-0.46 s, ``tests/test_recording.py`` allows 1 s); :func:`read` and
:func:`recover` take every complete chunk of such a file.

Cost: :meth:`Recorder.write_state` copies the instant into a preallocated block
(:mod:`~usv_mj.recording.blocks`); a full block (or every :data:`FLUSH_INTERVAL_S`) is encoded at
once in compiled code (:mod:`~usv_mj.recording.bulk`: the JSON states, the pose and transform
protobufs and the MCAP message records, byte-identical to the per-record Python encoders, which
stay the reference, ``Recorder(bulk=False)``) and written by a writer thread
(:mod:`~usv_mj.recording.pending`). The MCAP writer writes the same bytes as ``mcap.Writer``
at a fifth of its per-message cost (``bench/bench_logging.py``, ``bench/profile_logging.py``).
``[simulation] state_rate`` thins the state, pose and transform channels of a large fleet's log.

Modules, in the order data flows:

- :mod:`~usv_mj.recording.recorder`: :class:`Recorder`, what a run calls
- :mod:`~usv_mj.recording.channels`: channels and schemas, the state message layout
- :mod:`~usv_mj.recording.poses`: the per-step pose and transform messages (protobuf by hand)
- :mod:`~usv_mj.recording.blocks`, :mod:`~usv_mj.recording.bulk`: a block of instants, encoded at once
- :mod:`~usv_mj.recording.pending`: the block being filled and the writer thread
- :mod:`~usv_mj.recording.scene_update`: the ``/scene`` message
- :mod:`~usv_mj.recording.sea`: the sea channels; the elevation field from logged components
- :mod:`~usv_mj.recording.provenance`: versions, commit and command line in the metadata
- :mod:`~usv_mj.recording.mcap_writer`: the MCAP file writer (chunks, indexes, summary)
- :mod:`~usv_mj.recording.reader`: :func:`read`, :func:`read_metadata`,
  :func:`read_attachment`, :func:`info`, tolerant of truncated files
- :mod:`~usv_mj.recording.recovery`: :func:`recover`, a truncated log made whole
- :mod:`~usv_mj.recording.files`: atomic, exclusive output files and the output folder's lock

Outputs: ``Recorder(..., partial=True)`` writes ``<path>.partial`` and renames it at close;
the last metadata record ``usv-mj.end`` says how the run ended (``completed``,
``interrupted``, ``diverged`` with time, vessel and reason). The reader refuses hostile files
with :class:`LogError`: a chunk that decompresses past ``MAX_CHUNK_BYTES``, a state message
nested too deeply, without a finite time, or not one array of numbers per field.
"""
import importlib

# The package's names, each from its module, imported on first use (PEP 562): ``usv-mj --help``
# and the light submodules (``recording.files``) do not pay for protobuf, mcap and numba.
_NAMES = {
    "STATE_SCHEMA_NAME": "channels", "METADATA_NAME": "provenance",
    "LogError": "reader", "info": "reader", "read": "reader", "read_attachment": "reader", "read_metadata": "reader",
    "END_NAME": "recorder", "FLUSH_INTERVAL_S": "recorder", "Recorder": "recorder",
    "recover": "recovery",
}

__all__ = ["Recorder", "read", "info", "recover", "read_attachment", "read_metadata",
           "METADATA_NAME", "STATE_SCHEMA_NAME", "FLUSH_INTERVAL_S", "END_NAME", "LogError"]


def __getattr__(name: str):
    module = _NAMES.get(name)
    if module is None:
        raise AttributeError(f"module 'usv_mj.recording' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"usv_mj.recording.{module}"), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted([*globals(), *_NAMES])
