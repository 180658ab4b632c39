"""Print the 6-DOF wave-load validation numbers (README "The Otter", models/otter/README.md "Waves").

    PYTHONPATH=. python scripts/measure_waves6.py            # ~2 min on a shared machine
    PYTHONPATH=. python scripts/measure_waves6.py --ss4      # + sea state 4, both samplings (~5 min more)
"""
import argparse
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
import test_waves6 as t  # noqa: E402
import test_waves6_ss4 as T  # noqa: E402
import waves6_harness as H  # noqa: E402
from usv_mj.environment.waves6 import force6  # noqa: E402


def wrench_checks():
    err = 0.0
    for _ in range(8):
        comp, eta = t._components(4), t._pose()
        want = t._quadrature(comp, t.HULL, 1.7, eta)
        err = max(err, np.abs(force6(comp, t.HULL, 1.7, eta)[0] - want).max() / np.abs(want).max())
    print(f"wrench vs Gauss-Legendre quadrature of the pressure on the wetted strip boxes, 8 poses x 4 waves: "
          f"max rel diff {err:.1e}")
    w = 0.05
    fz = force6(t._regular(0.0, omega=w, a=1.0, phase=0.0), t.HULL, 0.0, np.zeros(6))[0, 2]
    print(f"long wave (omega {w} rad/s): F_z / (-G33 a) - 1 = {fz / -H.OTTER.hull.G[2, 2] - 1:.1e} "
          f"(G33 = {H.OTTER.hull.G[2, 2]:.2f} N/m; strips A_w = {t.HULL.waterplane_area} m^2, T = {t.HULL.T:.5f} m)")
    xe, _, he, be = t.HULL.elements()
    xc, p = 0.5 * (t.HULL.x_aft + t.HULL.x_fore), H.OTTER.hull.params
    I_L = sum(b * (2 * h) ** 3 / 12 + b * 2 * h * (x - xc) ** 2 for x, h, b in zip(xe, he, be))
    print(f"strips' I_L about their centre {I_L:.4f} m^4 vs Fossen's I_L {p.I_L_factor * 2 * p.B_pont * p.L ** 3 / 12:.4f} m^4")
    for beta in (180.0, 0.0, 90.0):
        f = force6(t._regular(beta, omega=4.0, a=0.05), t.HULL, 0.41, np.zeros(6))[0]
        print(f"regular wave omega 4 rad/s, a 0.05 m, beta {beta:5.1f} deg: [X Y Z K M N] = "
              + " ".join(f"{v:9.3f}" for v in f))


def external_force_check():
    err_m, err_rad, _ = H.external_force_error()
    print(f"external_force (constant FRD wrench, propellers 70/40 rad/s, 10 s) MuJoCo RK4 1 ms vs DOP853: "
          f"{err_m:.1e} m, {err_rad:.1e} rad")


def regular_wave_raos(beta_deg, omegas, a=0.01):
    """MuJoCo heave, roll, pitch amplitudes in one regular wave vs the linear transfer function's."""
    p0 = H.plant()
    eta, nu = p0.state()
    A, B = H.linearised(np.r_[eta, nu])
    th = t._world_direction(math.radians(beta_deg), eta[5])
    for w in omegas:
        sea = H.sea(0.1, 1.5, th)
        sea.set_components([w], [th], [0.0], [a])
        rec = H.run(H.plant(), sea, 40.0)
        tt = np.arange(rec.shape[0]) * H.PERIOD
        late = tt > 20.0
        M = np.c_[np.cos(w * tt[late]), np.sin(w * tt[late]), np.ones(late.sum()), tt[late]]
        got = np.array([np.hypot(*np.linalg.lstsq(M, rec[late, j], rcond=None)[0][:2]) for j in (2, 3, 4)])
        x = np.linalg.solve(1j * w * np.eye(12) - A, B @ (H.unit_wrench(np.array([w]), th, eta)[0] * a))
        want = np.abs(x[[2, 3, 4]])
        print(f"  regular wave {w} rad/s, a {a} m, beta {beta_deg} deg: roll {got[1] / a:.3f} rad/m; heave, roll, "
              f"pitch amplitude / transfer function - 1 = " + ", ".join(f"{v:+.2%}" for v in got / want - 1))


def line_shares(sea, state):
    we, x = H._line_responses(sea, state)
    for i, name in ((1, "roll"), (2, "pitch")):
        pw = 0.5 * sea.amplitude ** 2 * np.abs(x[i]) ** 2
        j = np.argmax(pw)
        w = np.sort(sea.omega)
        gaps = np.diff(w)[max(np.searchsorted(w, sea.omega[j]) - 1, 0):np.searchsorted(w, sea.omega[j]) + 1]
        print(f"  {name}: the largest of the {sea.n_components} components (omega {sea.omega[j]:.3f} rad/s, its "
              f"neighbours {', '.join(f'{g:.2f}' for g in gaps)} rad/s away) carries {pw[j] / pw.sum():.0%} of the linear variance")


def sea_state(hs, tp, beta_deg, seconds, segment, label, sampling="equal_energy"):
    p = H.plant()
    eta, nu = p.state()
    state = np.r_[eta, nu]
    th = t._world_direction(math.radians(beta_deg), eta[5])
    sea = H.sea(hs, tp, th, sampling=sampling)
    record = H.run(p, sea, seconds)
    _, psd, measured = H.welch_peaks(record, segment)
    omega = np.linspace(0.5, 6.0, 3000) * sea.spectrum.omega_p
    we, S = H.expected_spectra(sea.spectrum, th, state, omega)
    expected = H.peak_frequency(we, S)
    std, line = record[:, 2:5].std(axis=0), np.sqrt(H.line_variances(sea, state))
    print(f"{label}: JONSWAP Hs {hs} m, Tp {tp} s (omega_p {sea.spectrum.omega_p:.3f} rad/s), beta {beta_deg} deg, "
          f"{sea.n_components} components ({sampling}; sampled Hs / Hs - 1 = "
          f"{4 * math.sqrt((sea.amplitude ** 2 / 2).sum()) / hs - 1:+.1e}), {seconds:.0f} s, Welch {segment:.0f} s segments")
    for i, name in enumerate(("heave", "roll", "pitch")):
        print(f"  {name:5s}: peak {measured[i]:.3f} rad/s vs expected {expected[i]:.3f} "
              f"({measured[i] / expected[i] - 1:+.1%}; argmax of the expected {we[np.argmax(S[i])]:.3f}); "
              f"std {std[i]:.4g} vs linear {line[i]:.4g} ({std[i] / line[i] - 1:+.1%})")
    return psd, sea, state


def ss4_harness(sampling, seed=4):
    """The test's sea state 4 (at rest, long-crested beam sea, 250 components, 600 s, Welch 60 s)."""
    record, sea, state, grid, S = T.harness_sea_state(sampling, seed=seed)
    seg = T.HARNESS_SEGMENT
    _, _, measured = H.welch_peaks(record, seg)
    raw, seen = H.peak_frequency(grid, S), H.peak_frequency(grid, T.as_welch_sees_it(grid, S, seg))
    std, line = record[:, 2:5].std(axis=0), np.sqrt(H.line_variances(sea, state))
    hs = 4 * math.sqrt((sea.amplitude ** 2 / 2).sum())
    print(f"sea state 4, {sampling}, seed {seed} (the test): JONSWAP Hs 1.88 m (sampled {hs:.4f}, {hs / 1.88 - 1:+.1e}), "
          f"Tp 8.8 s, beam sea, at rest, "
          f"{sea.n_components} components, 600 s, Welch {seg:.0f} s")
    for i, name in enumerate(("heave", "roll", "pitch")):
        print(f"  {name:5s}: peak {measured[i]:.3f} rad/s vs expected {seen[i]:.3f} as Welch sees it "
              f"({measured[i] / seen[i] - 1:+.1%}; the spectrum's own {raw[i]:.3f}: {measured[i] / raw[i] - 1:+.1%}); "
              f"std {std[i]:.4g} vs linear {line[i]:.4g} ({std[i] / line[i] - 1:+.1%})")
    line_shares(sea, state)
    roll = S[1] / S[1].max()
    print("  the expected roll spectrum / its peak (at " + f"{grid[np.argmax(S[1])]:.3f} rad/s): "
          + ", ".join(f"{roll[np.argmin(abs(grid - w))]:.2f} at {w}" for w in (0.7, 1.0, 1.2, 2.0, 3.0, 4.0)))


def ss4_scenario(sampling):
    """scenarios/otter_waves.toml (autopilot under way, cos-2s spreading), 400 s, expected short-crested."""
    eta, state, _ = T.scenario_run(sampling=sampling)
    spec = T.spec_of(sampling=sampling)
    _, grid, S = T.expected_peaks(spec, state)
    _, _, measured = H.welch_peaks(eta, T.SEGMENT)
    seen = H.peak_frequency(grid, T.as_welch_sees_it(grid, S, T.SEGMENT))
    print(f"scenario otter_waves, {sampling} ({spec.n_frequencies} x {spec.n_directions} components, "
          f"{T.SECONDS:.0f} s less {T.SKIP:.0f} s, Welch {T.SEGMENT:.0f} s; u = {state[6]:.2f} m/s): heave, roll, pitch peaks "
          + ", ".join(f"{m:.3f} vs {e:.3f} ({m / e - 1:+.1%})" for m, e in zip(measured, seen)) + " rad/s")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--ss4", action="store_true", help="also sea state 4 (Hs 1.88 m, Tp 8.8 s), 600 s")
    args = ap.parse_args()
    wrench_checks()
    external_force_check()
    psd, _, _ = sea_state(t.SEA["hs"], t.SEA["tp"], t.SEA["beta_deg"], t.SEA["seconds"], t.SEA["segment"],
                    "short-fetch sea (test)")
    _, flat, _ = H.welch_peaks(H.run(H.plant(), None, t.SEA["segment"]), t.SEA["segment"])
    print(f"  flat water: max PSD / the sea's: {(flat.max(axis=1) / psd.max(axis=1)).max():.1e}")
    if args.ss4:
        for sampling in ("equal_energy", "equal_spacing"):
            ss4_harness(sampling)
        ss4_harness("equal_spacing", seed=5)   # the roll peak's scatter with the sea's seed
        for sampling in ("equal_energy", "equal_spacing"):
            ss4_scenario(sampling)
        regular_wave_raos(90.0, (0.73, 1.5, 3.25))


if __name__ == "__main__":
    main()
