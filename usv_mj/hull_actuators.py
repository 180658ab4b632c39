"""How a planar hull's actuators reach MuJoCo's rigid body: measured once, then applied by the callback.

:func:`configuration_matrices` measures B, the body-frame wrench [X, Y, N] per unit of each
actuator's ctrl, from MuJoCo's own transmission (sites, gears) of the compiled model.
:func:`no_transmission` then takes the transmission away: the actuators keep their ctrl, range
and force (``data.actuator_force``), but move nothing themselves, and the hydrodynamic callback
(usv_mj/coupling.py) applies B ctrl with the rest of the model. The trajectory is the same model's
(its rounding differs: the digests were re-recorded when this landed, 2026-12-24); what it saves
is MuJoCo's site Jacobians, O(nv) per actuator at each RK4 stage.
"""
from __future__ import annotations

import mujoco
import numpy as np


def no_transmission(model, dof, actuator_ids, copied: bool = False) -> None:
    """The hulls' actuators keep their force (ctrl, range, gain) but push through nothing: each
    becomes a zero-gear actuator of its hull's yaw joint, and the callback applies B ctrl with the
    hydrodynamics. MuJoCo's site transmission computes two dense 3 x nv Jacobians per actuator
    at each RK4 stage, O(nv) each: 23 % of one hull's bare step, 72 % at 100 hulls
    (``python bench/bench_transmission.py``). ``copied``: the model may be a copy of one done so
    already (its B comes from the original); else that is an error, since B can no longer be measured."""
    if not copied and actuator_ids.size and np.all(model.actuator_gear[actuator_ids.ravel()] == 0):
        raise RuntimeError("usv_mj.coupling: these actuators have no transmission left to measure B from "
                           "(a copy of a coupled model: pass its original's bmat)")
    for i in range(actuator_ids.shape[0]):
        yaw = model.dof_jntid[dof[i] + 2]
        for a in actuator_ids[i]:
            model.actuator_trntype[a] = mujoco.mjtTrn.mjTRN_JOINT
            model.actuator_trnid[a] = (yaw, -1)
            model.actuator_gear[a] = 0.0


def configuration_matrices(model, dof, actuator_ids) -> np.ndarray:
    """B (n, 3, ka): the body-frame wrench [X, Y, N] at the origin per unit of each actuator's ctrl.

    Measured from MuJoCo's own transmission at psi = 0 (body and world frames coincide there),
    so it holds for any site, gear or actuator type with unit gain.
    """
    n, ka = actuator_ids.shape
    data = mujoco.MjData(model)
    out = np.zeros((n, 3, ka))
    # A probe ctrl inside every range (a clamped probe would scale the column).
    lo, hi = model.actuator_ctrlrange.T
    probe = np.where(model.actuator_ctrllimited.astype(bool), 0.5 * np.minimum(np.abs(lo), np.abs(hi)), 1.0)
    probe[probe == 0] = 1.0
    for a in range(ka):
        data.ctrl[:] = 0
        ids = actuator_ids[:, a]
        data.ctrl[ids] = probe[ids]
        mujoco.mj_forward(model, data)
        for i in range(n):
            out[i, :, a] = data.qfrc_actuator[dof[i]:dof[i] + 3] / probe[ids[i]]
    return np.ascontiguousarray(out)
