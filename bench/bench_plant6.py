"""The Otter scenarios through ``Simulation.run``: compiled 6-DOF loop (usv_mj/fastloop_plant6.py)
against the Python loop (``compiled=False``, what every Otter run took before) and a bare
``mj_step`` of the same model, in process CPU time (``time.process_time``: the machine is shared),
interleaved rounds, best of each. ``full``: ``sim.run()``; ``logged``: ``usv_mj.run.record`` (MCAP).
Run: ``PYTHONPATH=. .venv/bin/python bench/bench_plant6.py [--seconds 20] [--repeats 3] [--log-rate HZ]
[--default-only] [names...]`` (``--default-only``: only the default path, for A/B runs against another
checkout with this same file).
"""
from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402

from usv_mj import run as usv_run  # noqa: E402
from usv_mj.scenario import load  # noqa: E402
from usv_mj.sim import Simulation  # noqa: E402

NAMES = ("otter_step", "otter_heading_autopilot", "otter_current")


def _cpu(fn) -> float:
    start = time.process_time()
    fn()
    return time.process_time() - start


def rows(name: str, seconds: float, repeats: int, tmp: Path, log_rate: float | None, default_only: bool) -> dict:
    scenario = load(name).with_simulation(duration=seconds)
    if log_rate is not None:
        scenario = scenario.with_simulation(log_rate=log_rate)
    sims = {"compiled": Simulation(scenario), "python": Simulation(scenario, compiled=False)}
    if default_only:  # whatever Simulation(scenario) runs (A/B against another checkout: the same command there)
        sims = {"default": sims["compiled"], "python": sims["python"]}
    for sim in sims.values():  # warm: numba kernels, reference tables, the encoder
        sim.run(0.1)
        sim.reset()
        usv_run.record(sim, tmp / "warm.mcap", {"bench": True})
    steps = int(round(seconds / sims["python"].timestep))
    best: dict[str, float] = {}

    def keep(key, value):
        best[key] = min(best.get(key, float("inf")), value)

    def bare(sim):
        sim.reset()
        mujoco.mj_step(sim.model, sim.data, nstep=steps)

    for _ in range(repeats):
        for label, sim in sims.items():
            if default_only and label == "python":
                continue
            keep(f"{label} full", _cpu(lambda: (sim.reset(), sim.run())))
            keep(f"{label} logged", _cpu(lambda: (sim.reset(), usv_run.record(sim, tmp / "b.mcap", {"bench": True}))))
        keep("bare", _cpu(lambda: bare(sims["python"])))
    if not default_only:
        assert sims["compiled"].plant_periods > 0 and not hasattr(sims["python"], "plant_periods")
    return best


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("names", nargs="*", default=NAMES)
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--log-rate", type=float, default=None, help="override the scenarios' log rate [Hz]")
    ap.add_argument("--default-only", action="store_true", help="only Simulation(scenario)'s own path (A/B runs)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.names:
            best = rows(name, args.seconds, args.repeats, Path(tmp), args.log_rate, args.default_only)
            bare = best["bare"]
            print(f"{name} ({args.seconds:g} s, log {args.log_rate or 'scenario'} Hz): bare {bare:.3f} s CPU; "
                  + ", ".join(f"{k}/bare {v / bare:.2f}" for k, v in best.items() if k != "bare"))


if __name__ == "__main__":
    main()
