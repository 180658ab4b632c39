"""Tracking laws: the closed-loop identities their proofs rest on, tracking, saturation, specs."""
import numba
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from closed_loop import fleet, simulate
from usv_mj.controllers import FTFISMGains, sig
from kinds import make_controller
from usv_mj.controllers.common import tracking_errors
from usv_mj.controllers.ftfism import mu
from usv_mj.environment.analytic import paper_leader
from usv_mj.guidance import Circle, PaperTD1, PaperTD2
from usv_mj.hydrodynamics import acceleration, mass_matrix, rotation
from usv_mj.observers import lumped_disturbance
from kinds import make_observer
from usv_mj.registry import CONTROLLERS
from usv_mj.specs import SpecError

_ATOL_IDENTITY = 1e-9  # closed-form identities, float64 with |terms| < ~1e3

_vals = st.lists(st.floats(-1.5, 1.5), min_size=18, max_size=18)


def _state(v):
    eta = np.array([[v[0], v[1], 2 * v[2]]])
    nu = np.array([v[3:6]])
    ref = np.array([[v[6:9], v[9:12], v[12:15]]])
    ref[0, 0, 2] = eta[0, 2] + 0.5 * v[8]  # heading error within (-pi, pi)
    return eta, nu, ref, np.array(v[15:18])


def _eta_ddot(p, eta, nu, tau, d):
    """The plant's eta'' = R S(r) nu + R nu' (hydrodynamics.acceleration with delta = M R^T d)."""
    rot = rotation(eta[:, 2])
    nu_dot = acceleration(p, nu, tau, np.einsum("nij,nkj,k->ni", mass_matrix(p), rot, d))
    r = nu[:, 2]
    return np.einsum("nij,nj->ni", rot, np.stack([-r * nu[:, 1], r * nu[:, 0], 0 * r], -1) + nu_dot)


@settings(max_examples=30, deadline=None)
@given(_vals)
def test_ftfism_gives_the_reaching_law_eq33(v):
    """With Delta_hat = Delta, S' = -l0 S - l1 sig^(2-m/n)(S) - l2 sig^(m/n)(S) exactly (eq. 33),
    using the true plant; the printed inverse tau = M~ R (...) does not."""
    p, g = fleet(1), FTFISMGains.paper()
    eta, nu, ref, d = _state(v)
    ctrl = make_controller({"kind": "ftfism"}, dt=0.01, params=p, n=1)
    ctrl.reset(0.0, eta, nu, ref)
    ctrl.integral[:] = np.array(v[:3]) * 0.3  # a non-trivial surface integral
    delta = lumped_disturbance(p, eta, nu, d)
    integral = ctrl.integral.copy()
    tau = ctrl.compute(0.0, eta, nu, ref, delta)
    s = ctrl.internals["s"]
    rot = rotation(eta[:, 2])
    # the law's own x_e1 (yaw error wrapped, as the controller has it: a -3e-17 rad error wraps to 0,
    # and sig^theta1 with theta1 < 1 turns that rounding into ~4e-5 of mu)
    e1, _, _ = tracking_errors(eta, nu, ref, wrap_heading=ctrl.wrap_heading)
    e2 = np.einsum("nij,nj->ni", rot, nu) - ref[:, 1]
    np.testing.assert_allclose(s, e2 + g.k_s * integral, atol=_ATOL_IDENTITY)
    mus = mu(e1, g.a1, g.a2, g.a3, g.theta1, g.theta2) + mu(e2, g.b1, g.b2, g.b3, g.theta3, g.theta4)
    s_dot = _eta_ddot(p, eta, nu, tau, d) - ref[:, 2] + g.k_s * mus
    r = g.m / g.n
    law = -g.l0 * s - g.l1 * sig(s, 2 - r) - g.l2 * sig(s, r)
    np.testing.assert_allclose(s_dot, law, atol=_ATOL_IDENTITY * max(1, np.abs(tau).max()))
    # the printed map tau = M~ R a = R M R^T R a (eq. 30 as printed) is not the inverse
    m_tilde = rot @ mass_matrix(p) @ np.swapaxes(rot, -1, -2)
    a = np.einsum("nji,nj->ni", rot, np.linalg.solve(mass_matrix(p), tau[..., None])[..., 0])
    printed = np.einsum("nij,njk,nk->ni", m_tilde, rot, np.einsum("nij,nj->ni", rot, a))
    if abs(eta[0, 2]) > 0.1 and np.abs(tau).max() > 1.0:
        assert not np.allclose(printed, tau, rtol=1e-3)


@settings(max_examples=30, deadline=None)
@given(_vals)
def test_backstepping_lyapunov_derivative(v):
    """V = (|z1|^2 + |z2|^2)/2 has V' = -k1 |z1|^2 - k2 |z2|^2 with exact Delta_hat."""
    p = fleet(1)
    eta, nu, ref, d = _state(v)
    ctrl = make_controller({"kind": "backstepping"}, dt=0.01, params=p, n=1)
    g = ctrl.gains
    tau = ctrl.compute(0.0, eta, nu, ref, lumped_disturbance(p, eta, nu, d))
    z1 = eta - ref[:, 0]
    e2 = np.einsum("nij,nj->ni", rotation(eta[:, 2]), nu) - ref[:, 1]
    z2 = e2 + g.k1 * z1
    e2_dot = _eta_ddot(p, eta, nu, tau, d) - ref[:, 2]
    v_dot = (z1 * e2).sum() + (z2 * (e2_dot + g.k1 * e2)).sum()
    assert v_dot == pytest.approx(-g.k1 * (z1 ** 2).sum() - g.k2 * (z2 ** 2).sum(), abs=1e-8)


@settings(max_examples=30, deadline=None)
@given(_vals)
def test_tsm_surface_is_attractive(v):
    """Feng et al.'s NTSM: with exact Delta_hat, s s' <= 0 on every axis (s' = (p/(q beta))
    |x_e2|^(p/q - 1) (-k_lin s - k_sw sat(s/phi)))."""
    p = fleet(1)
    eta, nu, ref, d = _state(v)
    ctrl = make_controller({"kind": "tsm"}, dt=0.01, params=p, n=1)
    g = ctrl.gains
    tau = ctrl.compute(0.0, eta, nu, ref, lumped_disturbance(p, eta, nu, d))
    e2 = np.einsum("nij,nj->ni", rotation(eta[:, 2]), nu) - ref[:, 1]
    e2_dot = _eta_ddot(p, eta, nu, tau, d) - ref[:, 2]
    s = ctrl.internals["s"]
    s_dot = e2 + (g.p / (g.q * g.beta)) * np.abs(e2) ** (g.p / g.q - 1) * e2_dot
    assert np.all(s * s_dot <= 1e-9)


_TRACK_FINAL_TOL = {"ftfism": 1e-3, "backstepping": 0.05, "tsm": 0.05, "pid": 0.05}  # [m] at 20 s


@pytest.mark.parametrize("kind", ["ftfism", "backstepping", "tsm", "pid"])
def test_each_law_tracks_td2_under_d_leader_with_the_default_ftdo(kind):
    """Real plant, d_leader, T_D2 from Table 5's USV start [0, 2, 0] (dt = 20 ms, 20 s)."""
    p, dt = fleet(1), 0.02
    ctrl = make_controller({"kind": kind}, dt=dt, params=p, n=1)
    obs = make_observer({"kind": "ftdo"}, dt=dt, params=p, n=1)
    run = simulate(ctrl, obs, [PaperTD2()], params=p, eta0=[[0.0, 2.0, 0.0]], disturbances=[paper_leader()],
                   t_end=20.0, dt=dt)
    final = np.linalg.norm(run["eta"][-1, 0, :2] - run["eta_d"][-1, 0, :2])
    print(f"{kind}: |p - p_d| at 20 s = {final:.2e} m, peak |tau| = {np.abs(run['tau']).max(0)[0].round(1)}")
    assert final < _TRACK_FINAL_TOL[kind]


def test_saturation_bounds_every_axis():
    p, dt = fleet(1), 0.02
    limit = np.array([5.0, 3.0, 1.0])
    ctrl = make_controller({"kind": "ftfism", "tau_max": limit.tolist()}, dt=dt, params=p, n=1)
    run = simulate(ctrl, make_observer({"kind": "none"}, dt=dt, params=p, n=1), [PaperTD1()], params=p,
                   eta0=[[0.0, 10.0, 0.0]], t_end=4.0, dt=dt)
    assert np.all(np.abs(run["tau"]) <= limit + 1e-12)
    assert np.any(np.isclose(np.abs(run["tau"][:, 0]), limit))  # the limit is actually hit


@pytest.mark.parametrize("kind", ["ftfism", "backstepping", "tsm", "pid"])
def test_fleet_equals_single_vessels_and_reset_restarts(kind):
    rng = np.random.default_rng(2)
    n = 3
    eta, nu = rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
    ref = rng.normal(size=(n, 3, 3))
    dh = rng.normal(size=(n, 3))
    big = make_controller({"kind": kind}, dt=0.01, params=fleet(n), n=n)
    big.reset(0.0, eta, nu, ref)
    first = [big.compute(0.01 * k, eta, nu, ref, dh).copy() for k in range(3)]
    big.reset(0.0, eta, nu, ref)
    again = [big.compute(0.01 * k, eta, nu, ref, dh).copy() for k in range(3)]
    np.testing.assert_array_equal(first, again)
    for i in range(n):
        one = make_controller({"kind": kind}, dt=0.01, params=fleet(1), n=1)
        sl = slice(i, i + 1)
        one.reset(0.0, eta[sl], nu[sl], ref[sl])
        for k in range(3):
            np.testing.assert_allclose(one.compute(0.01 * k, eta[sl], nu[sl], ref[sl], dh[sl])[0], first[k][i],
                                       rtol=1e-13, atol=1e-12)


def test_sliding_initialisation_starts_on_the_surface():
    p = fleet(1)
    eta, nu = np.array([[3.0, -1.0, 0.2]]), np.array([[0.5, 0.1, 0.05]])
    ref = PaperTD1().sample(0.0)[None]
    ctrl = make_controller({"kind": "ftfism", "integral_init": "sliding"}, dt=0.01, params=p, n=1)
    ctrl.reset(0.0, eta, nu, ref)
    ctrl.compute(0.0, eta, nu, ref, np.zeros((1, 3)))
    np.testing.assert_allclose(ctrl.internals["s"], 0.0, atol=1e-15)


def test_open_loop_and_table2_preset():
    p = fleet(2)
    ctrl = make_controller({"kind": "open_loop", "tau": [1.0, 0.0, -0.5]}, dt=0.01, params=p, n=2)
    np.testing.assert_array_equal(ctrl.compute(0, None, None, None, None), [[1.0, 0.0, -0.5]] * 2)
    g = FTFISMGains.paper()
    assert (g.k_s, g.a1, g.b3, g.theta1, g.theta2, g.l0, g.l1, g.l2, g.m, g.n) == (1, 4, 4, 0.3, 1.3, 0.1, 0.7, 0.5, 5, 7)


@pytest.mark.parametrize("spec, match", [
    ({"kind": "lqr"}, r"controller.kind = 'lqr': unknown controller kind; expected one of "
                      + ", ".join(CONTROLLERS.names())),
    ({"kind": "ftfism", "m": 4}, r"controller.m = 4: expected an odd integer > 0"),
    ({"kind": "ftfism", "m": 9}, r"controller.m = 9: expected an odd integer < n = 7"),
    ({"kind": "ftfism", "theta2": 0.9}, r"controller.theta2 = 0.9: expected a number > 1 and < 2"),
    ({"kind": "ftfism", "gain": 1.0}, r"controller.gain: unknown key"),
    ({"kind": "tsm", "p": 7}, r"controller.p = 7: expected an odd integer < 2 q = 6"),
    ({"kind": "backstepping", "k1": 0.0}, r"controller.k1 = 0.0: expected a number > 0"),
    ({"kind": "pid", "tau_max": [1.0, -1.0, 1.0]}, r"controller.tau_max\[1\] = -1.0"),
    ({"kind": "open_loop"}, r"controller.tau: missing"),
])
def test_bad_specs_quote_the_value(spec, match):
    """The shim's errors (more cases, with the whole key path, in test_law_specs.py)."""
    with pytest.raises(SpecError, match=match):
        make_controller(spec, dt=0.01, params=fleet(1), n=1)


def test_compiled_ftfism_matches_the_numpy_form():
    rng = np.random.default_rng(3)
    n = 4
    a = make_controller({"kind": "ftfism"}, dt=0.01, params=fleet(n), n=n)
    b = make_controller({"kind": "ftfism"}, dt=0.01, params=fleet(n), n=n)
    eta, nu, ref = 3 * rng.normal(size=(n, 3)), rng.normal(size=(n, 3)), rng.normal(size=(n, 3, 3))
    a.reset(0.0, eta, nu, ref)
    b.reset(0.0, eta, nu, ref)
    for k in range(20):
        dh = rng.normal(size=(n, 3))
        tau_a, tau_b = a.compute(0.0, eta, nu, ref, dh), b.compute_numpy(0.0, eta, nu, ref, dh)
        np.testing.assert_allclose(tau_a, tau_b, rtol=1e-12, atol=1e-10)  # pow() rounding only
        np.testing.assert_allclose(a.integral, b.integral, rtol=1e-12, atol=1e-14)
        eta = eta + 0.05 * rng.normal(size=(n, 3))


def test_ftfism_chatters_in_discrete_time():
    """The theta1 = theta3 = 0.3 terms (infinite slope at 0) make the sampled FTFISM-TTC chatter:
    with no observer, T_D1, d_leader, dt = 10 ms, the total variation of tau between 4 and 8 s
    is ~2e3 N/s against ~50 N/s for backstepping (and it barely falls with dt: ~2e3 N/s at
    2 ms). Reported, not fixed: it is the paper's law."""
    p, dt = fleet(1), 0.01
    rate = {}
    for kind in ("ftfism", "backstepping"):
        ctrl = make_controller({"kind": kind}, dt=dt, params=p, n=1)
        run = simulate(ctrl, make_observer({"kind": "none"}, dt=dt, params=p, n=1), [PaperTD1()], params=p,
                       eta0=[[0.0, 2.0, 2.0]], disturbances=[paper_leader()], t_end=8.0, dt=dt)
        late = run["t"] >= 4.0
        rate[kind] = np.abs(np.diff(run["tau"][late, 0], axis=0)).sum(0) / 4.0
    print("total variation rate of tau [N/s]:", {k: v.round(0).tolist() for k, v in rate.items()})
    assert np.all(rate["ftfism"][:2] > 10 * rate["backstepping"][:2])


def test_conditional_anti_windup_keeps_the_surface_bounded_under_saturation():
    """CyberShip II's actuator limits (3.9 N, 0.17 N, 0.6 N m) on a 5 m circle at 0.3 m/s:
    the paper's law winds its integral up (max |S| ~ 190 by 25 s, 390 by 40 s, error 2.9 m at
    40 s and growing); conditional integration keeps |S| < 1 and the error ~1 m (dt = 20 ms)."""
    p, dt = fleet(1), 0.02
    out = {}
    for mode in ("none", "conditional"):
        ctrl = make_controller({"kind": "ftfism", "tau_max": [3.9, 0.17, 0.6], "anti_windup": mode},
                               dt=dt, params=p, n=1)
        run = simulate(ctrl, make_observer({"kind": "ftdo"}, dt=dt, params=p, n=1), [Circle(radius=5, speed=0.3)],
                       params=p, eta0=[[5.0, -1.0, 1.57]], t_end=25.0, dt=dt, record_every=10)
        out[mode] = (np.abs(run["s"]).max(), np.linalg.norm(run["eta"][-1, 0, :2] - run["eta_d"][-1, 0, :2]))
    print("max |S|, final |p - p_d| [m]:", {k: (round(a, 2), round(b, 3)) for k, (a, b) in out.items()})
    assert out["none"][0] > 100 and out["conditional"][0] < 1.0
    assert out["conditional"][1] < 1.2


_RTOL_KERNEL = _ATOL_KERNEL = 1e-12  # compiled vs numpy: same operations, summation order of M R^T a only
_TAU_LIMIT = [5.0, 3.0, 1.0]  # [N, N, N m], small enough that random states saturate some axes


def _random_inputs(rng, n, steps):
    """Random states with headings up to ~ +-30 rad so the yaw error wraps (ref heading unwrapped)."""
    eta = rng.normal(size=(steps, n, 3)) * [3.0, 3.0, 10.0]
    nu = rng.normal(size=(steps, n, 3))
    ref = rng.normal(size=(steps, n, 3, 3))
    ref[:, :, 0, 2] = 10.0 * rng.normal(size=(steps, n))
    return eta, nu, ref, rng.normal(size=(steps, n, 3))


@pytest.mark.parametrize("tau_max", [None, _TAU_LIMIT])
@pytest.mark.parametrize("n", [1, 7])
@pytest.mark.parametrize("kind", ["backstepping", "tsm", "pid"])
def test_compiled_laws_match_the_numpy_form(kind, n, tau_max):
    spec = {"kind": kind} if tau_max is None else {"kind": kind, "tau_max": tau_max}
    a, b = (make_controller(spec, dt=0.01, params=fleet(n), n=n) for _ in range(2))
    eta, nu, ref, dh = _random_inputs(np.random.default_rng(5), n, 20)
    a.reset(0.0, eta[0], nu[0], ref[0])
    b.reset(0.0, eta[0], nu[0], ref[0])
    wrapped = saturated = False
    for k in range(20):
        tau_a = a.compute(0.01 * k, eta[k], nu[k], ref[k], dh[k]).copy()
        tau_b = b.compute_numpy(0.01 * k, eta[k], nu[k], ref[k], dh[k])
        np.testing.assert_allclose(tau_a, tau_b, rtol=_RTOL_KERNEL, atol=_ATOL_KERNEL)
        for name in a.internals:
            np.testing.assert_allclose(a.internals[name], b.internals[name], rtol=_RTOL_KERNEL, atol=_ATOL_KERNEL)
        wrapped |= bool(np.any(np.abs(eta[k, :, 2] - ref[k, :, 0, 2]) > np.pi))
        saturated |= tau_max is not None and bool(np.any(np.abs(tau_a) == _TAU_LIMIT))
    assert wrapped and (saturated or tau_max is None)


def test_compiled_laws_accept_lists_and_broadcast_rows():
    """Inputs that are not (n, 3) float arrays take the converting path: same numbers."""
    a, b = (make_controller({"kind": "pid"}, dt=0.01, params=fleet(2), n=2) for _ in range(2))
    eta, nu, ref, dh = _random_inputs(np.random.default_rng(6), 2, 1)
    tau_a = a.compute(0.0, eta[0].tolist(), nu[0], ref[0], dh[0, 0]).copy()
    np.testing.assert_array_equal(tau_a, b.compute(0.0, eta[0], nu[0], ref[0], np.tile(dh[0, 0], (2, 1))))
    with pytest.raises(ValueError, match="broadcast"):
        a.compute(0.0, eta[0, :1].repeat(3, 0), nu[0], ref[0], dh[0])


@numba.njit
def _run_compiled_controller(kernel, state, eta, nu, ref, delta_hat, dt, tau_out):
    """A compiled loop driving a law through its kernel_spec (the lead's simulation-loop hook)."""
    for k in range(eta.shape[0]):
        kernel(eta[k], nu[k], ref[k], delta_hat[k], dt, tau_out[k], *state)


@pytest.mark.parametrize("n", [1, 7])
@pytest.mark.parametrize("spec", [{"kind": "ftfism"},
                                  {"kind": "ftfism", "tau_max": _TAU_LIMIT, "anti_windup": "conditional"},
                                  {"kind": "backstepping"}, {"kind": "tsm", "tau_max": _TAU_LIMIT},
                                  {"kind": "pid"}, {"kind": "pid", "tau_max": _TAU_LIMIT, "feedforward": False},
                                  {"kind": "open_loop", "tau": [9.0, -0.5, 0.2], "tau_max": _TAU_LIMIT}],
                         ids=lambda s: "-".join(str(v) for v in s.values() if not isinstance(v, list)))
def test_kernel_spec_from_compiled_code_equals_compute(spec, n):
    """50 steps through ``kernel(eta, nu, ref, delta_hat, dt, tau_out, *state)`` called inside
    an njit loop give bit for bit the taus and internal state of 50 ``compute`` calls."""
    steps = 50
    a, b = (make_controller(spec, dt=0.01, params=fleet(n), n=n) for _ in range(2))
    if not hasattr(b, "kernel_spec"):
        pytest.skip(f"{type(b).__name__} has no kernel_spec yet")
    kernel, state = b.kernel_spec()
    eta, nu, ref, dh = _random_inputs(np.random.default_rng(7), n, steps)
    a.reset(0.0, eta[0], nu[0], ref[0])
    b.reset(0.0, eta[0], nu[0], ref[0])
    expected = np.array([a.compute(0.01 * k, eta[k], nu[k], ref[k], dh[k]).copy() for k in range(steps)])
    got = np.zeros((steps, n, 3))
    _run_compiled_controller(kernel, state, eta, nu, ref, dh, b.dt, got)
    np.testing.assert_array_equal(got, expected)
    for name in a.internals:
        np.testing.assert_array_equal(b.internals[name], a.internals[name])
    if "tau_max" in spec:
        assert np.all(np.abs(got) <= _TAU_LIMIT) and np.any(np.abs(got) == _TAU_LIMIT)
