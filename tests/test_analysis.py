"""Metrics and bounds against closed forms; the paper's figures are drawn."""
import numpy as np
import pytest

from usv_mj.analysis import (bounds_report, bounds_rows, eq20_numbers, ftdo_bound_correct,
                             ftdo_bound_printed, ftdo_exceedance_threshold, ftdo_settling_time,
                             ftdo_sup_without_alpha3, gains_label, reaching_bound,
                             reaching_time, settling_time, theoretical_bounds, tracking_metrics)
from usv_mj.controllers import FTFISMGains
from usv_mj.figures import paper_figures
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
    assert "chattering" not in m  # measured in the loop at the control rate (tests/test_fastloop.py)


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


@pytest.mark.parametrize("a1, a2, b1, b2", [(0.3, 2.0, 0.55, 1.4), (5.0, 0.2, 0.9, 1.05), (1.0, 1.0, 0.99, 1.9)])
def test_sup_without_alpha3_closed_form_matches_quadrature(a1, a2, b1, b2):
    """The Mellin closed form of int_0^inf de / (a1 e^b1 + a2 e^b2) for asymmetric gains and
    exponents, against the quadrature (power-law tails beyond 1e-200 and 1e200)."""
    g = FTDOGains(alpha1=a1, alpha2=a2, alpha3=1.0, beta1=b1, beta2=b2)
    assert ftdo_sup_without_alpha3(g) == pytest.approx(ftdo_settling_time(g, with_alpha3=False), rel=1e-9)


def test_eq20_numbers_of_the_project_gains():
    """The project's `ftdo` gains: 0.6676 s printed, 1.333 s Lemma 3, 0.5069 s sup with a3 (the
    numbers `usv-mj bounds` printed unlabelled), 1.047 s without a3; with a3 the supremum is
    below eq. 20, so no e0 exceeds it (inf)."""
    n = eq20_numbers(FTDOGains.default())
    assert n["eq20_printed"] == pytest.approx(0.66757, abs=1e-5)
    assert n["lemma3_per_axis"] == pytest.approx(4 / 3, rel=1e-12)
    assert n["sup_with_alpha3"] == pytest.approx(0.50690, abs=1e-5)
    assert n["sup_without_alpha3"] == pytest.approx(np.pi / (0.3 * 10), rel=1e-12)
    assert n["e0_exceeds_eq20_with_alpha3"] == np.inf
    assert ftdo_settling_time(FTDOGains.default(), 1e100) < n["eq20_printed"]
    with pytest.raises(ValueError, match="bound = 0.0"):
        ftdo_exceedance_threshold(FTDOGains.paper(), bound=0.0)


def test_bounds_report_labels_every_row_with_its_gains():
    report = bounds_report(FTDOGains.default(), FTFISMGains.paper())
    rows = [line for line in report.splitlines() if line.startswith("| ") and not line.startswith("| quantity")]
    assert len(rows) == 2 * 7 + 2  # Table 2's FT-DO and FTFISM rows, then the project ftdo's (FTFISM: same)
    assert all(("| Table 2 (" in r) or ("| project `ftdo` default (" in r) for r in rows)
    for text in ("| eq. 20 as printed (Theorem 1) | Table 2 (alpha = 0.15, 0.15, 0.15; beta = 0.85, 1.15) | 44.50 s |",
                 "| 53.74 s |", "| 69.81 s |", "| 19.56 m/s |", "| 1.568e+04 m/s |", "| 13.10 s |",
                 "| 9.293 s |", "| 0.6676 s |", "| 1.333 s |", "| 0.5069 s |"):
        assert text in report
    assert "gamma = 50, 50, 400 ignored" in gains_label(FTDOGains.default())
    assert gains_label(FTDOGains(alpha1=1.0)).startswith("configured FT-DO (alpha = 1, 10, 40")
    assert bounds_rows() == [] and bounds_report() == bounds_report(FTDOGains.paper(), FTFISMGains.paper())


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


def test_fleet_figures_include_figs_14_and_15_for_every_vessel(tmp_path):
    """A three-vessel run: five figures per vessel, then the fleet track (Fig. 13), every
    vessel's position (Fig. 14: the leader and both followers) and velocity (Fig. 15)."""
    t = np.linspace(0, 10, 201)
    eta_d = np.stack([np.stack([3 * t + k, np.full_like(t, 2.0 * k), np.full_like(t, 0.1)], -1) for k in range(3)], 1)
    run = {"t": t, "eta": eta_d + 0.1, "nu": np.ones_like(eta_d), "eta_d": eta_d,
           "eta_d_dot": np.gradient(eta_d, t, axis=0), "tau": np.zeros_like(eta_d),
           "delta": np.ones_like(eta_d), "delta_hat": np.ones_like(eta_d) * 0.9}
    paths = paper_figures({"ftfism+ftdo": run}, tmp_path, names=["leader", "f1", "f2"])
    assert [p.stem for p in paths[15:]] == ["fleet_track", "fleet_position", "fleet_velocity"]
    assert len(paths) == 18 and all(p.stat().st_size > 5000 for p in paths)
