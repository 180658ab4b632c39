"""Where a bare ``mj_step`` of each bundled scenario spends its time, and what MuJoCo switches save.

    python bench/profile_step.py [--steps 3000] [--scenarios NAME ...] [--flags]

For each bundled scenario: MuJoCo's own timers (``data.timer``) over ``--steps`` bare steps of
the model ``Simulation`` builds (hydrodynamic callback installed, zero control), per hull-step
in microseconds, and the wall cost per hull-step; then the CPU cost per hull-step with every
MuJoCo stage on (``before``) and with the switches ``usv_mj.scene.switch_off_unused`` set
(``after``), and whether the trajectory is bit-identical. With ``--flags``, each candidate disable flag
alone: its cost per hull-step beside the model as built (interleaved, best of 3) and whether the
trajectory (qpos, qvel after ``--steps`` steps from the scenario's start, with the control the
scenario's first control step sets) stays bit-identical. Last, the CPU cost per hull-step with
MuJoCo's own stage timers (its system clock, ``clock on``) against usv_mj's default clock that
reads 0 (``usv_mj/clock.py``, ``clock off``), interleaved, best of 5, and whether the trajectory is
bit-identical. (The timers table runs with MuJoCo's clock on; every other table with it off, as
``Simulation`` runs.)
"""
from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from usv_mj import clock  # noqa: E402
from usv_mj.scenario import ScenarioError, bundled, load  # noqa: E402
from usv_mj.sim import Simulation  # noqa: E402

TIMERS = ("STEP", "FORWARD", "POSITION", "POS_KINEMATICS", "POS_INERTIA", "POS_COLLISION", "COL_BROAD",
          "COL_NARROW", "POS_MAKE", "POS_PROJECT", "VELOCITY", "ACTUATION", "CONSTRAINT", "ADVANCE")
CANDIDATES = ("MIDPHASE", "SENSOR", "CONSTRAINT", "CONTACT", "GRAVITY", "WARMSTART", "ISLAND",
              "FILTERPARENT", "EULERDAMP", "REFSAFE", "LIMIT", "EQUALITY", "FRICTIONLOSS")


def simulation(name: str) -> Simulation | None:
    try:
        return Simulation(load(name))
    except ScenarioError:
        return None  # a sweep file among the bundled scenarios


def timers(sim: Simulation, steps: int) -> dict[str, float]:
    """MuJoCo's timers per hull-step [us] over ``steps`` bare steps from the scenario's start."""
    sim.reset()
    sim.step_control(0.0)
    m, d = sim.model, sim.data
    clock.mujoco_timers(True)
    for t in d.timer:
        t.duration, t.number = 0.0, 0
    start = time.perf_counter()
    mujoco.mj_step(m, d, nstep=steps)
    wall = time.perf_counter() - start
    clock.mujoco_timers(False)
    out = {name: d.timer[getattr(mujoco.mjtTimer, f"mjTIMER_{name}")].duration * 1e6 / steps / sim.n
           for name in TIMERS}
    out["wall"] = wall * 1e6 / steps / sim.n
    return out


def trajectory(sim: Simulation, steps: int) -> tuple[bytes, float]:
    sim.reset()
    sim.step_control(0.0)
    start = time.process_time()
    mujoco.mj_step(sim.model, sim.data, nstep=steps)
    cpu = time.process_time() - start
    return sim.data.qpos.tobytes() + sim.data.qvel.tobytes(), cpu * 1e6 / steps / sim.n


def before_after(sim: Simulation, steps: int, repeats: int = 5) -> tuple[float, float, bool]:
    """CPU us per hull-step with every MuJoCo stage on (before scene.switch_off_unused) and as built."""
    m = sim.model
    built, best = m.opt.disableflags, {0: np.inf, 1: np.inf}
    states = {}
    for _ in range(repeats):
        for key, flags in ((0, 0), (1, built)):
            m.opt.disableflags = flags
            states[key], cost = trajectory(sim, steps)
            best[key] = min(best[key], cost)
    m.opt.disableflags = built
    again, _ = trajectory(sim, steps)
    if again != states[1]:
        return best[0], best[1], None  # the bare step from a reset is not reproducible (state kept over reset)
    return best[0], best[1], states[0] == states[1]


def clock_cost(sim: Simulation, steps: int, repeats: int = 5) -> tuple[float, float, bool]:
    """CPU us per hull-step with MuJoCo's clock timing each stage, and with usv_mj's (reads 0)."""
    best, states = {True: np.inf, False: np.inf}, {}
    for _ in range(repeats):
        for on in (True, False):
            clock.mujoco_timers(on)
            states[on], cost = trajectory(sim, steps)
            best[on] = min(best[on], cost)
    clock.mujoco_timers(False)
    return best[True], best[False], states[True] == states[False]


def flag_table(sim: Simulation, steps: int) -> list[tuple[str, float, float, bool]]:
    """(flag, cost with it, cost without, bit-identical) for each candidate disable flag alone."""
    m = sim.model
    base_flags = m.opt.disableflags
    rows = []
    for flag in CANDIDATES:
        bit = int(getattr(mujoco.mjtDisableBit, f"mjDSBL_{flag}"))
        if base_flags & bit:
            continue
        costs = {False: np.inf, True: np.inf}
        states = {}
        for _ in range(3):
            for on in (False, True):
                m.opt.disableflags = base_flags | bit if on else base_flags
                states[on], cost = trajectory(sim, steps)
                costs[on] = min(costs[on], cost)
        m.opt.disableflags = base_flags
        rows.append((flag, costs[True], costs[False], states[True] == states[False]))
    return rows


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--scenarios", nargs="*", default=None)
    parser.add_argument("--flags", action="store_true", help="also try each disable flag alone")
    args = parser.parse_args(argv)
    print(f"MuJoCo {mujoco.__version__}; us per hull-step, {args.steps} bare steps (callback installed)")
    print(f"{'scenario':38s} {'n':>3} {'wall':>6} " + " ".join(f"{t.lower()[:10]:>10}" for t in TIMERS))
    sims = {}
    for name in args.scenarios or bundled():
        sim = simulation(name)
        if sim is None:
            continue
        sims[name] = sim
        steps = args.steps if sim.n < 50 else args.steps // 10
        t = timers(sim, steps)
        m = sim.model
        print(f"{name:38s} {sim.n:3d} {t['wall']:6.2f} " + " ".join(f"{t[k]:10.3f}" for k in TIMERS)
              + f"   ngeom {m.ngeom} nsensor {m.nsensor} disable {m.opt.disableflags:#x}")
    print(f"\n{'scenario':38s} {'before':>7} {'after':>7} {'saves':>6} bit-identical   (CPU us per hull-step)")
    for name, sim in sims.items():
        before, after, same = before_after(sim, args.steps if sim.n < 50 else args.steps // 10)
        same = "n/a: not reproducible after reset" if same is None else same
        print(f"{name:38s} {before:7.2f} {after:7.2f} {1 - after / before:+6.0%} {same}")
    print(f"\n{'scenario':38s} {'clock on':>8} {'clock off':>9} {'saves':>6} bit-identical   (CPU us per hull-step)")
    for name, sim in sims.items():
        on, off, same = clock_cost(sim, args.steps if sim.n < 50 else args.steps // 10)
        print(f"{name:38s} {on:8.2f} {off:9.2f} {1 - off / on:+6.0%} {same}")
    if args.flags:
        print(f"\n{'scenario':38s} {'flag':>12} {'with':>7} {'without':>7} {'saves':>6} bit-identical")
        for name, sim in sims.items():
            steps = args.steps if sim.n < 50 else args.steps // 10
            for flag, on, off, same in flag_table(sim, steps):
                print(f"{name:38s} {flag:>12} {on:7.3f} {off:7.3f} {1 - on / off:+6.0%} {same}")


if __name__ == "__main__":
    main()
