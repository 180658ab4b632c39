"""Cost of ``Recorder.write_state`` per call for 1, 3 and 100 vessels.

    python bench/bench_logging.py [--calls 5000]

The state is what ``usv_mj.sim`` logs at 100 Hz: 14 fields of shape (n, 3) (eta, nu, tau,
tau_cmd, eta_d, eta_d_dot, delta, delta_hat, ctrl, s, integral, phi_e, phi_e_hat, z_hat), plus
the brief's 8-field set for comparison. Each call writes n JSON states, n poses and one /tf.
Prints us per call and what that adds to a 3-vessel run at 100 Hz logging for a given
real-time factor; then runs the paper's 3-vessel formation scenario with and without a
Recorder (interleaved, best of 5 each) to measure what logging really adds. Times are process
CPU time, so that other work on the machine inflates them less than wall time would.
Target: <= 100 us per call for 3 vessels; logging adds <= 10 % to a 3-vessel run.
"""
from __future__ import annotations

import argparse
import gc
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from usv_mj.recording import Recorder  # noqa: E402

_SIM_FIELDS = ["eta", "nu", "tau", "tau_cmd", "eta_d", "eta_d_dot", "delta", "delta_hat", "ctrl",
               "s", "integral", "phi_e", "phi_e_hat", "z_hat"]
_BRIEF_FIELDS = ["eta", "nu", "tau", "eta_d", "eta_d_dot", "delta", "delta_hat", "s"]
_LOG_HZ = 100.0
_TARGET_US = 100.0


def _per_call_us(n: int, fields: list[str], calls: int) -> float:
    rng = np.random.default_rng(0)
    states = [{f: rng.normal(size=(n, 3)) for f in fields} for _ in range(64)]
    vessels = [f"usv{i}" for i in range(n)]
    with tempfile.TemporaryDirectory() as tmp:
        with Recorder(Path(tmp) / "bench.mcap", vessels=vessels) as rec:
            rec.write_state(0.0, states[0])
            gc.collect()
            start = time.process_time()
            for k in range(1, calls + 1):
                rec.write_state(k / _LOG_HZ, states[k % 64])
            elapsed = time.process_time() - start
    return elapsed / calls * 1e6


def _end_to_end(scenario: str, seconds: float, repeats: int = 5) -> None:
    try:
        from usv_mj.scenario import load
        from usv_mj.sim import Simulation
        sc = load(scenario)
    except Exception as exc:  # the simulator is not this bench's subject: report and go on
        print(f"end-to-end: cannot load {scenario}: {exc}")
        return
    best = {False: float("inf"), True: float("inf")}
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(repeats):
            for logging in (False, True):
                sim = Simulation(sc)
                start = time.process_time()
                if logging:
                    with Recorder(Path(tmp) / "run.mcap", vessels=sim.names) as rec:
                        result = sim.run(seconds, recorder=rec)
                else:
                    result = sim.run(seconds)
                best[logging] = min(best[logging], time.process_time() - start)
    reached = float(result.arrays["t"][-1])
    print(f"end-to-end {Path(scenario).stem}, {len(sim.names)} vessels, {reached:g} s sim: "
          f"{reached / best[False]:.1f}x real time (CPU) without logging, "
          f"{reached / best[True]:.1f}x with; logging adds "
          f"{best[True] / best[False] - 1:+.1%} (target <= +10 %)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=5000)
    parser.add_argument("--scenario", default=str(Path(__file__).resolve().parents[1] / "scenarios"
                                                  / "paper_fig13_15_formation.toml"))
    parser.add_argument("--seconds", type=float, default=10.0)
    args = parser.parse_args()
    print(f"{'vessels':>7} {'fields':>6} {'us/call':>9} {'us/vessel':>9}")
    results = {}
    for fields in (_BRIEF_FIELDS, _SIM_FIELDS):
        for n in (1, 3, 100):
            calls = args.calls if n < 100 else max(args.calls // 20, 50)
            us = _per_call_us(n, fields, calls)
            results[n, len(fields)] = us
            print(f"{n:>7} {len(fields):>6} {us:>9.1f} {us / n:>9.1f}")
    us3 = results[3, len(_SIM_FIELDS)]
    print(f"3 vessels, sim's {len(_SIM_FIELDS)} fields: {us3:.1f} us per call (target <= "
          f"{_TARGET_US:g}: {'met' if us3 <= _TARGET_US else 'MISSED'})")
    for rtf in (10.0, 100.0):
        wall_per_sim_s = 1.0 / rtf
        added = _LOG_HZ * us3 * 1e-6 / wall_per_sim_s
        print(f"  a run at {rtf:g}x real time logging at {_LOG_HZ:g} Hz: +{added:.0%} wall time")
    _end_to_end(args.scenario, args.seconds)


if __name__ == "__main__":
    main()
