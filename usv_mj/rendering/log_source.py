"""Frames from a log: the ``qpos`` history and references a video needs, read from an MCAP file.

The vessels' planar joints follow the scene builder's convention (``<vessel>_x``, ``_y``,
``_yaw``, consecutive in ``qpos``); a 6-DOF vessel (a logged 6-vector eta) sets its free joint
``<vessel>_free``; every other coordinate stays at zero.
"""
from __future__ import annotations

from os import PathLike

import mujoco
import numpy as np

from usv_mj import recording
from usv_mj.recording.sea import read_components
from usv_mj.rendering.video import render_video


def qpos_from_log(model: mujoco.MjModel,
                  data: dict[str, dict[str, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    """``(times (T,), qpos (T, model.nq))`` from :func:`usv_mj.recording.read`'s output.

    The time base is the first vessel's; each vessel's ``eta`` ``(T, 3)`` fills its joints.
    """
    names = list(data)
    times = data[names[0]]["t"]
    qpos = np.zeros((len(times), model.nq))
    for name in names:
        eta = data[name]["eta"][: len(times)]
        if eta.shape[1] == 6:  # a 6-DOF vessel: its free joint from [x, y, z, phi, theta, psi] (world, ZYX)
            adr = model.jnt_qposadr[model.joint(f"{name}_free").id]
            qpos[:, adr:adr + 3] = eta[:, :3]
            qpos[:, adr + 3:adr + 7] = _quaternions(eta[:, 3], eta[:, 4], eta[:, 5])
            continue
        adr = model.jnt_qposadr[model.joint(f"{name}_x").id]
        qpos[:, adr:adr + 3] = eta
    return times, qpos


def _quaternions(phi, theta, psi) -> np.ndarray:
    """(T, 4) [w, x, y, z] of the ZYX rotations Rz(psi) Ry(theta) Rx(phi)."""
    cf, sf, ct, st, cp, sp = (f(a / 2) for a in (phi, theta, psi) for f in (np.cos, np.sin))
    return np.stack([cp * ct * cf + sp * st * sf, cp * ct * sf - sp * st * cf,
                     cp * st * cf + sp * ct * sf, sp * ct * cf - cp * st * sf], axis=1)


def references_from_log(data: dict[str, dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """Vessel -> logged reference position ``eta_d[:, :2]`` ``(T, 2)``, for the vessels that
    log one."""
    return {name: v["eta_d"][:, :2] for name, v in data.items() if "eta_d" in v}


def render_log(model: mujoco.MjModel, log_path: str | PathLike, out_path: str | PathLike,
               **options) -> dict:
    """:func:`~usv_mj.rendering.render_video` of the run logged in ``log_path``.

    The references drawn are the logged ``eta_d``, the vessel bodies the logged vessels, the
    sea surface the first sea of ``/sea/components`` (flat if the log has none);
    ``options`` are ``render_video``'s other keywords (``fps``, ``width``, ``camera``, ...).
    """
    data = recording.read(log_path)
    times, qpos = qpos_from_log(model, data)
    seas = read_components(log_path)
    options.setdefault("sea", seas[0] if seas else None)
    return render_video(model, times, qpos, out_path, references=references_from_log(data),
                        vessel_bodies=list(data), **options)
