"""A small pure-numpy reference closed loop for the tests (not the simulator).

Plant: :func:`usv_mj.hydrodynamics.dynamics` integrated with fixed-step RK4 at ``dt``; the
disturbance delta = M R^T d(t) is evaluated at every RK4 stage. Controller and observer run at
the same ``dt`` with a zero-order hold: at t_k the state is measured, ``observer.update`` gets
the tau held over [t_{k-1}, t_k], the controller computes tau_k, the plant integrates to t_{k+1}.
"""
from __future__ import annotations

import types

import numpy as np

from usv_mj.environment.analytic import NONE
from usv_mj.hydrodynamics import PARAM_NAMES, FleetParams, HullParams, dynamics, mass_matrix, rotation
from usv_mj.observers import lumped_disturbance
from kinds import CS2


def fleet(n=1, hull=None) -> FleetParams:
    return FleetParams((hull or CS2.hull,) * n)


def _arrays(params: FleetParams):
    """Same numbers as ``params`` with the per-vessel arrays built once (FleetParams rebuilds
    them on every attribute access)."""
    ns = types.SimpleNamespace(**{k: getattr(params, k) for k in PARAM_NAMES})
    ns.__len__ = lambda: len(params)
    return ns


def simulate(controller, observer, references, *, params, eta0, nu0=None, disturbances=None,
             t_end=10.0, dt=0.01, record_every=1, use_estimate=True):
    """Run the loop; returns arrays t (T,), eta, nu, eta_d, eta_d_dot, tau, delta (true
    Delta), delta_hat (T, n, 3) and ``s`` (the controller's surface, if it has one).
    ``use_estimate=False`` runs the observer alongside but feeds the controller zeros, so the
    plant's path does not depend on the observer (for tests of the observer alone)."""
    eta0 = np.atleast_2d(np.asarray(eta0, float))
    n = eta0.shape[0]
    nu0 = np.zeros((n, 3)) if nu0 is None else np.atleast_2d(np.asarray(nu0, float))
    disturbances = [NONE] * n if disturbances is None else list(disturbances)
    if len(disturbances) == 1 and n > 1:
        disturbances *= n
    fast = _arrays(params)
    mass = np.broadcast_to(mass_matrix(params), (n, 3, 3))

    def d_world(t):
        return np.stack([dist.acceleration(t) for dist in disturbances])

    def delta_body(t, x):
        return np.einsum("nij,nkj,nk->ni", mass, rotation(x[:, 2]), d_world(t))

    def ref_at(t):
        return np.stack([r.sample(t) for r in references])

    steps = int(round(t_end / dt))
    x = np.concatenate([eta0, nu0], axis=1)
    ref = ref_at(0.0)
    observer.reset(0.0, x[:, :3], x[:, 3:])
    controller.reset(0.0, x[:, :3], x[:, 3:], ref)
    tau_prev = np.zeros((n, 3))
    rec = {k: [] for k in ("t", "eta", "nu", "eta_d", "eta_d_dot", "tau", "delta", "delta_hat", "s")}
    for k in range(steps + 1):
        t = k * dt
        eta, nu = x[:, :3], x[:, 3:]
        ref = ref_at(t)
        delta_true = lumped_disturbance(fast, eta, nu, d_world(t))
        if hasattr(observer, "set_truth"):
            observer.set_truth(delta_true)
        delta_hat = observer.update(t, eta, nu, tau_prev) if k else observer.delta_hat
        tau = np.array(controller.compute(t, eta, nu, ref, delta_hat if use_estimate else 0 * delta_hat), dtype=float)
        if k % record_every == 0:
            for key, value in (("t", t), ("eta", eta), ("nu", nu), ("eta_d", ref[:, 0]), ("eta_d_dot", ref[:, 1]),
                               ("tau", tau), ("delta", delta_true), ("delta_hat", delta_hat),
                               ("s", controller.internals.get("s", np.zeros((n, 3))))):
                rec[key].append(np.array(value, dtype=float))
        if not np.all(np.isfinite(x)) or np.abs(x).max() > 1e7:
            break
        if k == steps:
            break
        f = lambda tt, xx: dynamics(tt, xx, tau, fast, delta_body)  # noqa: E731
        k1 = f(t, x)
        k2 = f(t + dt / 2, x + dt / 2 * k1)
        k3 = f(t + dt / 2, x + dt / 2 * k2)
        k4 = f(t + dt, x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        tau_prev = tau
    return {k: np.array(v) for k, v in rec.items()}
