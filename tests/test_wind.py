"""Wind: gust spectra and statistics, load directions and closed forms, determinism, errors."""
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.integrate import quad
from scipy.signal import welch
from scipy.special import gamma

from usv_mj.environment.wind import Wind, WindLoadParams, harris_spectrum
from kinds import CS2, make_wind

_BAND = (0.005, 2.0)       # [Hz] sampled band in the statistics tests (record 20 000 s, 0.2 s)
_RTOL_VAR = 0.03           # record variance vs int S: measured <= 0.3 % over 3 seeds
_RTOL_PSD = 0.06           # Welch band power vs int S over half-decade bands: measured <= 3 %
_RTOL_LOAD = 1e-12
_HULL = CS2.wind   # a concrete hull: the loads need one


def _record(wind, duration=20_000.0, dt=0.2):
    t = np.arange(0.0, duration, dt)
    return t, np.concatenate([wind.gust(t[i:i + 10_000]) for i in range(0, t.size, 10_000)])


def test_harris_spectrum_integrates_to_its_closed_form_variance():
    # int_0^inf 4 kappa L V (2 + (L f / V)^2)^(-5/6) df = 4 kappa V^2 2^(-1/3) sqrt(pi)/2 G(1/3)/G(5/6)
    v = 5.0
    closed = 4 * 0.0026 * v ** 2 * 2 ** (-1 / 3) * math.sqrt(math.pi) / 2 * gamma(1 / 3) / gamma(5 / 6)
    numeric = quad(lambda f: harris_spectrum(f, v), 0, np.inf, limit=500)[0]
    assert numeric == pytest.approx(closed, rel=1e-9)
    assert math.sqrt(closed) / v == pytest.approx(0.132, abs=5e-4)   # turbulence intensity 13 %


@pytest.mark.parametrize("gusts", ["harris", "norsok"])
def test_harmonic_gusts_reproduce_their_spectrum(gusts):
    wind = Wind(hull=_HULL, speed=5.0, direction=0.0, gusts=gusts, frequency_band=_BAND, n_harmonics=200,
                rng=np.random.default_rng(7))
    band = quad(wind.spectrum, *_BAND, limit=500)[0]
    assert (wind.amplitude ** 2 / 2).sum() == pytest.approx(band, rel=1e-5)   # bin quadrature
    _, g = _record(wind)
    assert abs(g.mean()) < 0.02 * math.sqrt(band)
    assert g.var() == pytest.approx(band, rel=_RTOL_VAR)
    f, psd = welch(g, fs=5.0, nperseg=2 ** 14)
    edges = [0.01, 0.03, 0.1, 0.3, 1.0]
    for lo, hi in zip(edges[:-1], edges[1:]):
        m = (f >= lo) & (f < hi)
        assert np.trapezoid(psd[m], f[m]) == pytest.approx(quad(wind.spectrum, lo, hi)[0], rel=_RTOL_PSD)


def test_gauss_markov_gust_variance_and_autocorrelation():
    T, sigma, dt = 5.0, 0.4, 1.0
    wind = Wind(hull=_HULL, speed=5.0, direction=0.0, gusts="gauss_markov", time_constant=T, gust_sigma=sigma,
                rng=np.random.default_rng(3))
    g = np.empty(40_000)
    for i in range(g.size):
        wind.step(dt)
        g[i] = wind.gust(0.0)
    assert g.var() == pytest.approx(sigma ** 2, rel=0.06)        # ~ 2.2 % std (4000 eff. samples)
    assert np.corrcoef(g[:-5], g[5:])[0, 1] == pytest.approx(math.exp(-5 * dt / T), abs=0.03)


def test_still_air_drag_closed_form():
    hull = _HULL
    wind = Wind(hull=hull, speed=0.0, direction=0.0)
    tau = wind.force(0.0, np.zeros((2, 3)), np.array([[2.0, 0.0, 0.0], [0.0, -1.0, 0.3]]))
    q = 0.5 * hull.rho_air
    np.testing.assert_allclose(tau[0], [-q * 4.0 * hull.c_x * hull.A_F, 0.0, 0.0], rtol=_RTOL_LOAD, atol=1e-15)
    np.testing.assert_allclose(tau[1], [0.0, q * hull.c_y * hull.A_L, 0.0], rtol=_RTOL_LOAD, atol=1e-15)


def test_wind_pushes_downwind():
    wind = make_wind({"kind": "wind", "speed": 5.0, "direction_deg": 90}, 2, np.random.default_rng(0))
    # Heading 0: wind towards +y (to port) -> sway force to port; heading 90 deg: from astern -> surge ahead.
    tau = wind.force(0.0, np.array([[0.0, 0.0, 0.0], [0.0, 0.0, math.pi / 2]]), np.zeros((2, 3)))
    assert tau[0, 1] > 0 and abs(tau[0, 0]) < 1e-12 and abs(tau[0, 2]) < 1e-12
    assert tau[1, 0] > 0 and abs(tau[1, 1]) < 1e-12
    # Bow-quartering wind on the port bow (from ahead-left) turns the bow downwind (to starboard).
    tau = wind.force(0.0, np.array([[0.0, 0.0, math.radians(-135)]]), np.zeros((1, 3)))
    assert tau[0, 2] < 0


@settings(max_examples=60, deadline=None)
@given(u=st.floats(-3, 3), v=st.floats(-3, 3), r=st.floats(-1, 1), psi=st.floats(-4, 4))
def test_still_air_load_is_dissipative(u, v, r, psi):
    tau = Wind(hull=_HULL, speed=0.0, direction=0.0).force(0.0, np.array([[0.0, 0.0, psi]]), np.array([[u, v, r]]))
    assert tau[0, 0] * u <= 0 and tau[0, 1] * v <= 0


@settings(max_examples=40, deadline=None)
@given(rot=st.floats(-4, 4), psi=st.floats(-4, 4), u=st.floats(-1, 1), v=st.floats(-1, 1))
def test_load_is_invariant_to_rotating_the_world(rot, psi, u, v):
    a = Wind(hull=_HULL, speed=4.0, direction=0.3).force(0.0, np.array([[0, 0, psi]]), np.array([[u, v, 0.0]]))
    b = Wind(hull=_HULL, speed=4.0, direction=0.3 + rot).force(0.0, np.array([[0, 0, psi + rot]]), np.array([[u, v, 0.0]]))
    np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-12)


def test_same_seed_same_wind():
    spec = {"kind": "wind", "speed": 5.0, "direction_deg": 180, "gusts": "harris"}
    eta, nu = np.zeros((3, 3)), np.tile([0.5, 0.0, 0.0], (3, 1))
    a = [make_wind(spec, 3, np.random.default_rng(11)).force(t, eta, nu) for t in (0.0, 1.7)]
    b = [make_wind(spec, 3, np.random.default_rng(11)).force(t, eta, nu) for t in (0.0, 1.7)]
    np.testing.assert_array_equal(np.array(a), np.array(b))
    c = make_wind(spec, 3, np.random.default_rng(12)).force(1.7, eta, nu)
    assert not np.array_equal(c, a[1])


@pytest.mark.parametrize("spec, match", [
    ({"speed": 5.0, "gusts": "davenport"}, r"wind\.gusts = 'davenport': expected one of 'none', 'harris'"),
    ({"speed": 0.0, "gusts": "harris"}, r"wind\.speed = 0\.0: expected a number > 0 with gusts = 'harris'"),
    ({"speed": -1}, r"wind\.speed = -1: expected a number >= 0"),
    ({"speed": 1, "gust": "harris"}, r"wind\.gust: unknown key; expected one of speed, direction_deg, gusts"),
    ({"speed": 1, "n_harmonics": 0}, r"wind\.n_harmonics = 0: expected an integer >= 1 and <= 10000"),
])
def test_factory_errors_name_key_value_and_expectation(spec, match):
    with pytest.raises(ValueError, match=match):
        make_wind(spec, 1, np.random.default_rng(0))
