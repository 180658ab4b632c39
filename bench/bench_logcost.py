"""What MCAP logging adds to a bundled scenario's run, and where the logged run's extra time goes.

    python bench/bench_logcost.py [scenario ...] [--seconds 2] [--repeats 5]

Per scenario (default: paper_fig10_12_tsm, paper_fig13_15_formation, station_keeping_storm), as
``bench/run_all.py`` measures "logging adds" (``Simulation.run`` against ``usv_mj.run.record`` of
the same simulation, 2 s simulated, 0.2 s for 100 hulls, interleaved, best of ``--repeats``):

* ``logging adds`` in wall time, in process CPU time (both threads: what a loaded machine pays) and
  in the main thread's CPU time (what an idle second core would leave of it);
* the logged run's phases on the main thread (best of the repeats, ms of wall time): before the
  first compiled call (``setup``: file, metadata, scene, schemas, the first instant), the Python
  between the compiled calls beyond the unlogged run's, after the last call (``close``: the last
  block, the last chunk's zstd, the summary), and the writer thread's CPU time per run
  (``usv_mj.recording.pending``'s jobs; ``surfaces`` the ``/sea/surface`` messages among it); the
  same phases in the main thread's CPU time (what it costs there, waits for the writer or the GIL
  left out), and how many blocks the recorder handed to its writer thread in the last logged run.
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
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from runs import full_and_logged  # noqa: E402
from usv_mj.fastloop_plan import PlantLoop  # noqa: E402
from usv_mj.recording import blocks, mcap_writer, pending  # noqa: E402
from usv_mj.recording import sea as sea_log  # noqa: E402
from usv_mj.scenario import load  # noqa: E402
from usv_mj.sim import Simulation  # noqa: E402

DEFAULT = ("paper_fig10_12_tsm", "paper_fig13_15_formation", "station_keeping_storm")


class Probe:
    """Wall time of the compiled calls (first start, last end, sum) and the writer thread's CPU."""

    def __init__(self):
        self.calls, self.thread_cpu, self.surface_cpu, self.hand_overs = [], 0.0, 0.0, 0
        real_call, real_encode = PlantLoop.call, blocks.StateBlocks.encode
        real_add, real_surface = mcap_writer.FastWriter.add_encoded, sea_log.SurfaceRecords._surface
        probe = self

        def call(self, *a, **k):
            start, cpu = time.perf_counter(), time.thread_time()
            try:
                return real_call(self, *a, **k)
            finally:
                probe.calls.append((start, time.perf_counter(), cpu, time.thread_time()))

        def on_thread(real, attr):
            def timed(self, *a, **k):
                if threading.current_thread() is threading.main_thread():
                    return real(self, *a, **k)
                start = time.thread_time()
                try:
                    return real(self, *a, **k)
                finally:
                    setattr(probe, attr, getattr(probe, attr) + time.thread_time() - start)
            return timed
        PlantLoop.call = call
        real_hand = pending.Pending.hand_over

        def hand_over(self, *a, **k):
            probe.hand_overs += 1
            return real_hand(self, *a, **k)
        pending.Pending.hand_over = hand_over
        blocks.StateBlocks.encode = on_thread(real_encode, "thread_cpu")
        mcap_writer.FastWriter.add_encoded = on_thread(real_add, "thread_cpu")
        sea_log.SurfaceRecords._surface = on_thread(real_surface, "surface_cpu")

    def run(self, fn) -> tuple:
        """(wall, process cpu, main cpu, then before the first call, between calls, after the last
        call: in wall time, then in the main thread's cpu time)."""
        self.calls.clear()
        w, c, m = time.perf_counter(), time.process_time(), time.thread_time()
        fn()
        w1, c1, m1 = time.perf_counter(), time.process_time(), time.thread_time()
        calls = self.calls or [(w1, w1, m1, m1)]
        out = [w1 - w, c1 - c, m1 - m]
        for start, end, a, b in ((w, w1, 0, 1), (m, m1, 2, 3)):
            first, last = calls[0][a], calls[-1][b]
            inside = sum(x[b] - x[a] for x in calls)
            out += [first - start, (last - first) - inside, end - last]
        return tuple(out)


def measure(name: str, seconds: float, repeats: int, tmp: Path, probe: Probe) -> None:
    base = load(name)
    sim_s = seconds if len(base.vessels) < 50 else seconds / 10
    sim = Simulation(base.with_simulation(duration=sim_s))

    full, logged = full_and_logged(sim, tmp / f"{name}.mcap")
    logged()  # the encoder's numba cache, the writer thread
    full()
    best = {"full": [float("inf")] * 9, "logged": [float("inf")] * 9}
    thread = surface = float("inf")
    for _ in range(repeats):
        for key, fn in (("full", full), ("logged", logged)):
            probe.thread_cpu = probe.surface_cpu = 0.0
            probe.hand_overs = 0
            best[key] = [min(b, x) for b, x in zip(best[key], probe.run(fn))]
        thread, surface = min(thread, probe.thread_cpu), min(surface, probe.surface_cpu)
        hand_overs = probe.hand_overs
    f, g = best["full"], best["logged"]
    print(f"{name}: {len(base.vessels)} hull(s), {sim_s:g} s; full {f[0] * 1e3:.1f} ms wall {f[1] * 1e3:.1f} ms cpu; "
          f"logging adds {g[0] / f[0] - 1:+.1%} wall, {g[1] / f[1] - 1:+.1%} process cpu, "
          f"{g[2] / f[2] - 1:+.1%} main-thread cpu")
    print(f"  main thread, logged - full [ms]: setup {(g[3] - f[3]) * 1e3:+.2f}, between calls {(g[4] - f[4]) * 1e3:+.2f}, "
          f"close {(g[5] - f[5]) * 1e3:+.2f}; in main-thread cpu: setup {(g[6] - f[6]) * 1e3:+.2f}, between calls "
          f"{(g[7] - f[7]) * 1e3:+.2f}, close {(g[8] - f[8]) * 1e3:+.2f}; writer thread cpu {thread * 1e3:.2f} ms "
          f"(surfaces {surface * 1e3:.2f}); {hand_overs} blocks handed to it")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenarios", nargs="*", default=DEFAULT)
    parser.add_argument("--seconds", type=float, default=2.0)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    probe = Probe()
    with open("/proc/loadavg") as f:
        print("loadavg", f.read().strip())
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.scenarios:
            measure(name, args.seconds, args.repeats, Path(tmp), probe)


if __name__ == "__main__":
    main()
