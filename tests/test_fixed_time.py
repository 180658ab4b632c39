"""The paper's fixed-time claims (issue 3, item 8), tested for what is true.

(a) FT-DO: the oracle observer's error obeys e' = -iota(e) (eq. 21); its settling time is
    bounded over e0 by sup_e0 T(e0) = int_0^inf de/iota(e) (53.74 s for Table 2; 69.81 s for
    eq. 23's system without a3), which exceeds the printed eq. 20 bound (44.50 s) but respects
    the Lemma 3 one (88.89 s). The printed bound fails from e0 = 1.57e4 (19.6 without a3): in
    e0 in [0.1, 1000] it is not violated (13.10 s of the supremum lie above 1000).
(b) FTFISM reaching phase: ends within eq. 36 (9.29 s) for any S(0) -- true, per axis.
(c) Sliding phase: the paper claims fixed time (Lemma 3); the settling time in fact grows like
    log(e0) (about 2.1 s per decade of initial position error): not fixed-time.
"""
import dataclasses

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from closed_loop import fleet, simulate
from usv_mj.analysis import (eq20_numbers, ftdo_bound_printed, ftdo_exceedance_threshold,
                             ftdo_settling_time, ftdo_sup_without_alpha3, reaching_bound, reaching_time)
from usv_mj.controllers import FTFISM, FTFISMGains
from kinds import make_controller
from usv_mj.environment.analytic import paper_leader
from usv_mj.guidance import Line, PaperTD1
from usv_mj.observers import FTDO, FTDOGains, FTDOOracle
from kinds import make_observer

E0 = np.array([0.1, 1.0, 10.0, 100.0, 1000.0])  # initial errors (issue 3, item 8)
_DT_FAST = 1e-3
_RTOL_EULER = 0.02   # Euler at 1 ms vs the exact integral of e' = -iota(e): < 2 % in settling time
_ATOL_EULER = 5e-3   # [s], a few steps


def _settle(t, y, band):
    """First time after which |y| (T, k) stays below band, per column (inf if never)."""
    out = np.full(y.shape[1], np.inf)
    for i in range(y.shape[1]):
        bad = np.flatnonzero(np.abs(y[:, i]) >= band)
        if not len(bad):
            out[i] = t[0]
        elif bad[-1] + 1 < len(t):
            out[i] = t[bad[-1] + 1]
    return out


def _run_observer_still(obs_cls, gains, e0, t_end, dt=_DT_FAST):
    """The observer on a vessel at rest with no disturbance and tau = 0 (Delta = 0), so the
    estimation error is the observer's own error dynamics; one vessel per initial error."""
    n = len(e0)
    p = fleet(n)
    obs = obs_cls(FTDOGains(**{**gains.__dict__, "phi_tilde0": tuple(e0)}), dt=dt, params=p, n=n)
    z = np.zeros((n, 3))
    obs.reset(0.0, z, z)
    steps = int(round(t_end / dt))
    err = np.empty((steps, n))
    for k in range(steps):
        if hasattr(obs, "set_truth"):
            obs.set_truth(z)
        err[k] = np.abs(obs.update((k + 1) * dt, z, z, z)[:, 0])
    return (np.arange(steps) + 1) * dt, err


def _ode_time(g, e0, *, with_alpha3=True):
    """Time for e' = -(a1 e^b1 + a2 e^b2 + a3 e) to reach e = 0 from e0, by time-stepping (DOP853),
    independent of analysis._integral (quadrature). In w = e^(1 - b1) the right-hand side,
    w' = -(1 - b1)(a1 + a2 e^(b2 - b1) + a3 e^(1 - b1)), is finite at e = 0 and w reaches 0
    linearly, so the finite settling time is a terminal event."""
    p, a3 = 1.0 - g.beta1, g.alpha3 if with_alpha3 else 0.0

    def rate(_, w):
        e = max(w[0], 0.0) ** (1.0 / p)
        return [-p * (g.alpha1 + g.alpha2 * e ** (g.beta2 - g.beta1) + a3 * e ** p)]

    hit_zero = lambda _, w: w[0]  # noqa: E731
    hit_zero.terminal, hit_zero.direction = True, -1
    sol = solve_ivp(rate, (0.0, 1e3), [e0 ** p], method="DOP853", events=hit_zero, rtol=1e-12, atol=1e-14)
    return float(sol.t_events[0][0])


def _tail(g, e0):
    """Time above e0 for e0 so large that only a2 e^b2 matters: e0^(1 - b2) / (a2 (b2 - 1))."""
    return e0 ** (1.0 - g.beta2) / (g.alpha2 * (g.beta2 - 1.0))


_E0_HUGE = 1e30   # [m/s] the tail above it is 1.4e-3 s for Table 2, added in closed form
_ATOL_ODE = 1e-6  # [s] DOP853 at rtol 1e-12 against quadrature: measured agreement ~2e-9 s


def test_eq20_printed_bound_is_below_the_supremum_of_both_systems():
    """44.50 s (eq. 20 as printed) < 53.74 s (sup with a3, eq. 21) < 69.81 s (sup of eq. 23's
    system, a3 dropped) <= 88.89 s (Lemma 3 per axis, a valid bound for that system). The
    suprema are time-stepped from e0 = 1e30 (plus the closed-form tail) and must agree with
    the quadrature and the closed form."""
    g = FTDOGains.paper()
    n = eq20_numbers(g)
    assert n["eq20_printed"] == pytest.approx(44.5045, abs=1e-4)
    for key, with_alpha3, expected in (("sup_with_alpha3", True, 53.7422), ("sup_without_alpha3", False, 69.8132)):
        stepped = _ode_time(g, _E0_HUGE, with_alpha3=with_alpha3) + _tail(g, _E0_HUGE)
        assert stepped == pytest.approx(n[key], abs=_ATOL_ODE)
        assert stepped == pytest.approx(expected, abs=1e-4)
        assert stepped == pytest.approx(ftdo_settling_time(g, with_alpha3=with_alpha3), abs=_ATOL_ODE)
    assert n["eq20_printed"] < n["sup_with_alpha3"] < n["sup_without_alpha3"] < n["lemma3_per_axis"]


def test_supremum_without_alpha3_is_the_alpha3_to_zero_limit_of_the_supremum():
    """sup_e0 T -> pi / ((b2 - b1) a1) (Table 2: a1 = a2, b1 + b2 = 2) as a3 -> 0, linearly:
    measured sup_0 - sup(a3) = 144 a3 at a3 = 1e-2, 148 a3 below 1e-3."""
    g = FTDOGains.paper()
    closed = np.pi / ((g.beta2 - g.beta1) * g.alpha1)
    assert ftdo_sup_without_alpha3(g) == pytest.approx(closed, rel=1e-14)
    gaps = []
    for a3 in (1e-2, 1e-4, 1e-6, 1e-8):
        gap = closed - ftdo_settling_time(dataclasses.replace(g, alpha3=a3))
        assert 140 * a3 < gap < 150 * a3
        gaps.append(gap)
    assert gaps[-1] < 2e-6


def test_eq20_exceedance_thresholds_bisected_on_the_time_stepped_ode():
    """The e0 above which the exact time to 0 exceeds 44.50 s: 19.557 without a3, 1.5685e4
    with it; found again by bisecting the time-stepped ODE (not the quadrature)."""
    g = FTDOGains.paper()
    bound = ftdo_bound_printed(g)
    for with_alpha3, expected in ((False, 19.5567), (True, 1.56847e4)):
        lo, hi = 0.0, 10.0  # log10 e0
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if _ode_time(g, 10 ** mid, with_alpha3=with_alpha3) < bound else (lo, mid)
        threshold = ftdo_exceedance_threshold(g, with_alpha3=with_alpha3)
        assert threshold == pytest.approx(10 ** lo, rel=1e-6)
        assert threshold == pytest.approx(expected, rel=1e-5)
    # alpha1 = alpha2 scaled together scales eq. 20 and the a3-free time alike: same threshold
    faster = dataclasses.replace(g, alpha1=10 * g.alpha1, alpha2=10 * g.alpha2)
    assert ftdo_exceedance_threshold(faster, with_alpha3=False) == pytest.approx(19.5567, rel=1e-5)


def test_time_spent_above_e0_1000():
    """Of the 53.74 s supremum, 13.10 s are spent above e0 = 1000 m/s (the range [0.1, 1000]
    of issue 3 sees the rest: T(1000 -> 0) = 40.64 s < 44.50 s)."""
    g = FTDOGains.paper()
    above = _ode_time(g, _E0_HUGE) + _tail(g, _E0_HUGE) - _ode_time(g, 1e3)
    assert above == pytest.approx(eq20_numbers(g)["time_above_e0_split_with_alpha3"], abs=_ATOL_ODE)
    assert above == pytest.approx(13.1012, abs=1e-4)
    assert _ode_time(g, 1e3) == pytest.approx(40.6410, abs=1e-4)


def test_oracle_ftdo_error_follows_eq21_and_settles_within_the_bound_for_every_initial_error():
    g = FTDOGains.paper()
    band = 1e-2 * g.lam  # Delta_tilde = lambda Phi_tilde; settle to 0.01 m/s^2
    t, err = _run_observer_still(FTDOOracle, g, E0, t_end=30.0)
    measured = _settle(t, err, band)
    exact = np.array([ftdo_settling_time(g, e, band / g.lam) for e in E0])
    np.testing.assert_allclose(measured, exact, rtol=_RTOL_EULER, atol=_ATOL_EULER)
    assert np.all(np.diff(measured) > 0)  # grows with e0
    # why no e0 here can exceed eq. 20: the range lies below the threshold (1.57e4) above which it fails
    assert E0.max() < ftdo_exceedance_threshold(g)
    print("oracle FT-DO settling to 0.01 [s] for e0 =", E0, ":", measured.round(2))


def test_oracle_ftdo_in_closed_loop_matches_its_error_dynamics():
    """Real plant (CyberShip II, d_leader, FTFISM on T_D1, dt = 10 ms); the estimate is logged,
    not fed back, so all five runs share one trajectory."""
    g = FTDOGains.paper()
    n, dt = len(E0), 0.01
    p = fleet(n)
    obs = make_observer({"kind": "ftdo_oracle", "phi_tilde0": tuple(E0)}, dt=dt, params=p, n=n)
    ctrl = make_controller({"kind": "ftfism"}, dt=dt, params=p, n=n)
    run = simulate(ctrl, obs, [PaperTD1()] * n, params=p, eta0=[[0.0, 2.0, 2.0]] * n,
                   disturbances=[paper_leader()], t_end=20.0, dt=dt, use_estimate=False)
    err = np.abs(run["delta"] - run["delta_hat"]).max(-1)
    measured = _settle(run["t"], err, 0.1)
    exact = np.array([ftdo_settling_time(g, e, 0.1) for e in E0])
    # 10 ms Euler and the O(dt^3) residual of the trapezoidal Delta increment: within 3 steps + 3 %
    np.testing.assert_allclose(measured[1:], exact[1:], rtol=0.03, atol=3 * dt)
    assert measured[0] <= 3 * dt  # e0 = 0.1 is inside the band after at most 3 steps
    print("closed-loop oracle settling to 0.1 [s]:", measured.round(2), "exact:", exact.round(2))


def test_printed_bound_is_exceeded_for_a_huge_initial_error():
    """sup T = 53.7 s > 44.5 s: from e0 = 1e9 down to 1e-9 the oracle takes longer than eq. 20."""
    g = FTDOGains.paper()
    t, err = _run_observer_still(FTDOOracle, g, np.array([1e9]), t_end=55.0, dt=5e-3)
    measured = _settle(t, err, 1e-9)[0]
    assert measured == pytest.approx(ftdo_settling_time(g, 1e9, 1e-9), rel=_RTOL_EULER)
    assert measured > ftdo_bound_printed(g)
    print(f"oracle FT-DO from 1e9 to 1e-9: {measured:.2f} s > eq. 20 bound {ftdo_bound_printed(g):.2f} s")


_BUILDABLE_SETTLE = [0.285, 0.500, 0.731, 0.965, 1.186, 1.378, 1.624]  # [s] measured, dt = 1 ms
_LINEAR_SETTLE = [0.342, 0.483, 0.618, 0.751, 0.884, 1.015, 1.279]  # [s] the linear part only
_ATOL_BUILDABLE = 0.01  # [s] ten steps: the run is deterministic, the slack is for the band crossing


def test_buildable_ftdo_settling_time_grows_per_decade_and_exceeds_the_eq21_numbers():
    """Default gains, |Delta~| to 0.01 m/s^2 from e0 = 0.1 ... 1e6: 0.29 ... 1.62 s. While the
    linear part dominates (e0 < 1e3) the time grows 0.21-0.24 s per decade of e0; beyond 1e4 the
    beta2 terms take over and the growth slows to 0.12 s per decade (still growing at 1e6: no
    bound seen). From e0 = 10 on it exceeds 0.5069 s, the sup of eq. 21's first-order error at
    these alpha, beta that `usv-mj bounds` prints for `ftdo`: that number is not its bound.
    The linear part alone settles in 0.34 ... 1.28 s: the beta2 terms slow the large-e0 case."""
    g = FTDOGains.default()
    e0 = np.concatenate([E0, [1e4, 1e6]])
    t, err = _run_observer_still(FTDO, g, e0, t_end=3.0)
    measured = _settle(t, err, 1e-2)
    np.testing.assert_allclose(measured, _BUILDABLE_SETTLE, atol=_ATOL_BUILDABLE)
    per_decade = np.diff(measured) / np.diff(np.log10(e0))
    assert np.all((per_decade[:4] > 0.20) & (per_decade[:4] < 0.25))
    assert 0.10 < per_decade[-1] < 0.15
    first_order_sup = ftdo_settling_time(g)
    assert first_order_sup == pytest.approx(0.5069, abs=1e-4)
    assert measured[1] < first_order_sup < measured[2]
    # the linear part alone (s + 20)^2: slower near 0 (no beta1 terms), faster from 1e6 (no beta2)
    linear = FTDOGains(alpha1=1e-9, alpha2=1e-9, gamma1=1e-9, gamma2=1e-9)
    t, err = _run_observer_still(FTDO, linear, e0, t_end=3.0)
    lin = _settle(t, err, 1e-2)
    np.testing.assert_allclose(lin, _LINEAR_SETTLE, atol=_ATOL_BUILDABLE)
    assert lin[0] > measured[0] and lin[-1] < measured[-1]
    print("buildable FT-DO settling to 0.01 [s] for e0 =", e0, ":", measured.round(3), "linear part only:", lin)


# --- FTFISM: reaching and sliding phases on the ideal loop ----------------------------------

def _ftfism_ideal(e_pos, e_vel, t_end, dt=2e-3, gains=FTFISMGains.paper()):
    """FTFISM on the paper's model x1' = x2, x2' = R M^-1 tau + Delta with Delta_hat = Delta
    (ideal observer, ideal actuators), heading held at 0 so each axis is an exact ZOH double
    integrator. Reference: the x-axis line at 0.5 m/s; initial errors along x."""
    n = len(e_pos)
    ctrl = FTFISM(gains, dt=dt, params=fleet(n), n=n)
    ref = Line(speed=0.5)
    x1, x2 = np.zeros((n, 3)), np.zeros((n, 3))
    x1[:, 0], x2[:, 0] = e_pos, 0.5 + np.asarray(e_vel)
    refs = np.broadcast_to(ref.sample(0.0), (n, 3, 3)).copy()
    ctrl.reset(0.0, x1, x2, refs)
    level = (np.ones(n), np.zeros(n))  # (cos psi, sin psi) at psi = 0
    steps = int(round(t_end / dt))
    s, e = np.empty((steps, n)), np.empty((steps, n))
    for k in range(steps):
        refs[:] = ref.sample(k * dt)
        accel = ctrl.input_map.acceleration(level, ctrl.compute(k * dt, x1, x2, refs, np.zeros((n, 3))))
        s[k], e[k] = ctrl.s[:, 0], x1[:, 0] - refs[:, 0, 0]
        x1 = x1 + dt * x2 + 0.5 * dt * dt * accel
        x2 = x2 + dt * accel
    return np.arange(steps) * dt, s, e


def test_reaching_phase_ends_within_eq36_for_every_initial_surface_value():
    g = FTFISMGains.paper()
    t, s, _ = _ftfism_ideal(np.zeros(len(E0)), E0, t_end=10.0)  # S(0) = x_e2(0) = e0
    measured = _settle(t, s, 1e-3)
    exact = np.array([reaching_time(g, v, 1e-3) for v in E0])
    np.testing.assert_allclose(measured, exact, rtol=0.01, atol=0.01)  # 2 ms Euler
    assert np.all(measured <= reaching_time(g)) and reaching_time(g) <= reaching_bound(g)
    assert reaching_bound(g) == pytest.approx(9.293, abs=1e-3)
    print("reaching time to |S| < 1e-3 [s]:", measured.round(3), "eq. 36 bound:", round(reaching_bound(g), 3))


def test_initial_position_error_does_not_start_a_reaching_phase():
    """With I(0) = 0, S(0) = x_e2(0): a pure position error leaves S at 0 (to rounding), so the
    reaching bound holds trivially for initial tracking errors of 0.1 to 1000 m."""
    _, s, _ = _ftfism_ideal(E0, np.zeros(len(E0)), t_end=2.0)
    assert np.abs(s).max() < 1e-9


def test_sliding_phase_settling_time_grows_with_the_initial_error():
    """On S = 0 the errors obey x_e1'' = -k_s (mu(x_e1) + mu(x_e1')); for large errors the
    theta2 = theta4 = 1.3 terms balance at x_e1' ~ -x_e1, an exponential, so the time to reach
    0.05 m grows like log(e0): the fixed-time claim of Theorem 2's sliding phase fails."""
    t, _, e = _ftfism_ideal(E0, np.zeros(len(E0)), t_end=12.0)
    measured = _settle(t, e, 0.05)
    per_decade = np.diff(measured[1:]) / np.diff(np.log10(E0[1:]))
    assert np.all(np.isfinite(measured))
    assert np.all(per_decade > 1.5) and np.ptp(per_decade) < 0.5  # ~2.1 s per decade, steady
    print("sliding-phase settling to 0.05 m [s] for e0 =", E0, "m:", measured.round(2))
