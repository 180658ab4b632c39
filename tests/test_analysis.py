"""Metrics and bounds against closed forms; the paper's figures are drawn."""
import numpy as np
import pytest

from usv_mj.analysis import (ftdo_bound_correct, ftdo_bound_printed, ftdo_settling_time,
                             paper_figures, reaching_bound, reaching_time, settling_time,
                             theoretical_bounds, tracking_metrics)
from usv_mj.controllers import FTFISMGains
from usv_mj.observers import FTDOGains

_DT = 1e-4
_RTOL_TRAPZ = 1e-6  # trapezoidal rule on exp(-t) with h = 1e-4: error ~ h^2/12


def _synthetic():
    t = np.arange(0, 10 + _DT / 2, _DT)
    e = np.exp(-t)
    eta = np.zeros((len(t), 2, 3))
    eta[:, 0, 0] = 3 * e / 5
    eta[:, 0, 1] = 4 * e / 5      # |p - p_d| = e^-t for vessel 0
    eta[:, 1, 0] = 0.02           # vessel 1: constant 2 cm error
    tau = np.zeros((len(t), 2, 3))
    tau[:, 0, 0] = np.where((np.arange(len(t)) // 1000) % 2, 1.0, -1.0)  # square wave, 1 s half period
    return t, e, eta, tau


def test_metrics_match_closed_forms():
    t, e, eta, tau = _synthetic()
    m = tracking_metrics(t, eta, np.zeros_like(eta), tau, t0=5.0)
    T = t[-1]
    np.testing.assert_allclose(m["iae"], [1 - np.exp(-T), 0.02 * T], rtol=_RTOL_TRAPZ)
    np.testing.assert_allclose(m["ise"], [(1 - np.exp(-2 * T)) / 2, 0.02 ** 2 * T], rtol=_RTOL_TRAPZ)
    np.testing.assert_allclose(m["itae"], [1 - (T + 1) * np.exp(-T), 0.02 * T * T / 2], rtol=_RTOL_TRAPZ)
    late = t >= 5.0
    np.testing.assert_allclose(m["rms_after_t0"][0], np.sqrt(np.mean(e[late] ** 2)), rtol=1e-12)
    assert m["settling_time"][0] == pytest.approx(np.log(1 / 0.05), abs=_DT)  # e^-t = 0.05
    assert m["settling_time"][1] == t[0]  # always inside the band
    np.testing.assert_array_equal(m["peak_tau"], [[1, 0, 0], [0, 0, 0]])
    assert m["control_energy"][0] == pytest.approx(T, rel=1e-9)
    assert m["chattering"][0, 0] == pytest.approx(2.0 * 100)  # 100 sign flips of size 2 (100001 samples)


def test_settling_time_is_inf_when_still_outside():
    t = np.linspace(0, 1, 11)
    assert settling_time(t, np.ones((11, 1)))[0] == np.inf


def test_bounds_closed_forms():
    g, c = FTDOGains.paper(), FTFISMGains.paper()
    assert ftdo_bound_printed(g) == pytest.approx(1 / (2 ** 0.925 * 0.15 * 0.15) + 1 / (2 ** 1.075 * 0.15 * 0.15), rel=1e-12)
    assert ftdo_bound_correct(g) == pytest.approx(2 * ftdo_bound_printed(g), rel=0.01)  # the missing factor 2 (nearly)
    # eq. 36 reduces per axis to n pi / (2 sqrt(l1 l2) (n - m))
    assert reaching_bound(c) == pytest.approx(7 * np.pi / (2 * np.sqrt(0.35) * 2), rel=1e-12)
    assert reaching_time(c) < reaching_bound(c)  # l0 only helps
    # exact settling times are monotone in e0 and finite at e0 = inf
    times = [ftdo_settling_time(g, e) for e in (0.1, 1, 10, 1e3, np.inf)]
    assert np.all(np.diff(times) > 0) and np.isfinite(times[-1])
    # linear-only closed form: alpha1 = alpha2 -> tiny leaves e' ~ -alpha3 e
    lin = FTDOGains(alpha1=1e-9, alpha2=1e-9, alpha3=2.0, gamma1=0, gamma2=0, gamma3=0)
    assert ftdo_settling_time(lin, 1.0, 0.01) == pytest.approx(np.log(100) / 2, rel=1e-6)
    b = theoretical_bounds()
    assert b["ftdo_eq20_printed"] < b["ftdo_exact_sup"] < b["ftdo_correct"]
    assert b["reaching_exact_sup"] < b["reaching_eq36"]


def test_paper_figures_writes_pngs(tmp_path):
    t = np.linspace(0, 10, 201)
    n = 1
    eta_d = np.stack([np.stack([np.sin(t), np.cos(t), 0.1 * t], -1)] * n, 1)
    run = {"t": t, "eta": eta_d + 0.1, "nu": np.zeros_like(eta_d), "eta_d": eta_d,
           "eta_d_dot": np.gradient(eta_d, t, axis=0), "tau": np.zeros_like(eta_d),
           "delta": np.ones_like(eta_d), "delta_hat": np.ones_like(eta_d) * 0.9}
    paths = paper_figures({"ftfism": run, "backstepping": {**run, "eta": eta_d - 0.1}}, tmp_path)
    assert len(paths) == 5 * n
    for path in paths:
        assert path.stat().st_size > 5000 and path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
