"""Start-up time of the command line: ``usv-mj --help`` and a 1 s ``usv-mj run``, warm caches.

    python bench/bench_startup.py [--repeats 3] [--importtime]

Each is a fresh interpreter (``python -m usv_mj.cli``, as the ``usv-mj`` script runs it), timed
from spawn to exit, best of ``--repeats`` after one warm-up run (numba's on-disk cache filled),
wall clock and the child's CPU time (user + system: robust to other jobs on the machine).
"Warm caches" include Python's bytecode cache: the children run with ``PYTHONDONTWRITEBYTECODE``
removed from their environment (the warm-up writes ``__pycache__``, as any first run or
``pip install`` does); ``--no-bytecode`` keeps the caller's setting (then, with it set, every
run compiles usv_mj's sources again, ~0.1-0.2 s).
``--importtime`` also prints the ten slowest imports of the run (``python -X importtime``).
Targets (issue 17): --help <= 0.3 s; a 1 s run <= 1.0 s.
"""
from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


BYTECODE = True  # children may write and read __pycache__ (main(): --no-bytecode turns it off)


def _env() -> dict:
    env = dict(os.environ)  # MUJOCO_GL as the user has it (unset: the renderer probes only for --video)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(ROOT), env.get("PYTHONPATH", "")) if p)
    if BYTECODE:
        env.pop("PYTHONDONTWRITEBYTECODE", None)
    return env


def _cli(*args: str, extra: tuple[str, ...] = (), cpu: bool = False):
    """Wall seconds and stderr of one child; with ``cpu``, (wall, its user + system CPU seconds)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, *extra, "-m", "usv_mj.cli", *args], env=_env(), capture_output=True,
                          text=True, check=True, cwd=ROOT)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if cpu:
        return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, proc.stderr


def _run_args(tmp: str, k: int) -> tuple[str, ...]:
    return ("run", "open_loop_turn", "--duration", "1", "--out", str(Path(tmp) / f"r{k}"))


def measure(repeats: int = 3) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        _cli("--help")
        _cli(*_run_args(tmp, 0))  # warm-up: fills numba's cache if it is empty
        helps = [_cli("--help", cpu=True) for _ in range(repeats)]
        runs = [_cli(*_run_args(tmp, k + 1), cpu=True) for k in range(repeats)]
    return {"help": min(w for w, _ in helps), "run": min(w for w, _ in runs),
            "help_cpu": min(c for _, c in helps), "run_cpu": min(c for _, c in runs)}


def slowest_imports(count: int = 10) -> list[tuple[float, str]]:
    with tempfile.TemporaryDirectory() as tmp:
        _, err = _cli(*_run_args(tmp, 0), extra=("-X", "importtime"))
    rows = []
    for line in err.splitlines():
        parts = line.removeprefix("import time:").split("|")
        if line.startswith("import time:") and len(parts) == 3 and parts[0].strip().isdigit():
            rows.append((int(parts[0]) / 1e6, parts[2].strip()))
    return sorted(rows, reverse=True)[:count]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--importtime", action="store_true")
    parser.add_argument("--no-bytecode", action="store_true", help="keep the caller's PYTHONDONTWRITEBYTECODE")
    args = parser.parse_args()
    global BYTECODE
    BYTECODE = not args.no_bytecode
    r = measure(args.repeats)
    print(f"bytecode cache {'on' if BYTECODE or not os.environ.get('PYTHONDONTWRITEBYTECODE') else 'off'}; "
          f"load average {os.getloadavg()[0]:.2f}")
    print(f"usv-mj --help: {r['help']:.2f} s wall, {r['help_cpu']:.2f} s CPU (target 0.3); "
          f"1 s usv-mj run: {r['run']:.2f} s wall, {r['run_cpu']:.2f} s CPU (target 1.0)")
    if args.importtime:
        for seconds, name in slowest_imports():
            print(f"  {seconds * 1e3:7.1f} ms self  {name}")


if __name__ == "__main__":
    main()
