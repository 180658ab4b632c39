"""The video's time base: frame times, and ``qpos`` interpolated from the log rate to them."""
from __future__ import annotations

import math

import mujoco
import numpy as np


def frame_times(times: np.ndarray, fps: float) -> np.ndarray:
    """Video frame times ``t0 + k / fps`` covering ``[times[0], times[-1]]``, shape ``(F,)``."""
    t0, t1 = float(times[0]), float(times[-1])
    n = int(math.floor((t1 - t0) * fps + 1e-9)) + 1
    return t0 + np.arange(n) / fps


def _quat_slices(model: mujoco.MjModel) -> list[slice]:
    out = []
    for j in range(model.njnt):
        adr = model.jnt_qposadr[j]
        jtype = model.jnt_type[j]
        if jtype == mujoco.mjtJoint.mjJNT_FREE:
            out.append(slice(adr + 3, adr + 7))
        elif jtype == mujoco.mjtJoint.mjJNT_BALL:
            out.append(slice(adr, adr + 4))
    return out


def interpolate_qpos(model: mujoco.MjModel, times: np.ndarray, qpos: np.ndarray,
                     t: np.ndarray) -> np.ndarray:
    """Linear interpolation of ``qpos`` ``(T, nq)`` sampled at ``times`` ``(T,)`` to ``t`` ``(F,)``.

    Hinge angles are unwrapped along time first (a heading going through +-pi does not spin
    the hull); free/ball quaternions are sign-aligned, interpolated and renormalised. ``t``
    outside ``[times[0], times[-1]]`` is clamped.
    """
    times = np.asarray(times, dtype=float)
    qpos = np.array(qpos, dtype=float)  # a copy: hinge columns are unwrapped in place
    if qpos.ndim != 2 or qpos.shape != (times.shape[0], model.nq):
        raise ValueError(f"qpos has shape {qpos.shape}, expected ({times.shape[0]}, "
                         f"{model.nq}) = (len(times), model.nq)")
    if np.any(np.diff(times) < 0):
        raise ValueError("times must be non-decreasing")
    hinges = model.jnt_qposadr[model.jnt_type == mujoco.mjtJoint.mjJNT_HINGE]
    qpos[:, hinges] = np.unwrap(qpos[:, hinges], axis=0)
    quats = _quat_slices(model)
    for sl in quats:  # q and -q are one rotation: take the one nearest the previous sample
        q = qpos[:, sl]
        flip = np.cumprod(np.where(np.sum(q[1:] * q[:-1], axis=1) < 0, -1.0, 1.0))
        q[1:] *= flip[:, None]
    if times.shape[0] == 1:
        return np.repeat(qpos, len(t), axis=0)
    t = np.clip(np.asarray(t, dtype=float), times[0], times[-1])
    i = np.clip(np.searchsorted(times, t, side="right") - 1, 0, times.shape[0] - 2)
    dt = times[i + 1] - times[i]
    w = np.divide(t - times[i], dt, out=np.zeros_like(t), where=dt > 0)[:, None]
    out = qpos[i] + w * (qpos[i + 1] - qpos[i])
    for sl in quats:
        out[:, sl] /= np.linalg.norm(out[:, sl], axis=1, keepdims=True)
    return out
