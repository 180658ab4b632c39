"""Waves: spectra, a long record's H_s and T_p, spreading, Froude-Krylov vs quadrature, drift, seeds."""
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.optimize import minimize_scalar
from scipy.signal import welch

from usv_mj.environment.waves import BoxHull, Waves, WaveSpectrum
from kinds import CS2, make_waves

_RTOL_SEA = 0.05        # the criterion; measured |dHs| <= 1.8 %, |dTp| <= 1.2 % over 12 seeds
_DT_RECORD = 0.05       # [s] record sampling (Tp / 24)
_DURATION = 3600.0      # [s] record length (3000 peak periods)
_RTOL_FK = 1e-8         # closed form vs 48-point Gauss-Legendre quadrature on each wall
_HULL = CS2.waves   # a concrete hull: the loads need one


def _fit_tp(record, kind, hs):
    """T_p of the named spectrum family best fitting (least squares) the record's Welch estimate."""
    f, psd = welch(record, fs=1 / _DT_RECORD, nperseg=2048)
    omega, density = 2 * np.pi * f, psd / (2 * np.pi)
    def cost(tp):
        s = WaveSpectrum(hs=hs, tp=tp, kind=kind).density(omega)
        m = s > 0.02 * s.max()
        return np.sum((density[m] - s[m]) ** 2)
    return minimize_scalar(cost, bounds=(0.5, 3.0), method="bounded").x


@pytest.mark.parametrize("kind, gamma", [("jonswap", 3.3), ("pm", 1.0)])
def test_spectrum_moments_and_peak(kind, gamma):
    sp = WaveSpectrum(kind=kind, hs=0.05, tp=1.2, gamma=gamma)
    w = np.linspace(0.01, 60, 400_001)
    s = sp.density(w)
    assert 4 * math.sqrt(np.trapezoid(s, w)) == pytest.approx(0.05, rel=1e-4)
    assert w[np.argmax(s)] == pytest.approx(2 * np.pi / 1.2, rel=1e-4)
    # The numerical normalisation vs DNV's A_gamma = 1 - 0.287 ln(gamma) (1 for Pierson-Moskowitz).
    assert sp._scale == pytest.approx(1 - 0.287 * math.log(gamma), rel=0.02 if kind == "jonswap" else 1e-3)


@pytest.mark.parametrize("kind", ["jonswap", "pm"])
def test_long_record_recovers_hs_and_tp(kind):
    spec = {"kind": "waves", "spectrum": kind, "hs": 0.05, "tp": 1.2, "direction_deg": 90}
    waves = make_waves(spec, 1, np.random.default_rng(5))
    z = waves.elevation(np.arange(0.0, _DURATION, _DT_RECORD), np.array([0.4, -1.3]))
    hs = 4 * z.std()
    assert hs == pytest.approx(0.05, rel=_RTOL_SEA)
    assert _fit_tp(z, kind, hs) == pytest.approx(1.2, rel=_RTOL_SEA)


@pytest.mark.parametrize("s", [2.0, 10.0])
def test_cos2s_spreading_first_moment(s):
    # For D ~ cos^2s((theta - theta0)/2): E[cos(theta - theta0)] = s / (s + 1).
    waves = Waves(spectrum=WaveSpectrum(hs=0.05, tp=1.2), hull=_HULL, direction=0.7, spreading="cos2s", s=s,
                  n_frequencies=200, n_directions=10, rng=np.random.default_rng(0))
    assert np.mean(np.cos(waves.theta - 0.7)) == pytest.approx(s / (s + 1), abs=2e-3)
    assert abs(np.mean(np.sin(waves.theta - 0.7))) < 5e-3


def _fk_quadrature(hull, a, k, theta, phase, t, eta, nodes=48):
    """-int p n dS and its yaw moment over the box's four walls, by Gauss-Legendre quadrature."""
    g, rho = hull.g, hull.rho
    omega = math.sqrt(g * k)
    xg, wg = np.polynomial.legendre.leggauss(nodes)
    z, wz = 0.5 * hull.T * (xg - 1), 0.5 * hull.T * wg
    c, s = math.cos(eta[2]), math.sin(eta[2])

    def pressure(xb, yb):
        xw, yw = eta[0] + c * xb - s * yb, eta[1] + s * xb + c * yb
        return rho * g * a * np.exp(k * z[:, None]) * np.cos(omega * t - k * (math.cos(theta) * xw
                                                                              + math.sin(theta) * yw) + phase)
    F = np.zeros(3)
    for sign in (1, -1):
        yb = 0.5 * hull.L * xg                     # wall x' = sign L/2, normal (sign, 0)
        p = pressure(sign * 0.5 * hull.L, yb * hull.B / hull.L)
        dA = np.outer(wz, 0.5 * hull.B * wg)
        fx = -sign * p * dA
        F[0] += fx.sum()
        F[2] += (-(yb * hull.B / hull.L)[None, :] * fx).sum()
        xb = 0.5 * hull.L * xg                     # wall y' = sign B/2, normal (0, sign)
        p = pressure(xb, sign * 0.5 * hull.B)
        fy = -sign * p * np.outer(wz, 0.5 * hull.L * wg)
        F[1] += fy.sum()
        F[2] += (xb[None, :] * fy).sum()
    return F


@settings(max_examples=25, deadline=None)
@given(k=st.floats(0.05, 30.0), theta=st.floats(-3.2, 3.2), psi=st.floats(-3.2, 3.2),
       phase=st.floats(0, 6.3), t=st.floats(0, 10))
def test_froude_krylov_closed_form_matches_pressure_quadrature(k, theta, psi, phase, t):
    hull = BoxHull(L=1.255, B=0.29, T=0.0654)           # no diffraction factor: pure Froude-Krylov
    waves = Waves(spectrum=WaveSpectrum(hs=0.05, tp=1.2), hull=hull, drift=False)
    waves.set_components(math.sqrt(hull.g * k), theta, phase, 0.02)
    eta = np.array([0.3, -0.8, psi])
    ref = _fk_quadrature(hull, 0.02, k, theta, phase, t, eta)
    scale = hull.rho * hull.g * 0.02 * hull.L * hull.B * hull.T
    np.testing.assert_allclose(waves.force(t, eta[None])[0], ref, rtol=0, atol=_RTOL_FK * scale)


def test_long_wave_surge_force_is_inertia_of_displaced_fluid_plus_added_mass():
    # kL -> 0: X -> -(rho V + A_11) a omega^2 sin(omega t) (fluid acceleration at the origin).
    hull = CS2.waves
    waves = Waves(spectrum=WaveSpectrum(hs=0.05, tp=1.2), hull=hull, drift=False)
    omega = 0.2
    waves.set_components(omega, 0.0, 0.0, 0.01)
    t = 3.0
    expected = -(23.8 + 2.0) * 0.01 * omega ** 2 * math.sin(omega * t)
    assert waves.force(t, np.zeros((1, 3)))[0, 0] == pytest.approx(expected, rel=2e-3)  # O(kT, (kL)^2)


def test_mean_drift_short_wave_limit_and_direction():
    hull = CS2.waves
    waves = Waves(spectrum=WaveSpectrum(hs=0.05, tp=1.2), hull=hull, first_order=False)
    waves.set_components(math.sqrt(hull.g * 400.0), math.pi / 2, 0.0, 0.005)   # kT = 26: full reflection
    f = waves.force(0.0, np.zeros((1, 3)))[0]
    # Faltinsen's wall-sided limit: rho g a^2 / 2 per metre of illuminated side, along the propagation.
    np.testing.assert_allclose(f, [0.0, 0.5 * 1000 * 9.81 * 0.005 ** 2 * 1.255, 0.0], rtol=1e-9, atol=1e-12)


@settings(max_examples=30, deadline=None)
@given(psi=st.floats(-3.2, 3.2), direction=st.floats(-3.2, 3.2))
def test_mean_drift_of_a_long_crested_sea_pushes_along_it(psi, direction):
    waves = Waves(spectrum=WaveSpectrum(hs=0.05, tp=1.2), hull=_HULL, direction=direction, spreading="none",
                  n_frequencies=8, first_order=False, rng=np.random.default_rng(1))
    f = waves.force(0.0, np.array([[0.0, 0.0, psi]]))[0]
    beta = direction - psi
    assert f[0] * math.cos(beta) + f[1] * math.sin(beta) > 0
    assert f[2] == 0.0
    # Steady: the drift does not depend on time.
    np.testing.assert_array_equal(f, waves.force(7.3, np.array([[0.0, 0.0, psi]]))[0])


def test_surface_mesh_is_the_elevation_on_a_grid():
    waves = make_waves({"hs": 0.05, "tp": 1.2}, 1, np.random.default_rng(2))
    X, Y, Z = waves.surface_mesh(1.5, (-2.0, 2.0, -1.0, 1.0), (9, 5))
    assert X.shape == Y.shape == Z.shape == (5, 9)
    assert X[0, 0] == -2.0 and Y[-1, -1] == 1.0
    np.testing.assert_allclose(Z[2, 3], waves.elevation(1.5, np.array([X[2, 3], Y[2, 3]])), rtol=1e-12)


def test_same_seed_same_sea_and_loads():
    spec = {"kind": "waves", "spectrum": "jonswap", "hs": 0.05, "tp": 1.2, "direction_deg": 90}
    eta = np.array([[0.0, 0.0, 0.0], [1.0, 2.0, 1.0]])
    a, b = (make_waves(spec, 2, np.random.default_rng(9)) for _ in range(2))
    np.testing.assert_array_equal(a.force(2.5, eta, None), b.force(2.5, eta, None))
    np.testing.assert_array_equal(a.elevation(2.5, eta[:, :2]), b.elevation(2.5, eta[:, :2]))
    c = make_waves(spec, 2, np.random.default_rng(10))
    assert not np.array_equal(a.force(2.5, eta, None), c.force(2.5, eta, None))


@pytest.mark.parametrize("spec, match", [
    ({"hs": 0.05}, r"waves\.tp: missing; expected a number > 0"),
    ({"hs": -0.05, "tp": 1.2}, r"waves\.hs = -0\.05: expected a number > 0"),
    ({"hs": 0.05, "tp": 1.2, "spectrum": "bretschneider"}, r"waves\.spectrum = 'bretschneider': expected one of 'jonswap', 'pm'"),
    ({"hs": 0.05, "tp": 1.2, "gamma": 9}, r"waves\.gamma = 9: expected a number >= 1 and <= 7"),
    ({"hs": 0.05, "tp": 1.2, "spreading": "cos4"}, r"waves\.spreading = 'cos4': expected one of 'none', 'cos2', 'cos2s'"),
    ({"hs": 0.05, "tp": 1.2, "heading_deg": 3}, r"waves\.heading_deg: unknown key; expected one of hs, tp"),
])
def test_factory_errors_name_key_value_and_expectation(spec, match):
    with pytest.raises(ValueError, match=match):
        make_waves(spec, 1, np.random.default_rng(0))
