"""The per-step pose messages, protobuf encoded by hand: ``/<vessel>/pose`` and ``/tf``.

Filling ``foxglove.PoseInFrame`` / ``FrameTransforms`` message objects costs 3x more than
packing their bytes; tests decode these with the official foxglove classes.
Wire format: tag = field << 3 | wire type; length-delimited fields are wire type 2.
"""
from __future__ import annotations

import struct

import numpy as np

WORLD_FRAME = "world"
# Pose / FrameTransform tail: Vector3 (x, y, z doubles) then Quaternion (x, y, z, w doubles).
_POSE = struct.Struct("<2sBdBdBd2sBdBdBdBd")


def _varint(value: int) -> bytes:
    out = bytearray()
    while value > 0x7F:
        out.append((value & 0x7F) | 0x80)
        value >>= 7
    out.append(value)
    return bytes(out)


def field_bytes(number: int, payload: bytes) -> bytes:
    """A length-delimited protobuf field (wire type 2)."""
    return _varint(number << 3 | 2) + _varint(len(payload)) + payload


def _timestamp_field(ns: int) -> bytes:
    """Field 1 = google.protobuf.Timestamp{seconds, nanos}, as in PoseInFrame and FrameTransform."""
    sec, nsec = divmod(ns, 1_000_000_000)
    stamp = b"\x08" + _varint(sec) + b"\x10" + _varint(nsec)
    return b"\x0a" + bytes([len(stamp)]) + stamp


_POSE_IN_WORLD = field_bytes(2, WORLD_FRAME.encode()) + b"\x1a\x43"  # frame_id; pose, 67 bytes
# For the bulk encoder (usv_mj.recording.bulk): a Pose with zeros, where its 7 doubles go (x, y, z,
# qx, qy, qz, qw), the PoseInFrame bytes between time stamp and pose, each vessel's frame fields.
POSE_BYTES = _POSE.pack(b"\x0a\x1b", 0x09, 0.0, 0x11, 0.0, 0x19, 0.0, b"\x12\x24", 0x09, 0.0, 0x11, 0.0,
                        0x19, 0.0, 0x21, 0.0)
POSE_DOUBLE_OFFSETS = (3, 12, 21, 32, 41, 50, 59)
POSE_IN_WORLD = _POSE_IN_WORLD


def frame_fields(vessel: str) -> bytes:
    """A FrameTransform's parent (``world``) and child (the vessel) frame fields."""
    return field_bytes(2, WORLD_FRAME.encode()) + field_bytes(3, vessel.encode())


def pose_doubles(eta: np.ndarray, eta6: np.ndarray | None = None, full: np.ndarray | None = None) -> np.ndarray:
    """``eta`` (..., 3) = ``[x, y, psi]`` -> (..., 7) ``x, y, z, qx, qy, qz, qw`` (planar: z = 0, the
    rotation about z), exactly as :meth:`PoseEncoder.encode` computes them. ``eta6`` (..., 6) and
    ``full`` (the 6-DOF rows, the last axis of ``eta``'s leading ones): where a 6-DOF row's ``eta6`` is
    finite, its z and the rotation Rz(psi) Ry(theta) Rx(phi) of its angles (x, y stay ``eta``'s)."""
    out = np.zeros(eta.shape[:-1] + (7,))
    half = 0.5 * eta[..., 2]
    out[..., 0], out[..., 1] = eta[..., 0], eta[..., 1]
    out[..., 5], out[..., 6] = np.sin(half), np.cos(half)
    if eta6 is not None:
        six = np.asarray(full, dtype=bool) & np.isfinite(eta6).all(-1)
        if six.any():
            with np.errstate(invalid="ignore"):  # the other rows' NaN / inf: not used
                w, x, y, z = _quaternion(eta6[..., 3], eta6[..., 4], eta6[..., 5], scalar=False)
            for col, value in ((2, eta6[..., 2]), (3, x), (4, y), (5, z), (6, w)):
                out[..., col] = np.where(six, value, out[..., col])
    return out


class PoseEncoder:
    """The fleet's planar poses at one time as n ``PoseInFrame`` payloads and one
    ``FrameTransforms`` payload (``world`` -> each vessel frame)."""

    def __init__(self, vessels: list[str]):
        self._tf_frames = [frame_fields(v) for v in vessels]

    def encode(self, ns: int, eta: np.ndarray, eta6: np.ndarray | None = None) -> tuple[list[bytes], bytes]:
        """``eta`` ``(n, 3)`` = ``[x, y, psi]`` (m, m, rad) at ``ns`` [ns] -> (poses, tf). ``eta6``
        ``(n, 6)`` = ``[x, y, z, phi, theta, psi]`` (world z up, ZYX) of 6-DOF vessels (NaN rows: planar
        vessels) gives those poses their height, roll and pitch."""
        half = 0.5 * eta[:, 2]
        xs, ys = eta[:, 0].tolist(), eta[:, 1].tolist()
        zs, qx, qy = [0.0] * len(xs), [0.0] * len(xs), [0.0] * len(xs)
        qz, qw = np.sin(half).tolist(), np.cos(half).tolist()
        if eta6 is not None:
            for i in np.flatnonzero(np.isfinite(eta6).all(1)):
                zs[i], (qw[i], qx[i], qy[i], qz[i]) = float(eta6[i, 2]), _quaternion(*eta6[i, 3:6])
        stamp = _timestamp_field(ns)
        poses, transforms = [], []
        for i, frames in enumerate(self._tf_frames):
            pose = _POSE.pack(b"\x0a\x1b", 0x09, xs[i], 0x11, ys[i], 0x19, zs[i],
                              b"\x12\x24", 0x09, qx[i], 0x11, qy[i], 0x19, qz[i], 0x21, qw[i])
            poses.append(stamp + _POSE_IN_WORLD + pose)
            transform = stamp + frames + b"\x22" + pose[1:29] + b"\x2a" + pose[30:]
            transforms.append(field_bytes(1, transform))
        return poses, b"".join(transforms)


def _quaternion(phi, theta, psi, scalar: bool = True) -> tuple:
    """(w, x, y, z) of the ZYX rotation Rz(psi) Ry(theta) Rx(phi): floats, or with ``scalar=False``
    arrays of the angles' shape (the same operations, element by element)."""
    cf, sf = np.cos(phi / 2), np.sin(phi / 2)
    ct, st = np.cos(theta / 2), np.sin(theta / 2)
    cp, sp = np.cos(psi / 2), np.sin(psi / 2)
    q = (cp * ct * cf + sp * st * sf, cp * ct * sf - sp * st * cf,
         cp * st * cf + sp * ct * sf, sp * ct * cf - cp * st * sf)
    return tuple(float(v) for v in q) if scalar else q
