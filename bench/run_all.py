"""Every speed target of issues 17 and 15 in one run: full loop vs bare ``mj_step``, logging, suite, batches, start.

    python bench/run_all.py [--seconds 2] [--repeats 5] [--skip ...] [--scenarios ...]

Prints, all measured side by side in this one process (best of ``--repeats``, interleaved):
  * per bundled scenario: ``Simulation.run`` without a recorder (``full``), the same run logged
    to MCAP through ``usv_mj.run.record`` (``logged``), and a bare ``mj_step(nstep=...)`` of the
    same model and data with the hydrodynamic callback installed (``bare``); full / bare,
    logged / bare, what logging adds, and ``control``: the run's control steps alone in the
    compiled plant block (no physics), against bare -- what the laws, actuation and fields cost;
  * the same three at each scenario's own duration (``--logging-cap``, 120 s; 100 hulls: a tenth),
    where the recorder's fixed costs (scene, schemas, the last block, the summary) weigh as in a
    real run;
  * every suite task, zero action: environment steps/s against bare ``physics.step`` of its
    substeps (``bench/bench_suite.py``, process CPU time);
  * batches: the machine's own two-process ceiling (``bench/bench_sweep.py``) beside K copies of
    one hull stepped by ``mujoco.rollout`` with 2 threads and by two Python threads calling
    ``mj_step`` (which releases the GIL), each against the same work on one thread;
  * start: ``usv-mj --help`` and a 1 s ``usv-mj run`` (``bench/bench_startup.py``);
  * issue 15, the Otter through ``Simulation.run``: ``otter_heading_autopilot`` logged at 100 Hz
    against its bare ``mj_step`` (6-DOF callback installed), and ``otter_waves`` (250 components)
    against the same scenario with its disturbance removed (flat water);
then every target of issues 17 and 15, met or not met.
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import threading
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
sys.path.insert(0, str(Path(__file__).resolve().parent))

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from mujoco import rollout  # noqa: E402

import bench_startup  # noqa: E402
from runs import full_and_logged, wall  # noqa: E402
import bench_suite  # noqa: E402
from bench_sweep import machine_ceiling  # noqa: E402
from usv_mj import run as usv_run  # noqa: E402
from usv_mj.scenario import ScenarioError, bundled, load  # noqa: E402
from usv_mj.sim import Simulation  # noqa: E402

CLOSED_LOOP = ("paper_fig10_12_tsm", "paper_fig13_15_formation", "fleet_grid100")  # full/bare <= 1.15
REALISTIC = ("realistic", "storm")  # names containing these: full/bare <= 1.3
ISSUE15 = {"otter": 1.3, "waves6": 1.5}  # logged autopilot / bare; waves / flat water
TARGETS = {"closed": 1.15, "realistic": 1.3, "logging": 0.05, "suite": 1.3, "batch": 0.9,
           "help": 0.3, "run1s": 1.0}


def scenario_row(name: str, seconds: float, repeats: int, tmp: Path, scenario=None) -> dict | None:
    """Best-of-``repeats`` wall time of ``full``, ``logged`` and ``bare`` for ``name`` (or ``scenario``)."""
    try:
        base = scenario if scenario is not None else load(name)
    except ScenarioError:
        return None  # e.g. a sweep file among the bundled scenarios
    n = len(base.vessels)
    sim_s = seconds if n < 50 else seconds / 10
    sim = Simulation(base.with_simulation(duration=sim_s))
    steps = int(round(sim_s / sim.timestep))
    sim.run(min(sim_s, 0.1))  # numba kernels, reference tables
    sim.reset()
    usv_run.record(sim, tmp / "warmup.mcap", {"bench": True})  # the bulk encoder's numba cache
    best = {"full": np.inf, "logged": np.inf, "bare": np.inf}

    full, logged = full_and_logged(sim, tmp / f"{name}.mcap")

    def bare():
        sim.reset()
        mujoco.mj_step(sim.model, sim.data, nstep=steps)

    for _ in range(repeats):
        for key, fn in (("full", full), ("logged", logged), ("bare", bare)):
            best[key] = min(best[key], wall(fn))
    reset = min(wall(sim.reset) for _ in range(repeats))  # each of the three includes one: not the run's
    for key in ("full", "logged", "bare"):
        best[key] -= reset
    best["control"] = control_only(sim, repeats)
    return {"name": name, "n": n, "seconds": sim_s, "steps": steps, **best}


def logging_row(name: str, cap: float, repeats: int, tmp: Path) -> dict | None:
    """``full``, ``logged`` and ``bare`` of ``name`` at its own duration (at most ``cap`` simulated
    seconds, ``cap / 10`` for 100 hulls and more), best of ``repeats``, interleaved, one reset subtracted."""
    try:
        base = load(name)
    except ScenarioError:
        return None
    n = len(base.vessels)
    sim_s = min(base.simulation.duration, cap if n < 50 else cap / 10)
    sim = Simulation(base.with_simulation(duration=sim_s))
    sim.run(min(sim_s, 0.1))
    sim.reset()
    usv_run.record(sim, tmp / "warmup.mcap", {"bench": True})
    full, logged = full_and_logged(sim, tmp / f"{name}.mcap")
    steps = int(round(sim_s / sim.timestep))
    best = {"full": np.inf, "logged": np.inf, "bare": np.inf}
    for _ in range(repeats):
        best["full"] = min(best["full"], wall(full))
        best["logged"] = min(best["logged"], wall(logged))
        best["bare"] = min(best["bare"], wall(lambda: (sim.reset(), mujoco.mj_step(sim.model, sim.data, nstep=steps))))
    reset = min(wall(sim.reset) for _ in range(repeats))
    return {"name": name, "n": n, "seconds": sim_s, **{k: v - reset for k, v in best.items()}}


def logging_table(cap: float, repeats: int, names) -> list[dict]:
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name in names:
            row = logging_row(name, cap, repeats, Path(tmp))
            if row:
                rows.append(row)
    print(f"\nlogging at each scenario's own duration (at most {cap:g} s simulated, {cap / 10:g} s for 100 hulls;"
          f" best of {repeats})")
    print(f"{'scenario':38s} {'hulls':>5} {'sim s':>6} {'full s':>7} {'logged s':>8} {'bare s':>7} {'logging adds':>12}"
          f" {'full/bare':>9} {'logged/bare':>11}")
    for r in rows:
        print(f"{r['name']:38s} {r['n']:5d} {r['seconds']:6.1f} {r['full']:7.3f} {r['logged']:8.3f} {r['bare']:7.3f} "
              f"{r['logged'] / r['full'] - 1:+12.1%} {r['full'] / r['bare']:9.2f} {r['logged'] / r['bare']:11.2f}")
    return rows


def control_only(sim, repeats: int) -> float:
    """Wall time of the run's control steps alone in the compiled plant block (every period's
    measure, laws, actuation and fields, no physics: the state stays put), or NaN where the run
    does not take that block or has observed references; what the laws cost beside the physics."""
    loop = sim._compiled_block()
    if not hasattr(loop, "call") or loop.gui.on:  # observed references need the clock to move
        return float("nan")
    periods = int(round(sim.scenario.simulation.duration / sim.control_dt))
    best = np.inf
    for _ in range(repeats):
        sim.reset()
        sim.reference_table.fill(0, periods + 1)
        rewind, xi = loop.draw(periods)
        best = min(best, wall(lambda: loop.call(periods, 0, 0, 0, xi)))
    sim.reset()
    return best


def otter_rows(seconds: float, repeats: int, tmp: Path) -> list[dict]:
    """Issue 15's two targets through ``Simulation.run``: the autopilot logged at 100 Hz; waves vs flat water."""
    autopilot = load("otter_heading_autopilot").with_simulation(log_rate=100.0)
    waves = load("otter_waves")
    flat = waves.with_vessels(v.replace(disturbance=()) for v in waves.vessels)
    return [scenario_row("otter_heading_autopilot (log 100 Hz)", seconds, repeats, tmp, autopilot),
            scenario_row("otter_waves (250 components)", seconds, repeats, tmp, waves),
            scenario_row("otter_waves on flat water", seconds, repeats, tmp, flat)]


def scenario_table(rows: list[dict]) -> None:
    print(f"\n{'scenario':38s} {'hulls':>5} {'full RTF':>8} {'logged':>7} {'bare':>7} {'full/bare':>9} "
          f"{'logged/bare':>11} {'logging adds':>12} {'bare us/hull-step':>17} {'control/bare':>12}")
    for r in rows:
        rtf = lambda key: r["seconds"] / r[key]  # noqa: E731
        print(f"{r['name']:38s} {r['n']:5d} {rtf('full'):7.1f}x {rtf('logged'):6.1f}x {rtf('bare'):6.1f}x "
              f"{r['full'] / r['bare']:9.2f} {r['logged'] / r['bare']:11.2f} "
              f"{r['logged'] / r['full'] - 1:+11.1%} {r['bare'] / r['steps'] / r['n'] * 1e6:17.2f} "
              f"{r['control'] / r['bare']:12.2f}")


def suite_table(steps: int, repeats: int) -> list[dict]:
    rows = []
    print(f"\n{'suite task (zero action)':30s} {'vessels':>7} {'steps/s cpu':>12} {'env/physics':>12}")
    for domain, task in bench_suite.suite.ALL_TASKS:
        r = bench_suite.measure(domain, task, steps, repeats, policy="zero")
        rows.append(r)
        print(f"{r['task']:30s} {r['vessels']:7d} {r['cpu']:12.0f} {r['ratio']:11.2f}x")
    return rows


def _threads(model, datas, steps: int) -> float:
    workers = [threading.Thread(target=mujoco.mj_step, args=(model, d), kwargs={"nstep": steps}) for d in datas]
    start = time.perf_counter()
    for w in workers:
        w.start()
    for w in workers:
        w.join()
    return time.perf_counter() - start


def batch_scaling(k: int, steps: int, repeats: int) -> dict:
    """K copies of one hull (open_loop_turn's model, callback installed): 1 vs 2 threads."""
    sim = Simulation(load("open_loop_turn"))
    model = sim.model
    state0 = np.zeros((k, mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_FULLPHYSICS)))
    mujoco.mj_getState(model, sim.data, state0[0], mujoco.mjtState.mjSTATE_FULLPHYSICS)
    state0[:] = state0[0]
    ctrl = np.tile(sim.data.ctrl, (k, steps, 1))
    one, two = [mujoco.MjData(model)], [mujoco.MjData(model) for _ in range(2)]
    out = np.zeros((k, steps, state0.shape[1]))
    run = lambda datas: wall(lambda: rollout.rollout(model, datas, state0, ctrl, state=out))  # noqa: E731
    run(two)
    r1 = min(run(one) for _ in range(repeats))
    ref = out.copy()
    r2 = min(run(two) for _ in range(repeats))
    identical = bool(np.array_equal(ref, out))
    datas = [mujoco.MjData(model) for _ in range(2)]
    long = 10 * steps  # one hull per thread: 10x the steps, so each timing spans ~0.1 s
    t1, t2, ceilings = np.inf, np.inf, []
    for _ in range(repeats):  # interleaved with the ceiling, which drifts with the machine's load
        t1 = min(t1, _threads(model, datas[:1], long) + _threads(model, datas[1:], long))
        t2 = min(t2, _threads(model, datas, long))
        ceilings.append(machine_ceiling(2 * 10**7))
    ceiling = max(ceilings)
    sim.coupling.close()
    return {"k": k, "rollout": r1 / r2 / 2, "threads": t1 / t2 / 2, "ceiling": ceiling, "identical": identical}


def vector_scaling(k: int, steps: int, repeats: int) -> dict:
    """K copies of track.td1 in the vector env, 1 thread against 2, timed alternately: the two-thread
    efficiency (1.0 = twice one thread), each one's microseconds per copy and step, and of those
    the physics phase's (``ThreadedVectorEnv._physics``, timed by a wrapper: the rest is the
    copies' Python, under the GIL)."""
    from usv_mj.suite.vector import ThreadedVectorEnv  # noqa: PLC0415
    envs = {threads: ThreadedVectorEnv("track", "td1", k, threads=threads) for threads in (1, 2)}
    spent = {1: 0.0, 2: 0.0}
    for threads, env in envs.items():
        def timed(pending, _physics=env._physics, _threads=threads):  # noqa: SLF001
            start = time.perf_counter()
            _physics(pending)
            spent[_threads] += time.perf_counter() - start
        env._physics = timed  # noqa: SLF001
    zero = np.zeros(envs[1].action_space.shape, np.float32)
    best = {1: (np.inf, 0.0), 2: (np.inf, 0.0)}
    for _ in range(repeats):
        for threads, env in envs.items():
            env.reset(seed=0)
            env.step(zero)
            spent[threads] = 0.0
            took = wall(lambda: [env.step(zero) for _ in range(steps)])
            if took < best[threads][0]:
                best[threads] = (took, spent[threads])
    for env in envs.values():
        env.close()
    per = {threads: b[0] / steps / k * 1e6 for threads, b in best.items()}
    physics = {threads: b[1] / steps / k * 1e6 for threads, b in best.items()}
    return {"efficiency": best[1][0] / best[2][0] / 2, "us": per, "physics_us": physics}


def verdict(ok: bool) -> str:
    return "met" if ok else "NOT MET"


def _limit(name: str) -> float | None:
    realistic = any(s in name for s in REALISTIC)
    return TARGETS["closed"] if name in CLOSED_LOOP else TARGETS["realistic"] if realistic else None


def targets(rows, suite_rows, batch, start, long_rows=()) -> None:
    print("\ntargets (issue 17)")
    for label, table in ((f"{rows[0]['seconds']:g} s runs" if rows else "", rows), ("at its own duration", long_rows)):
        for r in table:
            limit = _limit(r["name"])
            if limit is not None:
                ratio = r["logged"] / r["bare"]
                print(f"  {r['name']} ({label}): logged/bare {ratio:.2f} <= {limit}: {verdict(ratio <= limit)}")
    if rows:
        worst = max(rows, key=lambda r: r["logged"] / r["full"])
        added = worst["logged"] / worst["full"] - 1
        print(f"  logging adds <= 5 % to every scenario, {rows[0]['seconds']:g} s runs: worst {worst['name']} "
              f"{added:+.1%}: {verdict(added <= TARGETS['logging'])}")
    if long_rows:
        worst = max(long_rows, key=lambda r: r["logged"] / r["full"])
        added = worst["logged"] / worst["full"] - 1
        print(f"  logging adds <= 5 % to every scenario, at its own duration: worst {worst['name']} "
              f"({worst['seconds']:g} s) {added:+.1%}: {verdict(added <= TARGETS['logging'])}")
    if suite_rows:
        w = max(suite_rows, key=lambda r: r["ratio"])
        print(f"  suite env/physics <= 1.3 on every task: worst {w['task']} {w['ratio']:.2f}: "
              f"{verdict(w['ratio'] <= TARGETS['suite'])}")
    if batch:
        best = max(batch["rollout"], batch["threads"])
        print(f"  2-thread batch >= 0.9 of the machine's ceiling: {best:.2f} / {batch['ceiling']:.2f} = "
              f"{best / batch['ceiling']:.2f}: {verdict(best / batch['ceiling'] >= TARGETS['batch'])}")
    if start:
        print(f"  usv-mj --help {start['help']:.2f} s <= 0.3: {verdict(start['help'] <= TARGETS['help'])}")
        print(f"  1 s usv-mj run, warm caches {start['run']:.2f} s <= 1.0: {verdict(start['run'] <= TARGETS['run1s'])}")


def otter_targets(rows: list[dict]) -> None:
    if not rows:
        return
    pilot, waves, flat = rows
    rtf = lambda r, key: r["seconds"] / r[key]  # noqa: E731
    ratio = pilot["logged"] / pilot["bare"]
    print("\ntargets (issue 15)")
    print(f"  Otter heading autopilot, logged at 100 Hz: {rtf(pilot, 'logged'):.1f}x RT vs bare mj_step "
          f"{rtf(pilot, 'bare'):.1f}x RT, logged/bare {ratio:.2f} <= {ISSUE15['otter']}: "
          f"{verdict(ratio <= ISSUE15['otter'])}")
    for key in ("full", "logged"):
        r = waves[key] / flat[key]
        print(f"  Otter in waves (250 components) / flat water, {key}: {rtf(waves, key):.1f}x vs {rtf(flat, key):.1f}x RT, "
              f"{r:.2f} <= {ISSUE15['waves6']}: {verdict(r <= ISSUE15['waves6'])}")


def cpu_model() -> str:
    try:
        lines = Path("/proc/cpuinfo").read_text().splitlines()
    except OSError:
        return "unknown CPU"
    return next((line.split(":", 1)[1].strip() for line in lines if line.startswith("model name")), "unknown CPU")


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=2.0, help="simulated seconds per scenario (100 hulls: /10)")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--suite-steps", type=int, default=1000)
    parser.add_argument("--batch", type=int, default=16, help="K copies in the batch")
    parser.add_argument("--scenarios", nargs="*", default=None)
    parser.add_argument("--logging-cap", type=float, default=120.0,
                        help="the own-duration logging table: at most this many simulated seconds (100 hulls: /10)")
    parser.add_argument("--skip", nargs="*", default=(), choices=("scenarios", "logging", "otter", "suite", "batch", "start"))
    args = parser.parse_args(argv)
    print(f"MuJoCo {mujoco.__version__}, {os.cpu_count()} CPUs ({cpu_model()}), load {os.getloadavg()[0]:.1f}, "
          f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}; wall clock, best of {args.repeats}")
    rows = []
    if "scenarios" not in args.skip:
        with tempfile.TemporaryDirectory() as tmp:
            for name in args.scenarios or bundled():
                row = scenario_row(name, args.seconds, args.repeats, Path(tmp))
                if row:
                    rows.append(row)
        scenario_table(rows)
    long_rows = []
    if "logging" not in args.skip:
        long_rows = logging_table(args.logging_cap, min(args.repeats, 3), args.scenarios or bundled())
    otter = []
    if "otter" not in args.skip:
        with tempfile.TemporaryDirectory() as tmp:
            otter = otter_rows(args.seconds, args.repeats, Path(tmp))
        print("\nissue 15: the Otter (6 DOF) through Simulation.run")
        scenario_table(otter)
    suite_rows = [] if "suite" in args.skip else suite_table(args.suite_steps, args.repeats)
    batch = None
    if "batch" not in args.skip:
        batch = batch_scaling(args.batch, 2000, args.repeats)
        print(f"\nbatch of {batch['k']} hulls x 2000 steps, efficiency of 2 threads (1.0 = twice one thread): "
              f"mujoco.rollout {batch['rollout']:.2f} (bit-identical to 1 thread: {batch['identical']}), "
              f"two mj_step threads {batch['threads']:.2f}; two CPU-bound processes {batch['ceiling']:.2f}")
        vector = vector_scaling(8, 100, args.repeats)
        batch["vector"] = vector["efficiency"]
        print(f"suite vector env (usv_mj.suite.vector), 8 copies of track.td1, 2 threads: efficiency "
              f"{vector['efficiency']:.2f} ({vector['us'][1]:.1f} us per copy and step on 1 thread, "
              f"{vector['us'][2]:.1f} on 2; of which the physics phase {vector['physics_us'][1]:.1f} and "
              f"{vector['physics_us'][2]:.1f})")
    start = None if "start" in args.skip else bench_startup.measure(args.repeats)
    if start:
        print(f"\nstart: usv-mj --help {start['help']:.2f} s, 1 s usv-mj run open_loop_turn {start['run']:.2f} s "
              f"(best of {args.repeats}, warm caches)")
    targets(rows, suite_rows, batch, start, long_rows)
    otter_targets(otter)
    print(f"\nload average at the end: {' '.join(f'{x:.1f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
