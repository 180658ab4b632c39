"""Actuation: configuration matrix, exact and saturated allocation, propeller dynamics, factory."""
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.optimize import lsq_linear

from usv_mj import vessels
from usv_mj.actuation import PropellerDynamics, ThrustAllocator, configuration_matrix
from usv_mj.registry import ACTUATORS
from usv_mj.specs import SpecError

_ATOL_TAU = 1e-9        # [N, N m] exact allocation: a 3x3 solve, round-off only
_ATOL_COST = 1e-10      # [N^2] our optimum vs scipy's BVLS (tol 1e-14)
_RTOL_STEP = 1e-12      # first-order step response vs its closed form, exact discretization

CS2 = vessels.get("cybership2")
LAYOUT = CS2.layout()
UNDER = CS2.layout("underactuated")


def make_actuation(table, n=1, where="actuators"):
    return ACTUATORS.build(ACTUATORS.parse(table, where), vessel=CS2, n=n)


def test_cybership2_configuration_matrix():
    B = configuration_matrix(LAYOUT)
    np.testing.assert_allclose(B, [[1, 1, 0], [0, 0, 1], [-0.078, 0.078, 0.466]], rtol=0, atol=1e-15)
    np.testing.assert_allclose(LAYOUT.f_max, [3.65034e-3 * 33 ** 2] * 2 + [1.56822e-4 * 33 ** 2], rtol=1e-12)
    np.testing.assert_allclose(LAYOUT.f_min, [-5.10256e-3 * 33 ** 2] * 2 + [-1.56822e-4 * 33 ** 2], rtol=1e-12)
    np.testing.assert_allclose(LAYOUT.yaw, [0.0, 0.0, math.pi / 2], atol=1e-15)
    assert LAYOUT.names == ("port", "stbd", "bow")


@settings(max_examples=200, deadline=None)
@given(st.tuples(*[st.floats(0.0, 1.0)] * 3))
def test_allocation_reproduces_every_feasible_force_exactly(u):
    f = LAYOUT.f_min + np.array(u) * (LAYOUT.f_max - LAYOUT.f_min)
    tau = configuration_matrix(LAYOUT) @ f
    got = ThrustAllocator(LAYOUT).allocate(tau[None])[0]
    np.testing.assert_allclose(configuration_matrix(LAYOUT) @ got, tau, rtol=0, atol=_ATOL_TAU)
    np.testing.assert_allclose(got, f, rtol=0, atol=1e-7)          # B invertible: the unique solution


@settings(max_examples=100, deadline=None)
@given(st.tuples(st.floats(0.0, 1.0), st.floats(0.0, 1.0)))
def test_underactuated_allocation_reproduces_surge_and_yaw(u):
    f = UNDER.f_min + np.array(u) * (UNDER.f_max - UNDER.f_min)
    tau = configuration_matrix(UNDER) @ f
    assert tau[1] == 0.0
    got = ThrustAllocator(UNDER).allocate(tau[None])[0]
    np.testing.assert_allclose(configuration_matrix(UNDER) @ got, tau, rtol=0, atol=_ATOL_TAU)


@pytest.mark.parametrize("layout, weights", [(LAYOUT, (1, 1, 1)), (LAYOUT, (1, 3, 10)), (UNDER, (1, 1, 1))])
def test_saturated_allocation_is_the_constrained_optimum(layout, weights):
    rng = np.random.default_rng(4)
    tau = rng.uniform(-1, 1, (300, 3)) * [12.0, 1.0, 2.0]        # most of these are infeasible
    alloc = ThrustAllocator(layout, weights)
    f = alloc.allocate(tau)
    assert np.all(f >= layout.f_min) and np.all(f <= layout.f_max)
    A = np.asarray(weights, float)[:, None] * configuration_matrix(layout)
    cost = np.sum((f @ A.T - tau * weights) ** 2, axis=1)
    ref = np.array([np.sum((A @ lsq_linear(A, t * weights, bounds=(layout.f_min, layout.f_max),
                                           method="bvls", tol=1e-14).x - t * weights) ** 2) for t in tau])
    assert np.max(cost - ref) < _ATOL_COST
    assert np.mean(cost > 1e-6) > 0.5                            # the test did exercise saturation


def test_saturated_allocation_beats_a_brute_force_grid():
    tau = np.array([[9.0, 0.5, -1.0], [-15.0, 0.0, 0.3], [2.0, -0.4, 0.05]])
    f = ThrustAllocator(LAYOUT).allocate(tau)
    B = configuration_matrix(LAYOUT)
    grid = np.stack(np.meshgrid(*[np.linspace(lo, hi, 61) for lo, hi in zip(LAYOUT.f_min, LAYOUT.f_max)],
                                indexing="ij"), -1).reshape(-1, 3)
    for t, fi in zip(tau, f):
        assert np.sum((B @ fi - t) ** 2) <= np.min(np.sum((grid @ B.T - t) ** 2, axis=1)) + 1e-12


def test_propeller_step_response_is_first_order():
    layout = LAYOUT.replace(time_constant=0.2, rate_limit=1e6)
    dyn = PropellerDynamics(layout, n=2)
    f_cmd = np.array([[2.0, -3.0, 0.1], [0.5, 0.5, -0.1]])
    n_cmd = layout.speed(f_cmd)
    dt, steps = 0.01, 100
    for i in range(1, steps + 1):
        f = dyn.step(f_cmd, dt)
    expected_n = n_cmd * (1 - math.exp(-steps * dt / 0.2))
    np.testing.assert_allclose(dyn.shaft_speed, expected_n, rtol=_RTOL_STEP * steps)
    np.testing.assert_allclose(f, layout.thrust(expected_n), rtol=_RTOL_STEP * steps)


def test_propeller_rate_limit_and_saturation():
    layout = LAYOUT.replace(time_constant=0.05, rate_limit=50.0)
    dyn = PropellerDynamics(layout, n=1)
    dyn.step(np.array([[100.0, -100.0, 0.0]]), 0.1)                # far beyond the limits
    np.testing.assert_allclose(dyn.shaft_speed, [[5.0, -5.0, 0.0]], rtol=1e-12)  # 50 rev/s^2 * 0.1 s
    for _ in range(100):
        f = dyn.step(np.array([[100.0, -100.0, 0.0]]), 0.1)
    np.testing.assert_allclose(f, [[layout.f_max[0], layout.f_min[1], 0.0]], rtol=1e-12)


@settings(max_examples=50, deadline=None)
@given(st.floats(-5.5, 3.9))
def test_thrust_law_inverse_round_trip(f):
    n = LAYOUT.speed(np.array([f, f, 0.1]))
    np.testing.assert_allclose(LAYOUT.thrust(n), [f, f, 0.1], rtol=1e-12, atol=1e-15)


def test_factory_generalized_and_thrusters():
    ideal = make_actuation({"kind": "generalized"}, n=2)
    tau = np.array([[1.0, 2.0, 3.0], [-1.0, 0.0, 0.5]])
    np.testing.assert_array_equal(ideal.step(tau, 0.01), tau)
    act = make_actuation({"kind": "thrusters", "layout": "full", "dynamics": False}, n=2)
    feasible = np.array([[2.0, 0.1, 0.2], [-1.0, -0.05, 0.0]])
    np.testing.assert_allclose(act.step(feasible, 0.01), feasible, rtol=0, atol=_ATOL_TAU)
    assert act.thrust.shape == (2, 3)
    under = make_actuation({"kind": "thrusters", "layout": "underactuated"}, n=1)
    assert under.B.shape == (3, 2)


@pytest.mark.parametrize("spec, match", [
    ({"kind": "azimuth"}, r"actuators\.kind = 'azimuth': unknown actuator kind; expected one of generalized, propellers, thrusters"),
    ({"kind": "thrusters", "time_constant": -1}, r"actuators\.time_constant = -1: expected a number > 0"),
    ({"kind": "thrusters", "time_constant": "slow"}, r"actuators\.time_constant = 'slow': expected a number > 0"),
    ({"kind": "thrusters", "tau": 1}, r"actuators\.tau: unknown key; expected one of layout, time_constant"),
    ({"kind": "thrusters", "weights": [1.0, 0.0, 1.0]}, r"actuators\.weights\[1\] = 0.0: expected a number > 0"),
    ({"kind": "thrusters", "dynamics": 1}, r"actuators\.dynamics = 1: expected true or false"),
    ({"kind": "generalized", "limits": [1.0, 2.0]}, r"actuators\.limits = \[1.0, 2.0\]: expected a list of 3 numbers > 0"),
    ({"kind": "generalized", "limits": [1.0, -2.0, 1.0]}, r"actuators\.limits\[1\] = -2.0: expected a number > 0"),
])
def test_spec_errors_name_key_value_and_expectation(spec, match):
    with pytest.raises(SpecError, match=match):
        ACTUATORS.parse(spec, "actuators")


def test_unknown_layout_is_a_key_error_of_the_vessel():
    with pytest.raises(KeyError):
        make_actuation({"kind": "thrusters", "layout": "viknes"})


def test_simulator_drive_uses_the_model_configuration_matrix():
    act = make_actuation({"kind": "thrusters", "dynamics": False})
    bmat = configuration_matrix(LAYOUT).copy()
    bmat[2, 2] = 0.45                                             # bow site placed 16 mm further aft
    drive = act.drive(bmat)
    tau = np.array([1.0, 0.1, 0.2])
    thrust = drive(tau, 0.01)
    assert thrust.shape == (3,)
    np.testing.assert_allclose(bmat @ thrust, tau, rtol=0, atol=_ATOL_TAU)
    np.testing.assert_array_equal(make_actuation({"kind": "generalized"}).drive()(tau, 0.01), tau)
