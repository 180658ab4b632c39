"""Regenerate the numbers of issue 12, items 1 and 2, with the current code.

    cd /work/wt/reproduction
    MUJOCO_GL=egl PYTHONPATH=. /work/main/.venv/bin/python scripts/measure_issue12.py [--only NAME ...] [--log-rate HZ]

Item 1: `paper_fig13_15_formation` with every `tau_max` removed (the paper's law as printed),
with mirrored offsets and as a 10 m triangle, beside the bundled saturated variant (1000 N), its
mirrored and 10 m variants with and without FTFISM's conditional anti-windup, and other limits
(X = Y = 300 ... 5000 N, N = X/5 N m as in the bundled 1000/200).
Item 2: the far start eta0 = [100, -60, 0] of `paper_fig07_09_backstepping` (ftdo + ftfism on
T_D1, no disturbance) under the defaults, and stopped by `[simulation] max_speed = 50`.
Item 6: T_D1 / T_D2 read as the input tau_d of eq. 16 (case `eq16_td_as_tau_d`, no MuJoCo).

The variants are text edits of the bundled scenarios written to a temporary file and run through
`sim.Simulation(scenario.load(path)).run()` (`usv_mj/reproduction.py`). Logging at the control
rate (1 kHz, the default here) makes peak force and speed the loop's own, not 100 Hz samples';
the logging rate does not change the simulated state (`--check-log-rate` compares).
"""
from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from usv_mj import reproduction as rp


def _run(text: str, guard=None):
    start = time.perf_counter()
    result = rp.run_text(text)
    return result, time.perf_counter() - start


def _head(name, s, wall) -> str:
    return (f"## {name}: status {s['status']}" + (f" at {s['diverged_at']:.3f} s" if s["diverged_at"] is not None else "")
            + f", simulated {s['t_end']:.2f} s in {wall:.0f} s wall")


def _peaks(s, i) -> str:
    return (f"top |[u, v]| {s['top_speed'][i]:.3g} m/s (max(|u|, |v|) {s['top_speed_component'][i]:.3g}), "
            "peak |tau| (X, Y, N) " + ", ".join(f"{x:.3g}" for x in s["peak_tau"][i]))


def _print_formation(name, result, wall):
    s = rp.formation_summary(result)
    print(_head(name, s, wall))
    for i, v in enumerate(s["names"]):
        print(f"  {v}: {_peaks(s, i)}")
    for v, m in s["followers"].items():
        settle = m["formation_settling_time"]
        print(f"  {v}: formation settling (5 cm) {'never' if settle is None else f'{settle:.3f}'} s, "
              f"final formation error {m['formation_final_error']:.3g} m, RMS after 10 s {m['formation_rms_error']:.3g} m")
    print("  sec. 3.3's Delta_1 = Delta_2: max |Delta_1 - Delta_2| [m/s^2] "
          + "; ".join(f"t in [{lo:g}, {hi:g}): {g:.3g}" for (lo, hi), g in s["delta_gap"].items()))
    print(f"  collisions {len(s['collisions'])}, min separation {s['min_separation']:.3g} m at {s['min_separation_time']:.2f} s"
          + "".join(f"\n    contact {e}" for e in s["collisions"]))


def _print_far(name, result, wall):
    s = rp.tracking_summary(result)
    print(_head(name, s, wall) + (f" ({result.diverged})" if result.diverged else ""))
    print(f"  |p - p_d| at 0 s: {s['error0']:.4g} m; "
          + "; ".join(f"at {t:g} s: {e:.3g} m" for t, e in s["error_at"].items() if np.isfinite(e)))
    print(f"  {_peaks(s, 0)}; top speed at {s['top_speed_time']:.3f} s")


def _print_eq16():
    """Issue 12 item 6: T_D1 / T_D2 read as eq. 16's tau_d, from Table 5's eta_d(0) at rest."""
    from usv_mj.guidance import PaperTD1, PaperTD2
    print("## eq16_td_as_tau_d: eq. 16 driven by tau_d = T_D(t) [N, N, N m], CyberShip II as M_d, C, D, 80 s")
    for name, ref, eta_d0 in (("T_D1", PaperTD1(), (0.0, 10.0, 0.0)), ("T_D2", PaperTD2(), (4.0, 0.0, 0.0))):
        for zero_sway in (False, True):
            s = rp.eq16_track(ref, eta_d0, zero_sway=zero_sway)
            print(f"  {name} from eta_d(0) = {list(eta_d0)}{', sway zeroed' if zero_sway else ''}: peak |u_d|, |v_d|, |r_d| "
                  + ", ".join(f"{v:.3g}" for v in s["peak_nu"]) + f"; psi_d(80) = {s['eta_end'][2]:.1f} rad; "
                  f"x in [{s['x_range'][0]:.2f}, {s['x_range'][1]:.2f}], y in [{s['y_range'][0]:.2f}, {s['y_range'][1]:.2f}] m")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--only", nargs="*", help="case names to run (default: all)")
    p.add_argument("--log-rate", type=float, default=1000.0, help="log rate [Hz] (default: the 1 kHz control rate)")
    p.add_argument("--check-log-rate", action="store_true",
                   help="also run formation_nolimit logged at 100 Hz and compare eta at the common samples")
    args = p.parse_args(argv)
    hz = args.log_rate
    cases = {
        "formation_nolimit": (lambda: rp.formation_text(log_rate=hz), None, _print_formation),
        "formation_nolimit_mirrored": (lambda: rp.formation_text(offsets=rp.MIRRORED_OFFSETS, log_rate=hz),
                                       None, _print_formation),
        "formation_nolimit_10m": (lambda: rp.formation_text(offsets=rp.TEN_METRE_OFFSETS, log_rate=hz),
                                  None, _print_formation),
        "formation_bundled_1000N": (lambda: rp.formation_text(tau_max="bundled", log_rate=hz), None, _print_formation),
    }
    for shape, offsets in (("mirrored", rp.MIRRORED_OFFSETS), ("10m", rp.TEN_METRE_OFFSETS)):
        for aw in (None, "conditional"):
            cases[f"formation_1000N_{shape}" + ("_antiwindup" if aw else "")] = (
                lambda o=offsets, a=aw: rp.formation_text(tau_max="bundled", anti_windup=a, offsets=o, log_rate=hz),
                None, _print_formation)
    for limit in (300.0, 500.0, 2000.0, 5000.0):
        cases[f"formation_{limit:g}N"] = (lambda x=limit: rp.formation_text(tau_max=(x, x, x / 5), log_rate=hz),
                                          None, _print_formation)
    cases |= {
        "far_start": (lambda: rp.far_start_text(log_rate=hz), None, _print_far),
        "far_start_max_speed_50": (lambda: rp.far_start_text(log_rate=hz, max_speed=50.0), None, _print_far),
    }
    for name in args.only or [*cases, "eq16_td_as_tau_d"]:
        if name == "eq16_td_as_tau_d":
            _print_eq16()
            continue
        make, guard, show = cases[name]
        result, wall = _run(make(), guard)
        show(name, result, wall)
        if args.check_log_rate and name == "formation_nolimit":
            slow, _ = _run(rp.formation_text(log_rate=100.0), guard)
            idx = np.searchsorted(result.arrays["t"], slow.arrays["t"] - 1e-9)
            same = np.array_equal(result.arrays["eta"][idx], slow.arrays["eta"])
            peak = np.abs(slow.arrays["tau"]).max(0)
            print(f"  logged at 100 Hz: eta bit-identical at the common samples: {same}; peak |tau| of the "
                  "100 Hz samples (what metrics.json reports) " + "; ".join(", ".join(f"{x:.3g}" for x in r) for r in peak))
        sys.stdout.flush()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
