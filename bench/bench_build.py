"""Build time and memory of large fleets: parse, compose (scene + coupling) and the Simulation.

For N open-loop CyberShip II on a 3 m grid, prints seconds and peak RSS growth per stage, and the
per-vessel cost, so a superlinear build shows as a growing per-vessel column (issue 14: 1000
vessels took 122 s). Timings belong here, never in tests. Run:
``.venv/bin/python bench/bench_build.py [--sizes 100 250 500 1000]`` (each size in a fresh process).
"""
from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time


def fleet_text(n: int) -> str:
    return "[simulation]\nduration = 0.1\n" + "".join(
        f'[[vessels]]\nname = "v{i}"\neta0 = [{3.0 * (i % 40)}, {3.0 * (i // 40)}, 0.0]\n'
        'controller = { kind = "open_loop", tau = [0.0, 0.0, 0.0] }\n' for i in range(n))


def one(n: int) -> dict:
    from usv_mj.scenario import parse
    from usv_mj.sim import Simulation
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    t0 = time.perf_counter()
    scenario = parse(fleet_text(n), f"fleet{n}.toml")
    t1 = time.perf_counter()
    sim = Simulation(scenario)
    t2 = time.perf_counter()
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return {"n": n, "parse_s": t1 - t0, "build_s": t2 - t1, "rss_MiB": (rss - rss0) / 1024,
            "arena_MiB": sim.model.narena / 2 ** 20, "maxuse_arena_MiB": sim.data.maxuse_arena / 2 ** 20}


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--sizes", type=int, nargs="+", default=[100, 250, 500, 1000])
    p.add_argument("--one", type=int, default=None, help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.one is not None:
        print(json.dumps(one(args.one)))
        return
    print(f"{'N':>6} {'parse s':>8} {'build s':>8} {'ms/vessel':>10} {'RSS MiB':>8} {'MiB/vessel':>10} {'arena MiB':>9}")
    for n in args.sizes:
        out = subprocess.run([sys.executable, __file__, "--one", str(n)], capture_output=True, text=True, check=True)
        r = json.loads(out.stdout.strip().splitlines()[-1])
        total = r["parse_s"] + r["build_s"]
        print(f"{n:>6} {r['parse_s']:>8.2f} {r['build_s']:>8.2f} {1000 * total / n:>10.2f} {r['rss_MiB']:>8.0f} "
              f"{r['rss_MiB'] / n:>10.3f} {r['arena_MiB']:>9.0f}")


if __name__ == "__main__":
    main()
