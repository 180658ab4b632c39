"""Directional stability of a vessel at a trial's approach: the straight course's sway-yaw
eigenvalue, the steady-turn curve N(r) (what Bech's reverse spiral measures, the unstable branch
included), its hysteresis loop and the unstable steady turn that separates a zig-zag's outcomes.
Pure model arithmetic on :mod:`usv_mj.hydrodynamics` (no simulation); ``s`` is a
:class:`usv_mj.trials.TrialSetup` (vessel, speed u_0, surge force X_0, hard-over moment N_35).
"""
from __future__ import annotations

import numpy as np

from usv_mj import hydrodynamics as hd
from usv_mj import vessels

__all__ = ["HARD_OVER_DEG", "course_eigenvalue", "steady_rate_guess", "steady_turn_curve", "separatrix_rate",
           "spiral_loop"]

HARD_OVER_DEG = 35.0   # deg: the conventional hard-over rudder angle; N_35 is its moment equivalent


def course_eigenvalue(s) -> float:
    """The largest real part [1/s] of the sway-yaw linearisation about the straight course at u_0
    (central differences of :func:`usv_mj.hydrodynamics.acceleration`): > 0 directionally unstable."""
    hull, nu0, tau = vessels.get(s.vessel).hull, np.array([s.speed, 0.0, 0.0]), np.array([s.surge_force, 0.0, 0.0])
    if not isinstance(hull, hd.HullParams):
        return _course_eigenvalue6(s, hull)
    jac, h = np.zeros((2, 2)), 1e-7
    for j, k in enumerate((1, 2)):
        d = np.zeros(3)
        d[k] = h
        jac[:, j] = ((hd.acceleration(hull, nu0 + d, tau) - hd.acceleration(hull, nu0 - d, tau)) / (2 * h))[[1, 2]]
    return float(np.linalg.eigvals(jac).real.max())


def _course_eigenvalue6(s, otter) -> float:
    """The same for a 6-DOF Otter-type hull: the trim of a 60 s straight run at X_0 (DOP853 on
    :func:`usv_mj.otter_model.dynamics`, NED/FRD), then the sway-yaw block of d(nu')/d(nu) there
    (central differences; the other states held at the trim)."""
    from scipy.integrate import solve_ivp
    from usv_mj import otter_model as om
    from usv_mj.actuation import PropellerAllocation
    pk, n_cmd = otter.packed(), PropellerAllocation(otter).allocate(np.array([s.surge_force, 0.0, 0.0]))
    x = solve_ivp(lambda t, y: om.dynamics(t, y, n_cmd, pk), (0.0, 60.0), np.zeros(14), method="DOP853",
                  rtol=1e-10, atol=1e-12).y[:, -1]
    jac, h = np.zeros((2, 2)), 1e-7
    for j, k in enumerate((7, 11)):
        d = np.zeros(14)
        d[k] = h
        jac[:, j] = ((om.dynamics(0.0, x + d, n_cmd, pk) - om.dynamics(0.0, x - d, n_cmd, pk)) / (2 * h))[[7, 11]]
    return float(np.linalg.eigvals(jac).real.max())


def steady_rate_guess(s) -> float:
    """A first guess of the hard-over yaw rate, N_35 / (-N_r) [rad/s] (linear yaw damping only; a
    6-DOF hull: the root of D_66 r + k_rr D_66 r^2 = N_35)."""
    hull = vessels.get(s.vessel).hull
    if isinstance(hull, hd.HullParams):
        return s.hard_over / -hull.N_r
    d, k = float(hull.D[5, 5]), hull.params.N_rr_factor       # N_35 = d r + k d r^2 (the Otter's yaw damping)
    return (np.sqrt(1.0 + 4.0 * k * s.hard_over / d) - 1.0) / (2.0 * k)


def steady_turn_curve(s, r_max: float | None = None, count: int = 401) -> dict | None:
    """The steady turns at X_0: for each yaw rate r [rad/s] the (u, v) [m/s] that balance surge and
    sway, (C(nu) + D(nu)) nu = [X_0, 0, N], and the moment N [N m] that holds it, as the steering
    angle equivalent delta = 35 N / N_35 [deg] (the reverse-spiral curve). Continuation in r from
    the straight course, Newton by scipy ``fsolve``, as far as a steady turn ahead (u > 0) exists."""
    from scipy.optimize import fsolve
    hull = vessels.get(s.vessel).hull
    if not isinstance(hull, hd.HullParams):
        return None                   # a 6-DOF hull: the simulated spiral only
    r_max = 2.0 * steady_rate_guess(s) if r_max is None else r_max
    rates = np.linspace(-r_max, r_max, count)
    load = lambda u, v, r: (hd.coriolis(hull, np.array([u, v, r])) + hd.damping(hull, np.array([u, v, r]))) @ [u, v, r]  # noqa: E731
    table = np.full((count, 3), np.nan)
    for order in (range(count // 2, count), range(count // 2, -1, -1)):
        guess = np.array([s.speed, 0.0])
        for k in order:
            guess, info, _, _ = fsolve(lambda x: load(x[0], x[1], rates[k])[:2] - [s.surge_force, 0.0], guess,
                                       xtol=1e-13, full_output=True)
            if np.abs(info["fvec"]).max() > 1e-9 * max(1.0, abs(s.surge_force)) or guess[0] <= 0.0:
                break             # no steady ahead turn this fast: the curve ends (nan beyond)
            table[k] = guess[0], guess[1], load(guess[0], guess[1], rates[k])[2]
    keep = np.isfinite(table[:, 2])
    return {"r": rates[keep], "u": table[keep, 0], "v": table[keep, 1], "N": table[keep, 2],
            "delta_deg": table[keep, 2] / s.hard_over * HARD_OVER_DEG}


def separatrix_rate(curve: dict, delta_deg: float) -> float:
    """The yaw rate [rad/s] on the steady-turn curve's unstable branch at steering ``delta_deg``:
    steering delta from a turn faster than this (same sign) does not reverse it; nan off the branch."""
    r, delta = curve["r"], curve["delta_deg"]
    falling = np.flatnonzero(np.diff(delta) < 0)
    if falling.size == 0:
        return float("nan")
    branch = slice(falling[0], falling[-1] + 2)
    d, rr = delta[branch][::-1], r[branch][::-1]
    return float(np.interp(delta_deg, d, rr)) if d[0] <= delta_deg <= d[-1] else float("nan")


def spiral_loop(curve: dict) -> dict:
    """The hysteresis loop of the steady-turn curve: where delta(r) falls with r the turn is unstable,
    and the loop spans the steering angles between that branch's two ends (0 when delta rises
    everywhere: a directionally stable hull). ``loop_width_deg`` [deg equivalent], ``loop_width_N``
    [N m], ``loop_height`` [rad/s]: the difference of the two stable rates at zero steering."""
    r, delta, moment = curve["r"], curve["delta_deg"], curve["N"]
    falling = np.flatnonzero(np.diff(delta) < 0)
    if falling.size == 0:
        return {"loop_width_deg": 0.0, "loop_width_N": 0.0, "loop_height": 0.0}
    lo, hi = falling[0], falling[-1] + 1                     # the branch's ends (turning points)
    height = np.interp(0.0, delta[hi:], r[hi:]) - np.interp(0.0, delta[:lo + 1], r[:lo + 1])
    return {"loop_width_deg": float(delta[lo] - delta[hi]), "loop_width_N": float(moment[lo] - moment[hi]),
            "loop_height": float(height)}
