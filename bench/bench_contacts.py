"""What contacts cost a run: how often the loop hands a contact to Python, and logging beside it.

    python bench/bench_contacts.py [--seconds 20] [--repeats 3]

For the bundled scenarios whose hulls touch (``head_on``, the saturated formations), prints the
calls of ``ContactMonitor.update`` in one run (the compiled blocks return for each; before
usv_mj/fastloop_contacts.py they returned after every control period with a contact, since then
only when the set of touching body pairs changes), the events recorded, and ``Simulation.run``
without and with the MCAP recorder (wall clock, best of ``--repeats``, interleaved) with what
logging adds. The same script runs on an older tree (``git worktree``) for a before/after.
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from runs import full_and_logged, wall  # noqa: E402
from usv_mj import monitors, run as usv_run  # noqa: E402
from usv_mj.scenario import load  # noqa: E402
from usv_mj.sim import Simulation  # noqa: E402

NAMES = ("head_on", "paper_fig13_15_formation_saturated", "paper_fig13_15_formation_saturated_antiwindup")


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args(argv)
    calls = [0]
    update = monitors.ContactMonitor.update

    def counted(self, data, recorder=None):
        calls[0] += 1
        return update(self, data, recorder)
    monitors.ContactMonitor.update = counted
    print(f"{'scenario':46s} {'sim s':>6} {'monitor calls':>13} {'events':>6} {'full s':>7} {'logged s':>8} "
          f"{'logging adds':>12}")
    with tempfile.TemporaryDirectory() as tmp:
        for name in NAMES:
            sim = Simulation(load(name).with_simulation(duration=args.seconds))
            calls[0] = 0
            sim.run()
            monitor_calls, events = calls[0], len(sim.contacts.events)
            sim.reset()
            usv_run.record(sim, Path(tmp) / "warmup.mcap", {"bench": True})
            runs = full_and_logged(sim, Path(tmp) / "a.mcap")
            full, logged = (min(wall(fn) for _ in range(args.repeats)) for fn in runs)
            print(f"{name:46s} {args.seconds:6.1f} {monitor_calls:13d} {events:6d} {full:7.3f} {logged:8.3f} "
                  f"{logged / full - 1:+12.1%}")


if __name__ == "__main__":
    main()
