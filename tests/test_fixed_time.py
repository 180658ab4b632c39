"""The paper's fixed-time claims (issue 3, item 8), tested for what is true.

(a) FT-DO: the oracle observer's error obeys e' = -iota(e) (eq. 21); its settling time is
    bounded over e0 by sup_e0 T(e0) = int_0^inf de/iota(e) (53.7 s for Table 2), which exceeds
    the printed eq. 20 bound (44.5 s) but respects the corrected one (88.9 s). Within
    e0 in [0.1, 1000] the printed bound is not violated (the missing tail is above 1000).
(b) FTFISM reaching phase: ends within eq. 36 (9.29 s) for any S(0) -- true, per axis.
(c) Sliding phase: the paper claims fixed time (Lemma 3); the settling time in fact grows like
    log(e0) (about 2.1 s per decade of initial position error): not fixed-time.
"""
import numpy as np
import pytest

from closed_loop import fleet, simulate
from usv_mj.analysis import (ftdo_bound_correct, ftdo_bound_printed, ftdo_settling_time,
                             reaching_bound, reaching_time)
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


def test_eq20_printed_bound_is_half_the_lyapunov_bound_and_below_the_true_supremum():
    g = FTDOGains.paper()
    printed, correct, sup = ftdo_bound_printed(g), ftdo_bound_correct(g), ftdo_settling_time(g)
    assert printed == pytest.approx(44.5045, abs=1e-3)
    assert correct == pytest.approx(2 / (0.15 * 0.15), rel=1e-12)  # 88.9 s
    assert sup == pytest.approx(53.742, abs=1e-2)
    assert printed < sup <= correct  # eq. 20 is not a bound; the corrected one is


def test_oracle_ftdo_error_follows_eq21_and_settles_within_the_bound_for_every_initial_error():
    g = FTDOGains.paper()
    band = 1e-2 * g.lam  # Delta_tilde = lambda Phi_tilde; settle to 0.01 m/s^2
    t, err = _run_observer_still(FTDOOracle, g, E0, t_end=30.0)
    measured = _settle(t, err, band)
    exact = np.array([ftdo_settling_time(g, e, band / g.lam) for e in E0])
    np.testing.assert_allclose(measured, exact, rtol=_RTOL_EULER, atol=_ATOL_EULER)
    assert np.all(measured <= ftdo_settling_time(g)) and np.all(measured <= ftdo_bound_correct(g))
    assert np.all(np.diff(measured) > 0)  # grows with e0, but stays under the supremum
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


def test_buildable_ftdo_settling_time_is_bounded_over_initial_errors():
    """Default gains: the estimate settles to 0.01 m/s^2 within 2 s for e0 from 0.1 to 1e6
    (measured 0.29 s at 0.1 to 1.62 s at 1e6). The linear terms dominate below ~1e4, so in
    that range the time grows ~0.23 s per decade; beyond, the beta2 terms slow the growth
    (fixed time is reached only asymptotically, as beta2 = 1.15 is close to 1)."""
    g = FTDOGains.default()
    e0 = np.concatenate([E0, [1e4, 1e6]])
    t, err = _run_observer_still(FTDO, g, e0, t_end=3.0)
    measured = _settle(t, err, 1e-2)
    assert np.all(np.isfinite(measured)) and measured.max() < 2.0
    per_decade = np.diff(measured) / np.diff(np.log10(e0))
    assert per_decade[-1] < per_decade[:3].max()  # the growth slows down at large e0
    print("buildable FT-DO settling to 0.01 [s] for e0 =", e0, ":", measured.round(3))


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
