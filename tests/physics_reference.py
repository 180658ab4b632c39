"""An independent reference for the MuJoCo coupling: scipy's DOP853 on the numpy model.

Provenance: usv_mj.hydrodynamics.dynamics (pure numpy, no MuJoCo), integrated by
scipy.integrate.solve_ivp with rtol = atol = 1e-12, piecewise over the segments in which the
input is constant, so no input switch falls inside a step of the adaptive integrator.
"""
import mujoco
import numpy as np
from scipy.integrate import solve_ivp

from usv_mj import hydrodynamics as hd
from usv_mj.coupling import HydroCoupling
from usv_mj.scene import build_scene
from kinds import actuators_of, scene_vessel

RTOL = ATOL = 1e-12


def reference_trajectory(params, x0, segments, delta=None):
    """x at the end of each (duration, tau) segment; ``delta(t, x)`` an optional body force."""
    x, t, out = np.asarray(x0, float), 0.0, []
    for duration, tau in segments:
        tau = np.asarray(tau, float)
        sol = solve_ivp(lambda s, y: hd.dynamics(s, y, tau, params, delta(s, y) if delta else 0.0),
                        (t, t + duration), x, method="DOP853", rtol=RTOL, atol=ATOL)
        x, t = sol.y[:, -1], t + duration
        out.append(x)
    return np.array(out)


def mujoco_fleet(params_list, *, timestep=0.001, integrator="RK4"):
    names = [f"usv{i}" for i in range(len(params_list))]
    fleet = [scene_vessel(n, params=p) for n, p in zip(names, params_list)]
    model = build_scene(fleet,
                        timestep=timestep, integrator=integrator)
    data = mujoco.MjData(model)
    coupling = HydroCoupling(model, names, list(params_list), [actuators_of(model, v) for v in fleet])
    return model, data, coupling


def mujoco_trajectory(model, data, coupling, x0, segments):
    """Run MuJoCo through the same segments; x = [eta, nu] of every hull at each segment end."""
    n = coupling.n
    qidx = coupling.dof[:, None] + np.arange(3)
    x0 = np.broadcast_to(np.asarray(x0, float), (n, 6))
    mujoco.mj_resetData(model, data)
    for i in range(n):
        data.qpos[qidx[i]] = x0[i, :3]
        data.qvel[qidx[i]] = hd.rotation(x0[i, 2]) @ x0[i, 3:]
    out = []
    for duration, tau in segments:
        data.ctrl[coupling.actuator_ids] = np.broadcast_to(np.asarray(tau, float), (n, 3))
        mujoco.mj_step(model, data, nstep=int(round(duration / model.opt.timestep)))
        eta = data.qpos[qidx].copy()
        nu = np.einsum("nji,nj->ni", hd.rotation(eta[:, 2]), data.qvel[qidx])
        out.append(np.concatenate([eta, nu], axis=1))
    return np.array(out)


THRUST_AND_TURN = [(60.0, [2.0, 0.5, 0.3])]
# An open-loop zig-zag: full surge thrust, yaw moment reversed every 10 s.
ZIGZAG = [(10.0, [3.0, 0.0, 0.4 * (-1) ** k]) for k in range(6)]
