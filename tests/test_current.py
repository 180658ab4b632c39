"""Current: geometry, Gauss-Markov statistics, determinism, factory errors, and hull drift."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from usv_mj import hydrodynamics as hd
from usv_mj.environment.current import Current, CurrentParams
from kinds import CS2, make_current

_ATOL_VEL = 1e-12          # closed-form velocities, float round-off only
_RTOL_VAR = 0.10           # GM variance from 20 000 samples spaced 0.25 T_c apart (~7 % 3-sigma)
_ATOL_DRIFT = 1e-4         # [m/s] after 300 s; surge decays with (m - X_udot)/-X_u = 36 s: 0.15 e^(-300/36) = 4e-5


def test_constant_current_points_where_the_water_goes():
    cur = make_current({"kind": "current", "speed": 0.1, "direction_deg": 45}, 3, np.random.default_rng(0))
    v = cur.velocity(0.0, np.zeros((3, 2)))
    np.testing.assert_allclose(v, np.tile([0.1 / math.sqrt(2)] * 2, (3, 1)), rtol=0, atol=_ATOL_VEL)
    cur.step(1.0)  # constant: step is a no-op
    np.testing.assert_allclose(cur.velocity(5.0, np.zeros((3, 2))), v, rtol=0, atol=_ATOL_VEL)


def test_linear_field_and_body_frame_velocity():
    cur = make_current({"speed": 0.2, "direction_deg": 0, "gradient": [[0.0, 0.01], [0.01, 0.0]],
                            "origin": [1.0, 0.0]}, 2, np.random.default_rng(0))
    xy = np.array([[1.0, 0.0], [3.0, 10.0]])
    np.testing.assert_allclose(cur.velocity(0.0, xy), [[0.2, 0.0], [0.3, 0.02]], rtol=0, atol=_ATOL_VEL)
    eta = np.array([[1.0, 0.0, math.pi / 2], [1.0, 0.0, math.pi]])
    # Heading +y: a current towards +x is seen from the body as flowing to starboard (-y).
    np.testing.assert_allclose(cur.body_velocity(0.0, eta), [[0.0, -0.2, 0.0], [-0.2, 0.0, 0.0]],
                               rtol=0, atol=_ATOL_VEL)


def _record(cur, dt, steps):
    out = np.empty(steps)
    for i in range(steps):
        cur.step(dt)
        out[i] = cur.speed
    return out


def test_gauss_markov_variance_and_correlation_match_the_process():
    T, sigma, dt = 20.0, 0.02, 5.0
    cur = Current(CurrentParams(speed=0.3, time_constant=T, speed_sigma=sigma), np.random.default_rng(1))
    x = _record(cur, dt, 20_000) - 0.3
    assert abs(x.var() / sigma ** 2 - 1) < _RTOL_VAR
    rho = np.corrcoef(x[:-1], x[1:])[0, 1]
    assert abs(rho - math.exp(-dt / T)) < 0.02          # std of the lag-1 estimate ~ 0.005
    assert abs(x.mean()) < 4 * sigma * math.sqrt(2 * T / dt / x.size) + 1e-4


def test_exact_discretization_variance_is_step_independent():
    T, sigma = 10.0, 0.05
    var = []
    for dt in (0.1, 25.0):
        cur = Current(CurrentParams(speed=0.5, time_constant=T, speed_sigma=sigma), np.random.default_rng(2))
        var.append((_record(cur, dt, 40_000) - 0.5).var())
    # dt = 0.1 s: samples correlated over 100 steps -> 400 effective samples (~ 7 % std).
    assert abs(var[0] / sigma ** 2 - 1) < 0.25 and abs(var[1] / sigma ** 2 - 1) < 0.05


def test_speed_limits_are_respected():
    cur = Current(CurrentParams(speed=0.1, time_constant=5.0, speed_sigma=0.2, speed_limits=(0.0, 0.15)),
                  np.random.default_rng(3))
    s = _record(cur, 1.0, 2000)
    assert s.min() >= 0.0 and s.max() <= 0.15 and s.max() == 0.15 and s.min() == 0.0


def test_same_seed_same_current():
    spec = {"speed": 0.1, "direction_deg": 30, "time_constant": 30.0, "speed_sigma": 0.01,
            "direction_sigma_deg": 5.0}
    runs = []
    for seed in (42, 42, 43):
        cur = make_current(spec, 1, np.random.default_rng(seed))
        record = []
        for _ in range(50):
            cur.step(0.1)
            record.append(cur.velocity(0.0, np.zeros((1, 2))))
        runs.append(np.array(record))
    np.testing.assert_array_equal(runs[0], runs[1])
    assert not np.array_equal(runs[0], runs[2])


@pytest.mark.parametrize("spec, match", [
    ({"speed": -0.1}, r"current\.speed = -0\.1: expected a number >= 0"),
    ({"speed": 0.1, "directon_deg": 3}, r"current\.directon_deg: unknown key; expected one of speed, direction_deg"),
    ({"speed": 0.1, "time_constant": 0}, r"current\.time_constant = 0: expected a number > 0"),
    ({"speed": 0.1, "gradient": [1, 2]}, r"current\.gradient\[0\] = 1: expected a list of 2 finite numbers"),
])
def test_factory_errors_name_key_value_and_expectation(spec, match):
    with pytest.raises(ValueError, match=match):
        make_current(spec, 1, np.random.default_rng(0))


def test_unpowered_hull_drifts_with_the_current():
    """M nu_r' + C(nu_r) nu_r + D(nu_r) nu_r = 0, nu = nu_r + R^T [V_c, 0], eta' = R nu (Fossen 2021,
    Sec. 10.3, irrotational constant current): from rest the hull ends up moving with the water."""
    hull = CS2.hull
    cur = make_current({"speed": 0.15, "direction_deg": 120}, 1, np.random.default_rng(0))

    def rhs(t, x):
        eta, nu_r = x[:3], x[3:]
        nu = nu_r + cur.body_velocity(t, eta[None])[0]
        return np.concatenate([hd.rotation(eta[2]) @ nu, hd.acceleration(hull, nu_r, np.zeros(3))])

    eta0 = np.array([0.0, 0.0, 0.3])
    x0 = np.concatenate([eta0, -cur.body_velocity(0.0, eta0[None])[0]])   # at rest over ground
    sol = solve_ivp(rhs, (0.0, 300.0), x0, rtol=1e-9, atol=1e-12)
    eta, nu_r = sol.y[:3, -1], sol.y[3:, -1]
    ground = hd.rotation(eta[2]) @ (nu_r + cur.body_velocity(0.0, eta[None])[0])
    np.testing.assert_allclose(ground[:2], cur.velocity(0.0, eta[None, :2])[0], rtol=0, atol=_ATOL_DRIFT)
    assert abs(ground[2]) < _ATOL_DRIFT
