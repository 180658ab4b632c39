"""Disturbance observers: the lumped disturbance, convergence, the paper's vs default gains."""
import numba
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from closed_loop import fleet, simulate
from kinds import make_controller
from usv_mj.environment.analytic import constant, paper_leader
from usv_mj.guidance import Line, PaperTD1
from usv_mj.hydrodynamics import acceleration, mass_matrix, rotation
from usv_mj.observers import FTDOGains, lumped_disturbance
from kinds import OBSERVER_KINDS, make_observer
from usv_mj.specs import SpecError

# The default ftdo's RMS on d_leader and the paper gains' lag: tests/test_reproduction_claims.py
# (tolerances within ~2-3x of the measured 0.00836 and 0.645).

_finite = st.floats(-2.0, 2.0)


@settings(max_examples=50, deadline=None)
@given(st.lists(_finite, min_size=12, max_size=12))
def test_lumped_disturbance_is_eta_ddot_minus_the_input_part(v):
    """Delta = eta'' - R M^-1 tau, with eta'' = R S(r) nu + R nu' from the plant (eq. 15)."""
    p = fleet(1)
    eta = np.array([[v[0], v[1], 3 * v[2]]])
    nu, tau, d = np.array([v[3:6]]), 20 * np.array([v[6:9]]), np.array(v[9:12])
    rot = rotation(eta[:, 2])
    delta_body = np.einsum("nij,nkj,k->ni", mass_matrix(p), rot, d)  # M R^T d (eq. 6)
    nu_dot = acceleration(p, nu, tau, delta_body)
    r = nu[:, 2]
    s_nu = np.stack([-r * nu[:, 1], r * nu[:, 0], 0 * r], -1)
    eta_ddot = np.einsum("nij,nj->ni", rot, s_nu + nu_dot)
    input_part = np.einsum("nij,nj->ni", rot, np.linalg.solve(mass_matrix(p), tau[..., None])[..., 0])
    np.testing.assert_allclose(lumped_disturbance(p, eta, nu, d), eta_ddot - input_part, atol=1e-10)


def _open_loop_run(kind, t_end=10.0, dt=0.02):
    p = fleet(1)
    ctrl = make_controller({"kind": "open_loop", "tau": [3.0, 0.5, 0.2]}, dt=dt, params=p, n=1)
    obs = make_observer({"kind": kind}, dt=dt, params=p, n=1)
    return simulate(ctrl, obs, [Line()], params=p, eta0=[[0, 0, 0]],
                    disturbances=[constant([0.1, -0.05, 0.02])], t_end=t_end, dt=dt)


# ftdo_oracle: tests/test_reproduction_claims.py pins it at 1e-5 (measured 1.71e-6).
@pytest.mark.parametrize("kind, tol", [("ftdo", 5e-3), ("eso", 2e-2)])
def test_observers_converge_on_a_manoeuvring_hull(kind, tol):
    """Open-loop turn under a constant world-frame disturbance: Delta varies (Coriolis,
    damping, rotation); after 5 s the estimate is within ``tol`` [m/s^2] (dt = 20 ms). The
    linear ESO (omega0 = 20 rad/s) lags a varying Delta by ~2 Delta'/omega0, hence its looser tol."""
    run = _open_loop_run(kind)
    late = run["t"] > 5.0
    err = np.abs(run["delta"] - run["delta_hat"])[late].max()
    assert err < tol, f"{kind}: max |Delta - Delta_hat| after 5 s = {err:.2e}"


def test_none_returns_zero():
    run = _open_loop_run("none", t_end=1.0)
    np.testing.assert_array_equal(run["delta_hat"], 0.0)


def test_update_is_deterministic_and_reset_restarts():
    p = fleet(2)
    obs = make_observer({"kind": "ftdo"}, dt=0.01, params=p, n=2)
    rng = np.random.default_rng(0)
    data = [(rng.normal(size=(2, 3)), rng.normal(size=(2, 3)), rng.normal(size=(2, 3))) for _ in range(50)]

    def run():
        obs.reset(0.0, data[0][0], data[0][1])
        return np.array([obs.update(0.01 * (k + 1), *d).copy() for k, d in enumerate(data)])

    np.testing.assert_array_equal(run(), run())


def test_fleet_update_equals_per_vessel_updates():
    rng = np.random.default_rng(1)
    n = 3
    data = [(rng.normal(size=(n, 3)), rng.normal(size=(n, 3)), 10 * rng.normal(size=(n, 3))) for _ in range(30)]
    big = make_observer({"kind": "ftdo"}, dt=0.01, params=fleet(n), n=n)
    big.reset(0.0, data[0][0], data[0][1])
    out = np.array([big.update(0.0, *d).copy() for d in data])
    for i in range(n):
        one = make_observer({"kind": "ftdo"}, dt=0.01, params=fleet(1), n=1)
        one.reset(0.0, data[0][0][i:i + 1], data[0][1][i:i + 1])
        single = np.array([one.update(0.0, *(a[i:i + 1] for a in d)).copy() for d in data])
        np.testing.assert_allclose(out[:, i], single[:, 0], rtol=1e-13, atol=1e-13)


def test_paper_preset_quotes_table2():
    g = FTDOGains.paper()
    assert (g.lam, g.alpha1, g.alpha2, g.alpha3, g.beta1, g.beta2) == (1.0, 0.15, 0.15, 0.15, 0.85, 1.15)
    assert g.gamma1 == g.gamma2 == g.gamma3 == 0.0


def test_oracle_refuses_to_run_without_the_truth():
    obs = make_observer({"kind": "ftdo_oracle"}, dt=0.01, params=fleet(1), n=1)
    z = np.zeros((1, 3))
    obs.reset(0.0, z, z)
    with pytest.raises(RuntimeError, match="set_truth"):
        obs.update(0.01, z, z, z)


@pytest.mark.parametrize("spec, match", [
    ({"kind": "kalman"}, r"observer.kind = 'kalman': unknown observer kind; expected one of "
                         + ", ".join(OBSERVER_KINDS)),
    ({"kind": "ftdo", "alpha": 1.0}, r"observer.alpha: unknown key"),
    ({"kind": "ftdo", "beta1": 1.2}, r"observer.beta1 = 1.2: expected a number > 0.5 and < 1"),
    ({"kind": "ftdo_paper", "alpha1": -0.1}, r"observer.alpha1 = -0.1: expected a number > 0"),
    ({"kind": "eso", "omega0": 0.0}, r"observer.omega0 = 0.0: expected a number > 0"),
    ({"kind": "none", "lam": 1.0}, r"observer.lam: unknown key"),
])
def test_bad_specs_quote_the_value(spec, match):
    """The shim's errors (more cases, with the whole key path, in test_law_specs.py)."""
    with pytest.raises(SpecError, match=match):
        make_observer(spec, dt=0.01, params=fleet(1), n=1)


@pytest.mark.slow
@pytest.mark.parametrize("kind, converges", [("none", True), ("ftdo", True), ("ftdo_paper", False)])
def test_far_start(kind, converges):
    """Start ~100 m from T_D1 (eta0 = [70, -70, 0]), ideal actuators, d_leader, dt = 1 ms.
    Measured at 10 s: none 0.064 m, default ftdo 0.002 m; paper gains 74 m (the lagging
    estimate, off by up to 8e3 m/s^2 while the hull does ~80 m/s, pushes the loop away)."""
    p, dt = fleet(1), 1e-3
    ctrl = make_controller({"kind": "ftfism"}, dt=dt, params=p, n=1)
    obs = make_observer({"kind": kind}, dt=dt, params=p, n=1)
    run = simulate(ctrl, obs, [PaperTD1()], params=p, eta0=[[70.0, -70.0, 0.0]], disturbances=[paper_leader()],
                   t_end=10.0, dt=dt, record_every=100)
    final = np.linalg.norm(run["eta"][-1, 0, :2] - run["eta_d"][-1, 0, :2])
    print(f"far start, {kind}: |p - p_d| at 10 s = {final:.4g} m")
    assert (final < 0.1) == converges


@pytest.mark.parametrize("kind", ["ftdo", "ftdo_paper"])
def test_compiled_ftdo_matches_the_numpy_form(kind):
    rng = np.random.default_rng(4)
    n = 4
    a, b = (make_observer({"kind": kind, "phi_tilde0": 0.5}, dt=0.01, params=fleet(n), n=n) for _ in range(2))
    eta, nu = rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
    a.reset(0.0, eta, nu)
    b.reset(0.0, eta, nu)
    for _ in range(200):
        eta, nu = eta + 0.01 * rng.normal(size=(n, 3)), nu + 0.01 * rng.normal(size=(n, 3))
        tau = 5 * rng.normal(size=(n, 3))
        np.testing.assert_allclose(a.update(0.0, eta, nu, tau), b.update_numpy(0.0, eta, nu, tau),
                                   rtol=1e-12, atol=1e-12)


_RTOL_KERNEL = _ATOL_KERNEL = 1e-12  # compiled vs numpy: same operations, summation order of M^-1 tau only
_STEPS = 50


def _observer_inputs(rng, n, steps):
    """A random walk of the measured state (headings crossing +-pi) and random applied forces."""
    eta = np.cumsum(0.05 * rng.normal(size=(steps, n, 3)), axis=0) + [0.0, 0.0, 3.0]
    nu = np.cumsum(0.05 * rng.normal(size=(steps, n, 3)), axis=0)
    return eta, nu, 5.0 * rng.normal(size=(steps, n, 3)), rng.normal(size=(steps, n, 3))


def _step(obs, eta, nu, tau, truth, numpy=False):
    if hasattr(obs, "set_truth"):
        obs.set_truth(truth)
    return (obs.update_numpy if numpy else obs.update)(0.0, eta, nu, tau).copy()


@pytest.mark.parametrize("n", [1, 7])
@pytest.mark.parametrize("kind", ["ftdo", "ftdo_paper", "ftdo_oracle", "eso"])
def test_compiled_observers_match_the_numpy_form(kind, n):
    a, b = (make_observer({"kind": kind}, dt=0.01, params=fleet(n), n=n) for _ in range(2))
    eta, nu, tau, truth = _observer_inputs(np.random.default_rng(8), n, _STEPS)
    a.reset(0.0, eta[0], nu[0])
    b.reset(0.0, eta[0], nu[0])
    for k in range(1, _STEPS):
        np.testing.assert_allclose(_step(a, eta[k], nu[k], tau[k], truth[k]),
                                   _step(b, eta[k], nu[k], tau[k], truth[k], numpy=True),
                                   rtol=_RTOL_KERNEL, atol=_ATOL_KERNEL)
        for name in a.internals:
            np.testing.assert_allclose(a.internals[name], b.internals[name], rtol=_RTOL_KERNEL, atol=_ATOL_KERNEL)


@numba.njit
def _run_compiled_observer(kernel, state, eta, nu, tau, dt, delta_hat_out):
    for k in range(eta.shape[0]):
        kernel(eta[k], nu[k], tau[k], dt, delta_hat_out[k], *state)


@numba.njit
def _run_compiled_oracle(kernel, state, eta, nu, tau, truth, dt, delta_hat_out):
    for k in range(eta.shape[0]):
        state[7][:] = truth[k]  # what set_truth does: delta_true is state[7]
        kernel(eta[k], nu[k], tau[k], dt, delta_hat_out[k], *state)


@pytest.mark.parametrize("n", [1, 7])
@pytest.mark.parametrize("kind", OBSERVER_KINDS)
def test_kernel_spec_from_compiled_code_equals_update(kind, n):
    """50 steps through ``kernel(eta, nu, tau_applied, dt, delta_hat_out, *state)`` inside an
    njit loop give bit for bit the estimates and internal state of 50 ``update`` calls."""
    a, b = (make_observer({"kind": kind}, dt=0.01, params=fleet(n), n=n) for _ in range(2))
    eta, nu, tau, truth = _observer_inputs(np.random.default_rng(9), n, _STEPS + 1)
    a.reset(0.0, eta[0], nu[0])
    b.reset(0.0, eta[0], nu[0])
    if kind == "none":  # a non-zero held estimate shows the copy into delta_hat_out
        a.delta_hat[:] = b.delta_hat[:] = truth[0]
    expected = np.array([_step(a, eta[k], nu[k], tau[k], truth[k]) for k in range(1, _STEPS + 1)])
    kernel, state = b.kernel_spec()
    got = np.zeros((_STEPS, n, 3))
    if kind == "ftdo_oracle":
        _run_compiled_oracle(kernel, state, eta[1:], nu[1:], tau[1:], truth[1:], b.dt, got)
    else:
        _run_compiled_observer(kernel, state, eta[1:], nu[1:], tau[1:], b.dt, got)
    np.testing.assert_array_equal(got, expected)
    np.testing.assert_array_equal(b.delta_hat, a.delta_hat)
    for name in a.internals:
        np.testing.assert_array_equal(b.internals[name], a.internals[name])
