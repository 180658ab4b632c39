"""Running a sweep: planning rows, batching them into tasks, a local process pool or Ray."""
from __future__ import annotations

import contextlib
import json
import math
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from usv_mj.recording.files import lock_folder
from usv_mj.scenario import ScenarioError
from usv_mj.sweep import ray_watchdog
from usv_mj.sweep.results import ResultsWriter, columns, read_results
from usv_mj.sweep.runs import RunItem, draw, rerun_command, run_batch
from usv_mj.sweep.spec import (LOGS_DIR, MAX_RUNS_PER_TASK, RAY_MAX_RETRIES, RESULTS_NAME, SPEC_NAME, TASKS_PER_WORKER,
                               Law, SweepSpec)


# --- running --------------------------------------------------------------------------------
@dataclass
class Task:
    items: list[RunItem]
    attempt: int = 0


def plan(spec: SweepSpec, *, seed: int | None = None, controller: str | None = None,
         observer: str | None = None) -> list[RunItem]:
    """Every row of the sweep, or those of one seed (and grid cell) given alone."""
    seeds = spec.sample_seeds()
    samples = [(i, s) for i, s in enumerate(seeds)]
    if seed is not None:
        samples = [(seeds.index(seed) if seed in seeds else -1, seed)]
    cs = _select(spec.controllers, controller, "--controller")
    os_ = _select(spec.observers, observer, "--observer")
    return [RunItem(i, s, c, o) for i, s in samples for c in cs for o in os_]


def _select(laws: list[Law], label: str | None, flag: str) -> list[int]:
    labels = [law.label for law in laws]
    if label is None:
        return list(range(len(laws)))
    if label not in labels:
        raise ScenarioError(f"{flag} {label}: not in the sweep's grid; expected one of {', '.join(labels)}")
    return [labels.index(label)]


def batches(items: list[RunItem], workers: int, runs_per_task: int | None) -> list[Task]:
    size = runs_per_task or max(1, min(MAX_RUNS_PER_TASK, math.ceil(len(items) / (TASKS_PER_WORKER * max(1, workers)))))
    return [Task(items[k:k + size]) for k in range(0, len(items), size)]


@dataclass
class Summary:
    total: int
    skipped: int
    counts: dict
    elapsed: float
    results: Path

    @property
    def done(self) -> int:
        return sum(self.counts.values())


def run_sweep(spec: SweepSpec, out_dir: Path, *, items: list[RunItem] | None = None, workers: int = 1,
              backend: str = "local", address: str | None = None, resume: bool = False,
              keep_logs: bool = False, quiet: bool = True, out_label: str | None = None) -> Summary:
    """Run the missing rows of ``items`` (default: the whole sweep) into ``out_dir/results.csv``.

    ``out_dir`` is locked while the sweep runs: a second sweep into it fails at once
    (:class:`usv_mj.recording.files.FolderBusy`)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    lock = lock_folder(out_dir)
    try:
        return _run_sweep(spec, out_dir, items, workers, backend, address, resume, keep_logs, quiet, out_label)
    finally:
        os.close(lock)


def _run_sweep(spec, out_dir, items, workers, backend, address, resume, keep_logs, quiet, out_label) -> Summary:
    items = plan(spec) if items is None else items
    fields = columns(spec)
    results = out_dir / RESULTS_NAME
    done = _prepare(spec, out_dir, fields, resume)
    todo = [it for it in items if it.run_id(spec) not in done]
    log_dir = None
    if keep_logs:
        (out_dir / LOGS_DIR).mkdir(exist_ok=True)
        log_dir = str(out_dir / LOGS_DIR)
    writer = ResultsWriter(results, fields, append=bool(done) or (resume and results.exists()))
    counts = {"ok": 0, "diverged": 0, "error": 0}
    bar = _bar(quiet, len(items), len(items) - len(todo))
    started = time.perf_counter()

    def on_rows(rows):
        for row in rows:
            writer.write(row)
            counts[row["status"]] = counts.get(row["status"], 0) + 1
        bar.set_postfix_str(f"diverged {counts['diverged']}, error {counts['error']}", refresh=False)
        bar.update(len(rows))

    try:
        tasks = batches(todo, workers, spec.runs_per_task)
        args = (log_dir, out_label or str(out_dir))
        if backend == "ray":
            _run_ray(spec, todo, args, on_rows, workers, address)
        elif workers == 0:
            for task in tasks:
                on_rows(run_batch(spec, task.items, *args))
        else:
            _run_local(spec, tasks, args, on_rows, workers)
    finally:
        writer.close()
        bar.close()
    return Summary(len(items), len(items) - len(todo), counts, time.perf_counter() - started, results)


def _prepare(spec: SweepSpec, out_dir: Path, fields: list[str], resume: bool) -> set[str]:
    """The run ids already in results.csv (with --resume), after checking it is this sweep's."""
    results, meta = out_dir / RESULTS_NAME, out_dir / SPEC_NAME
    stamp = {"sweep": spec.path, "fingerprint": spec.fingerprint(), "columns": fields}
    if results.exists() and not resume:
        raise ScenarioError(f"{results}: already exists; pass --resume to complete it, or choose another --out")
    if resume and results.exists():
        old = json.loads(meta.read_text()) if meta.exists() else {}
        header, rows = read_results(results)
        if old.get("fingerprint") != stamp["fingerprint"] or header != fields:
            raise ScenarioError(f"{results}: written by a different sweep (or sweep file/scenario since "
                                f"edited); cannot --resume it into {spec.path}")
        return {r["run_id"] for r in rows}
    meta.write_text(json.dumps(stamp, indent=2) + "\n")
    return set()


class _Lines:
    """Progress as plain lines on stderr (not a terminal: a pipe, a log file, CI), one each 10 %
    of the runs: a long sweep does not look hung. The bar's methods that the sweep calls."""

    def __init__(self, total: int, initial: int):
        self.total, self.n, self._postfix, self._next = total, initial, "", 0.1

    def update(self, k: int) -> None:
        self.n += k
        if self.total and self.n / self.total >= self._next - 1e-12:
            print(f"sweep: {self.n}/{self.total} runs ({100 * self.n / self.total:.0f}%){self._postfix}",
                  file=sys.stderr, flush=True)
            self._next = (int(10 * self.n / self.total) + 1) / 10

    def set_postfix_str(self, text: str, refresh: bool = False) -> None:
        self._postfix = f", {text}" if text else ""

    def close(self) -> None:
        pass


def _bar(quiet: bool, total: int, initial: int):
    from tqdm import tqdm
    show = not quiet and (sys.stderr.isatty() or os.environ.get("USV_MJ_PROGRESS", "") not in ("", "0"))
    if not quiet and not show:
        return _Lines(total, initial)
    return tqdm(total=total, initial=initial, unit="run", desc="sweep", disable=not show, smoothing=0.1,
                dynamic_ncols=True)


def _error_rows(spec: SweepSpec, task: Task, message: str, out_label: str) -> list[dict]:
    rows = []
    for item in task.items:
        rows.append({"run_id": item.run_id(spec), "sample": item.sample, "seed": item.seed,
                     "controller": spec.controllers[item.controller].label,
                     "observer": spec.observers[item.observer].label, **draw(spec, item.seed),
                     "status": "error", "error": message, "command": rerun_command(spec, item, out_label)})
    return rows


def _run_local(spec, tasks: list[Task], args, on_rows, workers: int) -> None:
    """A spawn process pool; a batch whose worker died is resubmitted once (in a fresh pool).

    ``spawn``, not ``fork``: the parent has MuJoCo and numba loaded (threads, GL state), which a
    forked child must not inherit. On Ctrl-C the queued batches are cancelled, not waited for.
    """
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed
    queue = tasks
    while queue:
        retry = []
        pool = ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"))
        try:
            futures = {pool.submit(run_batch, spec, t.items, *args): t for t in queue}
            for future in as_completed(futures):
                task = futures[future]
                try:
                    rows = future.result()
                except Exception as exc:  # noqa: BLE001 - BrokenProcessPool, pickling, ...
                    if task.attempt == 0:
                        retry.append(Task(task.items, attempt=1))
                        continue
                    rows = _error_rows(spec, task, f"worker failed twice: {type(exc).__name__}: {exc}", args[1])
                on_rows(rows)
        except BaseException:
            pool.shutdown(wait=False, cancel_futures=True)
            raise
        pool.shutdown(wait=True)
        queue = retry


# Ray's single-node mode (the default on macOS/Windows): with it off, a local instance takes
# 127.0.0.1 as its node IP and every server (GCS, raylet, agents, workers) listens on loopback
# only; with it on (Linux default), ray.init(_node_ip_address="127.0.0.1") still resolves the
# node IP to an external interface and the gRPC servers listen on all of them.
_RAY_CLUSTER_ENV = "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"


@contextlib.contextmanager
def local_ray(num_cpus: int):
    """A local Ray instance bound to 127.0.0.1 (no dashboard, no usage stats), shut down on exit."""
    saved = {k: os.environ.get(k) for k in (_RAY_CLUSTER_ENV, "RAY_USAGE_STATS_ENABLED")}
    os.environ[_RAY_CLUSTER_ENV] = "0"
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    import ray
    from ray._private import ray_constants
    cluster = ray_constants.ENABLE_RAY_CLUSTER   # read at import: an already imported Ray needs this
    ray_constants.ENABLE_RAY_CLUSTER = False
    watchdog = None
    try:
        ray.init(num_cpus=num_cpus, include_dashboard=False, _node_ip_address="127.0.0.1",
                 log_to_driver=False, configure_logging=False)
        watchdog = ray_watchdog.watch(ray_watchdog.node_pids())  # a SIGKILLed driver leaves none behind
        yield ray
    finally:
        ray.shutdown()
        ray_watchdog.release(watchdog)
        ray_constants.ENABLE_RAY_CLUSTER = cluster
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


def _run_ray(spec, todo: list[RunItem], args, on_rows, workers: int, address: str | None) -> None:
    """Ray tasks (``max_retries`` covers dead workers) on the cluster at ``address``, on an already
    initialised Ray, or on a local instance (:func:`local_ray`) started and stopped here."""
    try:
        import ray
    except ImportError:
        raise ScenarioError("--backend ray: Ray is not installed (pip install 'usv-mj[ray]')") from None
    with contextlib.ExitStack() as stack:
        if not ray.is_initialized():
            if address:
                os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
                try:
                    ray.init(address=address, log_to_driver=False)
                except Exception as exc:  # noqa: BLE001 - ConnectionError, grpc errors, ...
                    raise ScenarioError(f"--address {address}: cannot connect to Ray: "
                                        f"{type(exc).__name__}: {exc}".splitlines()[0]) from None
                stack.callback(ray.shutdown)
            else:
                stack.enter_context(local_ray(max(1, workers)))
        cpus = int(ray.cluster_resources().get("CPU", workers)) if address else workers
        remote = ray.remote(num_cpus=1, max_retries=RAY_MAX_RETRIES)(run_batch)
        spec_ref = ray.put(spec)
        pending = {remote.remote(spec_ref, t.items, *args): t for t in batches(todo, cpus, spec.runs_per_task)}
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                task = pending.pop(ref)
                try:
                    rows = ray.get(ref)
                except Exception as exc:  # noqa: BLE001 - retries exhausted: rows, not a crash
                    rows = _error_rows(spec, task, f"ray task failed: {type(exc).__name__}: {exc}"[:500], args[1])
                on_rows(rows)
