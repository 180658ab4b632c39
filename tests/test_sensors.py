"""Sensors: pass-through, latency from the ring buffer, noise and bias statistics, seeds, errors."""
import math

import numpy as np
import pytest

from usv_mj.sensors import SensorParams, Sensors
from kinds import make_sensors

_RTOL_STD = 0.03     # sample std from 20 000 x 4 draws: ~0.4 % std of the estimate, generous margin


def _truth(t):
    eta = np.array([[math.sin(t), 2 * t, 0.1 * t], [t * t, -t, 4.0 + t]])
    nu = np.array([[math.cos(t), 2.0, 0.1], [2 * t, -1.0, 1.0]])
    return eta, nu


def test_perfect_sensors_pass_the_truth_through():
    sensors = make_sensors({}, 2, np.random.default_rng(0))
    for t in np.arange(0.0, 1.0, 0.1):
        eta, nu = _truth(t)
        got = sensors.measure(t, eta, nu)
        np.testing.assert_array_equal(got[0], eta)
        np.testing.assert_array_equal(got[1], nu)


def test_latency_returns_the_sample_that_old():
    sensors = make_sensors({"latency": 0.05}, 2, np.random.default_rng(0))
    dt = 0.01
    for i in range(40):
        t = i * dt
        eta_m, nu_m = sensors.measure(t, *_truth(t))
        delayed = _truth(max(0, i - 5) * dt)                    # oldest sample until 5 steps exist
        np.testing.assert_array_equal(eta_m, delayed[0])
        np.testing.assert_array_equal(nu_m, delayed[1])


def test_white_noise_has_the_stated_sigmas():
    spec = {"gnss_sigma": 0.02, "compass_sigma_deg": 0.5, "gyro_sigma": 0.001, "velocity_sigma": 0.01}
    sensors = make_sensors(spec, 4, np.random.default_rng(1))
    eta, nu = np.zeros((4, 3)), np.zeros((4, 3))
    err = np.array([np.concatenate(sensors.measure(0.01 * i, eta, nu), axis=1) for i in range(20_000)])
    std = err.reshape(-1, 6).std(axis=0)
    np.testing.assert_allclose(std, [0.02, 0.02, math.radians(0.5), 0.01, 0.01, 0.001], rtol=_RTOL_STD)
    assert np.all(np.abs(err.reshape(-1, 6).mean(axis=0)) < 4 * std / math.sqrt(80_000))


def test_bias_random_walk_variance_grows_linearly():
    sigma_b, dt, steps, n = 0.003, 0.1, 400, 2000     # gyro bias [rad/s/sqrt(s)], 40 s, 2000 vessels
    sensors = Sensors(SensorParams(gyro_bias_rw=sigma_b), n, np.random.default_rng(2))
    zeros = np.zeros((n, 3))
    for i in range(steps + 1):
        _, nu_m = sensors.measure(i * dt, zeros, zeros)
    # Var b(T) = sigma_b^2 T; 2000 samples -> 3.2 % std of the variance estimate.
    assert nu_m[:, 2].var() == pytest.approx(sigma_b ** 2 * steps * dt, rel=0.12)
    np.testing.assert_array_equal(nu_m[:, 2], sensors.bias[:, 3])


def test_wrapped_heading_stays_in_range():
    sensors = make_sensors({"wrap_heading": True}, 2, np.random.default_rng(0))
    eta = np.array([[0.0, 0.0, 7.0], [0.0, 0.0, -4.0]])
    got = sensors.measure(0.0, eta, np.zeros((2, 3)))[0][:, 2]
    np.testing.assert_allclose(got, [7.0 - 2 * math.pi, -4.0 + 2 * math.pi], rtol=1e-12)


def test_same_seed_same_measurements():
    spec = {"gnss_sigma": 0.02, "compass_sigma_deg": 0.5, "gyro_sigma": 0.001, "latency": 0.05,
            "gyro_bias_rw": 1e-4}
    runs = []
    for seed in (3, 3, 4):
        sensors = make_sensors(spec, 2, np.random.default_rng(seed))
        runs.append(np.array([np.concatenate(sensors.measure(0.02 * i, *_truth(0.02 * i)), axis=1)
                              for i in range(30)]))
    np.testing.assert_array_equal(runs[0], runs[1])
    assert not np.array_equal(runs[0], runs[2])


@pytest.mark.parametrize("spec, match", [
    ({"gnss_sigma": -1.0}, r"sensors\.gnss_sigma = -1\.0: expected a number >= 0"),
    ({"compass_sigma": 0.5}, r"sensors\.compass_sigma: unknown key; expected one of .*compass_sigma_deg"),
    ({"buffer": 1}, r"sensors\.buffer = 1: expected an integer >= 2 and <= 100000"),
    ({"latency": "50ms"}, r"sensors\.latency = '50ms': expected a number >= 0"),
])
def test_factory_errors_name_key_value_and_expectation(spec, match):
    with pytest.raises(ValueError, match=match):
        make_sensors(spec, 1, np.random.default_rng(0))
