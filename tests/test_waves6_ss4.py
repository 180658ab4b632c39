"""The Otter in sea state 4 (``scenarios/otter_waves.toml``): heave, roll and pitch response peaks vs
the linear transfer function, and the sampled sea's H_s for both frequency samplings.

The expected peak: the hull's linear transfer function (``waves6_harness.expected_spectra``) at rest
in a long-crested beam sea (the test), or linearised at a scenario run's mean state under way and
summed over the scenario's cos-2s spreading (``expected_peaks``: each direction's response spectrum
at its own encounter frequency, weighted by D(theta); ``scripts/measure_waves6.py --ss4``), then
Young's peak frequency, as ``test_waves6`` does.
"""
import dataclasses
import math

import numpy as np
import pytest
from scipy.integrate import quad

import waves6_harness as H
from usv_mj import scenario, sim
from usv_mj.environment.wave_spectrum import SAMPLINGS, WaveSpectrum, sample_components

SCENARIO = "otter_waves"
SECONDS = 400.0   # s run (the sea repeats after 2 pi / d omega = 400 s with 250 bins at T_p 8.8 s)
SKIP = 40.0       # s of start-up (settling, the autopilot's acceleration) left out
SEGMENT = 120.0   # s Welch segments


def ned(eta6, nu6):
    """World z up / body FLU -> Fossen's NED / FRD (a rotation by pi about x)."""
    flip = np.array([1.0, -1.0, -1.0, 1.0, -1.0, -1.0])
    return eta6 * flip, nu6 * flip


def scenario_run(seconds=SECONDS, **sea):
    """(eta NED (N, 6) every 20 ms after SKIP, mean state [eta, nu] NED, the Simulation) of the Otter;
    ``sea``: other values of the scenario's waves spec (e.g. ``sampling="equal_energy"``), a new spec."""
    sc = scenario.load(SCENARIO)
    if sea:
        v = sc.vessels[0]
        sc = dataclasses.replace(sc, vessels=(dataclasses.replace(
            v, disturbance=(dataclasses.replace(v.disturbance[0], **sea),)),))
    s = sim.Simulation(sc)
    arrays = s.run(duration=seconds).arrays
    eta, nu = ned(arrays["eta6"][:, 0], arrays["nu6"][:, 0])
    keep = int(round(SKIP / H.PERIOD))
    state = np.r_[eta[keep:].mean(axis=0), nu[keep:].mean(axis=0)]
    state[[0, 1]] = 0.0   # the transfer function does not depend on the position
    return eta[keep:], state, s


def spec_of(**sea):
    return dataclasses.replace(scenario.load(SCENARIO).vessels[0].disturbance[0], **sea)


def expected_peaks(w, state, n_directions=25, n_omega=1000):
    """Young's peak frequency [rad/s] of the linear heave, roll, pitch response spectra of the sea ``w``
    (a WavesSpec, cos-2s spreading) at the NED state ``state``, short-crested."""
    spectrum = WaveSpectrum(kind=w.spectrum, hs=w.hs, tp=w.tp, gamma=w.gamma)
    omega = np.linspace(0.5, 6.0, n_omega) * spectrum.omega_p     # the sampled band
    rel = np.linspace(-math.pi / 2, math.pi / 2, n_directions)    # cos^2s beyond 90 deg: < 1e-3 of the peak
    weight = np.cos(rel / 2) ** (2 * w.s)
    weight /= weight.sum()
    edges = np.linspace(0.0, omega[-1], 2001)   # encounter-frequency bins [rad/s] (following seas fold)
    total = np.zeros((3, edges.size - 1))
    cell = np.gradient(omega)
    for d, wt in zip(rel, weight):
        we, S = H.expected_spectra(spectrum, math.radians(w.direction_deg) + d, state, omega)
        U = omega - we                                     # k U_along
        jac = np.abs(1.0 - 2.0 * U / omega)                # |d omega_e / d omega|
        for i in range(3):                                  # each line's variance into its encounter bin
            total[i] += wt * np.histogram(np.abs(we), edges, weights=S[i] * jac * cell)[0]
    total /= np.diff(edges)
    grid = 0.5 * (edges[1:] + edges[:-1])
    return H.peak_frequency(grid, total), grid, total


def as_welch_sees_it(grid, S, segment):
    """The expected Welch estimate of the spectra S (3, F) on the uniform grid: S convolved with the
    Hann window's spectral kernel |W(d omega)|^2 / (2 pi int w^2) of a ``segment`` s segment (what
    ``scipy.signal.welch`` averages to), so a record's peak is compared with the same smoothing."""
    dg = grid[1] - grid[0]
    t = np.arange(0.0, segment, H.PERIOD)
    w = np.hanning(t.size)
    lag = dg * np.arange(-int(2.0 / dg), int(2.0 / dg) + 1)            # +-2 rad/s: past the side lobes
    W = np.abs(np.exp(-1j * np.outer(lag, t)) @ w) ** 2
    kernel = W / W.sum()
    return np.array([np.convolve(s, kernel, mode="same") for s in S])


@pytest.mark.parametrize("sampling", SAMPLINGS)
def test_the_sampled_sea_has_the_specified_significant_wave_height(sampling):
    spectrum = WaveSpectrum(hs=1.88, tp=8.8)
    for nw, nd in ((250, 1), (50, 5), (15, 2)):
        omega, _, _, a = sample_components(spectrum, 0.0, "cos2s", 10.0, nw, nd, np.random.default_rng(4), sampling)
        hs = 4.0 * math.sqrt((a ** 2 / 2).sum())
        # measured: -3.0e-4 for every (nw, nd) and both samplings: the band [0.5, 6] omega_p misses the
        # spectrum's tail above 6 omega_p (5/4 6^-4 = 1e-3 of m0 for PM)
        assert abs(hs / spectrum.hs - 1) < 1e-3
        assert omega.size == nw * nd and (omega >= 0.5 * spectrum.omega_p).all() and (omega <= 6 * spectrum.omega_p).all()


def test_equal_spacing_bins_are_equally_wide_and_carry_their_own_energy():
    spectrum = WaveSpectrum(hs=1.88, tp=8.8)
    omega, _, _, a = sample_components(spectrum, 0.0, "none", 10.0, 250, 1, np.random.default_rng(4), "equal_spacing")
    dw = 5.5 * spectrum.omega_p / 250
    edges = 0.5 * spectrum.omega_p + dw * np.arange(251)
    assert ((omega >= edges[:-1]) & (omega <= edges[1:])).all()     # one component per bin, in order
    # a^2 / 2 = int_bin S d omega (adaptive quadrature of the density; measured relative error where the
    # bin holds > 1e-3 of the largest bin: 1.6e-5, the trapezoids on the peak's flanks)
    want = np.array([quad(spectrum.density, lo, hi, epsabs=0, epsrel=1e-10)[0] for lo, hi in zip(edges[:-1], edges[1:])])
    big = want > 1e-3 * want.max()
    assert np.abs(a[big] ** 2 / 2 / want[big] - 1).max() < 1e-4
    assert abs((a ** 2 / 2).sum() / want.sum() - 1) < 1e-6


def harness_sea_state(sampling, seconds=600.0, seed=4, hs=1.88, tp=8.8, beta_deg=90.0):
    """The Otter at rest (``waves6_harness``) in the long-crested sea state 4 beam sea of 250 components:
    (record eta NED (N, 6), the sea, the state, omega_e grid, expected spectra (3, F) on it)."""
    p = H.plant()
    eta, nu = p.state()
    state = np.r_[eta, nu]
    th = -math.radians(beta_deg) - eta[5]          # the world direction of a wave at beta in BODY
    sea = H.sea(hs, tp, th, seed=seed, sampling=sampling)
    record = H.run(p, sea, seconds)
    omega = np.linspace(0.5, 6.0, 3000) * sea.spectrum.omega_p   # the sampled band
    we, S = H.expected_spectra(sea.spectrum, th, state, omega)
    grid = np.linspace(0.0, we.max(), 4000)
    return record, sea, state, grid, np.array([np.interp(grid, we, s, left=0.0, right=0.0) for s in S])


HARNESS_SEGMENT = 60.0   # s Welch segments of the 600 s record (19 averages with Hann's 50 % overlap)


@pytest.mark.slow
def test_the_otter_in_sea_state_4_peaks_where_the_transfer_function_says():
    """Sea state 4 (JONSWAP Hs 1.88 m, Tp 8.8 s), beam sea, 250 equally spaced components, 600 s: heave,
    roll and pitch Welch peaks (Young's) vs the same estimator on the expected Welch estimate (the
    transfer function's response spectra smoothed by the segment's Hann kernel)."""
    record, _, _, grid, S = harness_sea_state("equal_spacing")
    _, _, measured = H.welch_peaks(record, HARNESS_SEGMENT)
    expected = H.peak_frequency(grid, as_welch_sees_it(grid, S, HARNESS_SEGMENT))
    # measured (seed 4): heave 0.722 vs 0.727, roll 1.343 vs 1.224, pitch 0.760 vs 0.765 rad/s
    # (-0.7, +9.7, -0.7 %). The roll response spectrum is flat-topped (0.84 of its peak at 0.7 rad/s,
    # 0.5 at 1.0-1.2, 0.2 at 4 rad/s), so its peak scatters with the sea's seed (seed 5: -9.3 %):
    # the 10 % of issue 15 is met, narrowly, for roll. Equal-energy sampling: roll +200 % (3.25 rad/s).
    assert np.abs(measured[[0, 2]] / expected[[0, 2]] - 1).max() < 0.05
    assert abs(measured[1] / expected[1] - 1) < 0.10
