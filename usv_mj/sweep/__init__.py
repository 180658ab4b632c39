"""Monte-Carlo sweeps: many seeded variations of one scenario, over a controller x observer grid.

A ``[sweep]`` table (in a scenario, or in a separate file that names one) declares the runs; the
format, every variation target and the CLI are in docs/sweep.md. In short::

    scenario = "paper_fig10_12_tsm"          # only in a separate sweep file
    [sweep]
    runs = 200                                # samples; each runs for every controller x observer
    seed = 2026                               # base seed: per-sample seeds = SeedSequence(seed).spawn(runs)
    controllers = ["ftfism", "tsm"]           # default: the scenario's own law
    observers = ["ftdo", "eso"]               # default: the scenario's own observer
    simulation = { duration = 20.0 }          # overrides of [simulation]
    [sweep.vary]
    "eta0[1]" = { uniform = [1.0, 3.0] }      # y0 [m]
    "model.added_mass" = { uniform = [-0.2, 0.2] }   # relative error of the laws' model only

Each sample ``i`` has its own 63-bit seed; the varied values are drawn from that seed alone (in
declaration order) and the simulation runs with it, so a row is reproduced by its seed with no
other state (``usv-mj sweep SWEEP --seed S --controller C --observer O``, the row's ``command``).
Every controller x observer combination of a sample sees the same draws (common random numbers).

Runs are batched into tasks for a process pool (``spawn``: MuJoCo and numba are not fork-safe) or
Ray; rows stream into ``DIR/results.csv`` (written whole-line and flushed, so a killed sweep keeps
every finished row and ``--resume`` runs only the missing ones).
"""
from __future__ import annotations

from usv_mj.sweep.execute import Summary, Task, batches, local_ray, plan, run_sweep
from usv_mj.sweep.results import ResultsWriter, columns, read_results
from usv_mj.sweep.runs import (RunItem, build_simulation, draw, law_params_factors, rerun_command, run_batch, run_one,
                               split_column, varied_scenario)
from usv_mj.sweep.spec import (ADDED_MASS, AXES, DAMPING, FAULT_ENV, LOGS_DIR, MAX_RUNS_PER_TASK, RESULTS_NAME,
                               SCALAR_METRICS, SPEC_NAME, VECTOR_METRICS, Law, SweepSpec, Variation, load_sweep)

__all__ = ["Summary", "Task", "batches", "local_ray", "plan", "run_sweep", "ResultsWriter", "columns", "read_results",
           "RunItem", "build_simulation", "draw", "law_params_factors", "rerun_command", "run_batch", "run_one",
           "split_column", "varied_scenario", "ADDED_MASS", "AXES", "DAMPING", "FAULT_ENV", "LOGS_DIR",
           "MAX_RUNS_PER_TASK", "RESULTS_NAME", "SCALAR_METRICS", "SPEC_NAME", "VECTOR_METRICS", "Law", "SweepSpec",
           "Variation", "load_sweep"]
