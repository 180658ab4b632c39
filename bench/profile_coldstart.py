"""Where a cold 1 s ``usv-mj run`` spends its time, phase by phase, in fresh interpreters.

    python bench/profile_coldstart.py [--repeats 5] [--scenario open_loop_turn]

Each child runs ``usv_mj.cli.main()`` in-process with ``sys.argv`` = ``usv-mj run SCENARIO
--duration 1 ...`` (as the ``usv-mj`` script does: the command line's lazy imports and
:mod:`usv_mj.cli.startup` included) with timers around: the
imports of the heavy packages (a meta-path hook times each watched module's execution,
children included), the scenario load and validation, the build (``Simulation``; the MJCF
compile, ``usv_mj.scene.build_scene``, inside it), numba's cache loads (``Cache.load_overload``:
the first one includes numba's target-context start), the recorder's setup, scene and close,
``Simulation.run``, the metrics and the summary. Times are the child's process (CPU) time, the
honest figure on a loaded machine, and wall time; the parent prints the median over
``--repeats`` children after one warm-up child (numba's on-disk cache filled, ``__pycache__``
written), and each child's total CPU (``resource``, from spawn to exit).
The wrappers are this script's own (nothing of usv_mj is changed); they cost a few microseconds
each.
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
WATCHED = ("numpy", "mujoco", "glfw", "OpenGL", "numba", "llvmlite.binding", "numba.np.arraymath",
           "scipy.linalg", "importlib.metadata", "mcap", "zstandard", "google.protobuf", "yaml", "tqdm",
           "usv_mj.cli", "usv_mj.run", "usv_mj.coupling", "usv_mj.recording.recorder", "usv_mj.metrics",
           "scipy.interpolate", "matplotlib")
PHASES: dict[str, list[float]] = {}  # name -> [cpu, wall, count]


def _add(name: str, cpu: float, wall: float) -> None:
    row = PHASES.setdefault(name, [0.0, 0.0, 0])
    row[0] += cpu
    row[1] += wall
    row[2] += 1


def timed(name: str, func):
    def wrapper(*args, **kwargs):
        c, w = time.process_time(), time.perf_counter()
        try:
            return func(*args, **kwargs)
        finally:
            _add(name, time.process_time() - c, time.perf_counter() - w)
    wrapper.__wrapped__ = func
    return wrapper


class _ImportTimer:
    """A meta-path finder that times the execution of the watched modules (children included)."""

    def __init__(self, after: dict):
        self.after = after  # module name -> callable(module), run once it is executed

    def find_spec(self, name, path=None, target=None):
        if name not in WATCHED and name not in self.after:
            return None
        sys.meta_path.remove(self)
        try:
            import importlib.util
            spec = importlib.util.find_spec(name)
        finally:
            sys.meta_path.insert(0, self)
        if spec is None or spec.loader is None:
            return spec
        exec_module = spec.loader.exec_module
        hook = self.after.get(name)

        def timed_exec(module):
            c, w = time.process_time(), time.perf_counter()
            exec_module(module)
            if name in WATCHED:
                _add(f"import {name}", time.process_time() - c, time.perf_counter() - w)
            if hook is not None:
                hook(module)
        spec.loader = _Loader(spec.loader, timed_exec)
        return spec


class _Loader:
    def __init__(self, inner, exec_module):
        self._inner, self.exec_module = inner, exec_module

    def create_module(self, spec):
        return self._inner.create_module(spec)

    def __getattr__(self, name):
        return getattr(self._inner, name)


def _wrap(module, attr: str, name: str) -> None:
    owner, _, field = attr.rpartition(".")
    target = module
    for part in owner.split(".") if owner else ():
        target = getattr(target, part)
    setattr(target, field, timed(name, getattr(target, field)))


AFTER = {  # wrappers installed as each module is first executed
    "numba.core.caching": lambda m: _wrap(m, "Cache.load_overload", "numba cache loads (first: target start)"),
    "usv_mj.cli.commands": lambda m: (_wrap(m, "load", "scenario load + validation"),
                                      _wrap(m, "summary", "summary line")),
    "usv_mj.plant": lambda m: _wrap(m, "build_scene", "MJCF build + compile (in build)"),
    "usv_mj.sim": lambda m: (_wrap(m, "Simulation.__init__", "build (Simulation)"),
                             _wrap(m, "Simulation.run", "Simulation.run")),
    "usv_mj.recording.recorder": lambda m: (_wrap(m, "Recorder.__init__", "recorder setup"),
                                            _wrap(m, "Recorder.write_scene", "recorder scene"),
                                            _wrap(m, "Recorder.close", "recorder close")),
    "usv_mj.run": lambda m: (_wrap(m, "metrics.run_metrics", "metrics"), _wrap(m, "write_atomic", "metrics.json")),
}


def _gc_timer():
    import gc
    start = {}

    def callback(phase, info):
        if phase == "start":
            start["c"], start["w"] = time.process_time(), time.perf_counter()
        else:
            _add(f"garbage collections (gen {info['generation']})", time.process_time() - start["c"],
                 time.perf_counter() - start["w"])
    gc.callbacks.append(callback)


def child(scenario: str, out: str) -> None:
    sys.meta_path.insert(0, _ImportTimer(AFTER))
    _gc_timer()
    c0, w0 = time.process_time(), time.perf_counter()
    from usv_mj import cli
    import io
    import contextlib
    sys.argv = ["usv-mj", "run", scenario, "--duration", "1", "--out", out, "--force", "--quiet"]
    with contextlib.redirect_stdout(io.StringIO()):
        code = cli.main()  # no argv: as the usv-mj script calls it (usv_mj.cli.startup included)
    _add("total in process (after interpreter start)", time.process_time() - c0, time.perf_counter() - w0)
    _add("interpreter start (process time before main)", c0, 0.0)
    _add("process time at main's return", time.process_time(), 0.0)
    print(json.dumps({"code": code, "phases": PHASES, "modules": sorted(sys.modules)}))


def _spawn(scenario: str, out: str) -> tuple[dict, float]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(ROOT), env.get("PYTHONPATH", "")) if p)
    env.pop("PYTHONDONTWRITEBYTECODE", None)  # warm caches include __pycache__ (bench_startup.py)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    proc = subprocess.run([sys.executable, __file__, "--child", scenario, out], env=env, capture_output=True,
                          text=True, check=True, cwd=ROOT)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return json.loads(proc.stdout.strip().splitlines()[-1]), cpu


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--scenario", default="open_loop_turn")
    parser.add_argument("--child", nargs=2, metavar=("SCENARIO", "OUT"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        return child(*args.child)
    with tempfile.TemporaryDirectory() as tmp:
        _spawn(args.scenario, str(Path(tmp) / "warm"))
        runs = [_spawn(args.scenario, str(Path(tmp) / f"r{k}")) for k in range(args.repeats)]
    names = list(runs[0][0]["phases"])
    print(f"{args.scenario}, 1 s run, median of {args.repeats} fresh children; load average {os.getloadavg()[0]:.2f}")
    print(f"{'phase':52s} {'CPU ms':>8s} {'wall ms':>8s} {'calls':>5s}")
    for name in names:
        rows = [r["phases"].get(name, [0.0, 0.0, 0]) for r, _ in runs]
        print(f"{name:52s} {statistics.median(r[0] for r in rows) * 1e3:8.0f} "
              f"{statistics.median(r[1] for r in rows) * 1e3:8.0f} {rows[0][2]:5d}")
    at_return = statistics.median(r["phases"]["process time at main's return"][0] for r, _ in runs)
    total = statistics.median(c for _, c in runs)
    print(f"{'after main returns: the interpreter exits':52s} {(total - at_return) * 1e3:8.0f}")
    print(f"{'child CPU from spawn to exit (resource)':52s} {total * 1e3:8.0f}")
    heavy = [m for m in WATCHED if m in runs[0][0]["modules"]]
    print("watched modules imported:", ", ".join(heavy))


if __name__ == "__main__":
    main()
