"""One run of a sweep: its draws, its scenario, its simulation and its row of results."""
from __future__ import annotations

import dataclasses
import json
import os
import shlex
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from usv_mj.compare import variant
from usv_mj.compose import Overrides
from usv_mj.metrics import run_metrics
from usv_mj.registry import DISTURBANCES
from usv_mj.run import record
from usv_mj.scenario import Scenario
from usv_mj.sim import Simulation
from usv_mj.sweep.spec import (_DISTURBANCE_TARGETS, _RUN_TARGETS, _STATE_TARGETS, _VARY_STREAM, ADDED_MASS, AXES,
                               DAMPING, FAULT_ENV, SCALAR_METRICS, VECTOR_METRICS, SweepSpec, is_analytic)


# --- one run --------------------------------------------------------------------------------
@dataclass(frozen=True)
class RunItem:
    """One row to compute: sample index (-1 for a seed given alone), its seed, the grid cell."""

    sample: int
    seed: int
    controller: int
    observer: int

    def run_id(self, spec: SweepSpec) -> str:
        stem = f"{self.sample:05d}" if self.sample >= 0 else f"seed{self.seed}"
        return f"{stem}-{spec.controllers[self.controller].label}-{spec.observers[self.observer].label}"


def draw(spec: SweepSpec, seed: int) -> dict[str, float]:
    """The varied values of the sample with this seed: column -> value, from the seed alone."""
    rng = np.random.default_rng([seed, _VARY_STREAM])
    return {column: var.draw(rng) for var in spec.variations for column in var.columns}


def varied_scenario(spec: SweepSpec, item: RunItem, values: dict[str, float]) -> Scenario:
    """The scenario of one run: its controller/observer and the data-level variations applied
    (a new typed scenario; the sweep's base scenario is left as it is)."""
    c, o = spec.controllers[item.controller], spec.observers[item.observer]
    base = variant(spec.scenario, c.kind, o.kind)
    vessels = {v.name: v for v in base.vessels}
    for name, v in vessels.items():
        changes = {}
        if c.spec is not None and v.controller.kind != "open_loop":
            changes["controller"] = c.spec
        if o.spec is not None:
            changes["observer"] = o.spec
        vessels[name] = v.replace(**changes)
    for column, value in values.items():
        name, target = split_column(column, vessels)
        if target in _STATE_TARGETS:
            key, k = target[:-3], int(target[-2])
            vector = list(getattr(vessels[name], key))
            vector[k] = value
            vessels[name] = vessels[name].replace(**{key: tuple(vector)})
        elif target in _RUN_TARGETS:
            for n, v in vessels.items():
                vessels[n] = v.replace(disturbance=tuple(
                    dataclasses.replace(s, **{target.split(".")[1]: value}) if s.kind == "waves" else s
                    for s in v.disturbance))
    for name, v in vessels.items():
        tweak = {t: values[f"{name}.{t}"] for t in _DISTURBANCE_TARGETS if f"{name}.{t}" in values}
        if tweak:
            vessels[name] = v.replace(disturbance=tuple(_reshaped(s, **tweak) for s in v.disturbance))
    return base.with_vessels(vessels.values())


def split_column(column: str, vessel_names) -> tuple[str | None, str]:
    """``"usv0.eta0[1]"`` -> ``("usv0", "eta0[1]")``; a run-level ``"waves.hs"`` -> ``(None, "waves.hs")``."""
    name, _, target = column.partition(".")
    return (name, target) if name in vessel_names else (None, column)


def _reshaped(spec, **tweak):
    """An analytic disturbance as an explicit sinusoids spec, scaled/phased/time-shifted:
    s d(t + t_s) with every harmonic's phase advanced by phi."""
    if not is_analytic(spec) or spec.kind == "none":
        return spec
    h = DISTURBANCES.build(spec, n=1, rng=None, hulls=None)
    s, phi, ts = tweak.get("disturbance.scale", 1.0), tweak.get("disturbance.phase", 0.0), \
        tweak.get("disturbance.time_shift", 0.0)
    return DISTURBANCES.parse({"kind": "sinusoids", "amplitude": (s * h.amplitude).tolist(), "omega": h.omega.tolist(),
                               "phase": (h.phase + phi + h.omega * ts).tolist(),
                               "offset": (s * (h.offset + h.ramp * ts)).tolist(), "ramp": (s * h.ramp).tolist()},
                              "disturbance")


def law_params_factors(spec: SweepSpec, values: dict[str, float]) -> dict[str, dict[str, float]]:
    """vessel -> {hull parameter: factor (1 + relative error)} for the controller/observer model."""
    out: dict[str, dict[str, float]] = {}
    names = spec.scenario.vessel_names
    for column, value in values.items():
        name, target = split_column(column, names)
        if not target.startswith("model."):
            continue
        group = target[len("model."):]
        for p in {"added_mass": ADDED_MASS, "damping": DAMPING}.get(group, (group,)):
            factors = out.setdefault(name, {})
            factors[p] = factors.get(p, 1.0) * (1.0 + value)
    return out


def build_simulation(spec: SweepSpec, item: RunItem, values: dict[str, float]) -> Simulation:
    """The run's Simulation: the varied scenario, its seed, and the law-side variations as
    :class:`~usv_mj.compose.Overrides` (the plant keeps the true hull parameters; the observers and
    controllers assume the perturbed ones, ``model.*``; references shift, ``reference.time_shift``)."""
    scenario = varied_scenario(spec, item, values)
    factors = law_params_factors(spec, values)
    law_hulls = {v.name: v.hull.replace(**{p: getattr(v.hull, p) * f for p, f in factors[v.name].items()})
                 for v in scenario.vessels if v.name in factors}
    shifts = {name: values[f"{name}.reference.time_shift"] for name in scenario.vessel_names
              if f"{name}.reference.time_shift" in values}
    return Simulation(scenario, seed=item.seed, overrides=Overrides(law_hulls=law_hulls, time_shift=shifts))


def run_one(spec: SweepSpec, item: RunItem, log_dir: str | None = None, out_dir: str = "DIR") -> dict:
    """One row: the run's identity, varied values, status and metrics; never raises for a bad run."""
    values = draw(spec, item.seed)
    row = {"run_id": item.run_id(spec), "sample": item.sample, "seed": item.seed,
           "controller": spec.controllers[item.controller].label,
           "observer": spec.observers[item.observer].label, **values,
           "status": "error", "diverged_at": None, "error": "", "wall_time": None,
           "command": rerun_command(spec, item, out_dir)}
    started = time.perf_counter()
    try:
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore", RuntimeWarning)
            sim = build_simulation(spec, item, values)
            result = _run_logged(sim, spec, row, log_dir) if log_dir else sim.run()
            row.update(_metric_cells(result, sim.scenario.simulation.settle_after))
    except Exception as exc:  # noqa: BLE001 - a failing run is a row, not a crashed sweep
        row.update(status="error", error=f"{type(exc).__name__}: {exc}".replace("\n", " "))
    row["wall_time"] = time.perf_counter() - started
    return row


def _metric_cells(result, settle_after: float) -> dict:
    report = run_metrics(result, settle_after=settle_after)
    cells = {"status": result.status, "diverged_at": report["diverged_at"]}
    for name, m in report["vessels"].items():
        for key in SCALAR_METRICS:
            cells[f"{name}.{key}"] = m.get(key)
        for key in VECTOR_METRICS:
            for axis, value in zip(AXES, m.get(key) or [None] * 3):
                cells[f"{name}.{key}_{axis}"] = value
    if len(report["vessels"]) > 1:
        cells["min_separation"] = report["fleet"]["min_separation"]
        cells["collisions"] = report["fleet"]["collisions"]
    return cells


def _run_logged(sim, spec: SweepSpec, row: dict, log_dir: str):
    """Run into ``log_dir/<run_id>.mcap`` (written as ``<run_id>.mcap.partial``, renamed once complete)."""
    final = Path(log_dir) / f"{row['run_id']}.mcap"
    # A killed earlier attempt's partial log: the row is re-run, and the sweep holds the folder's lock.
    final.with_name(final.name + ".partial").unlink(missing_ok=True)
    meta = {"seed": row["seed"], "scenario": sim.scenario.path, "command": row["command"],
            "sweep": spec.path, "varied": json.dumps({k: row[k] for k in spec.varied_columns})}
    return record(sim, final, meta)


def run_batch(spec: SweepSpec, items: list[RunItem], log_dir: str | None, out_dir: str) -> list[dict]:
    """A task: the rows of ``items`` (worker side; module level so that it pickles)."""
    fault = os.environ.get(FAULT_ENV, "")
    if fault.startswith("crash-once:"):
        marker = Path(fault.split(":", 1)[1])
        if not marker.exists():
            marker.touch()
            os._exit(70)
    _warm_up(spec)
    return [run_one(spec, item, log_dir, out_dir) for item in items]


_WARM: set[str] = set()


def _warm_up(spec: SweepSpec) -> None:
    """Once per worker process: load the numba caches and MuJoCo with one control step of the base
    scenario, so that the first row's ``wall_time`` is that of its run alone."""
    key = spec.fingerprint()
    if key in _WARM:
        return
    _WARM.add(key)
    try:
        sim = Simulation(spec.scenario, seed=0)
        sim.run(duration=sim.control_dt)
    except Exception:  # noqa: BLE001 - a broken scenario shows up in the rows instead
        pass


def rerun_command(spec: SweepSpec, item: RunItem, out_dir: str) -> str:
    """The one command that reruns this row alone (with its MCAP log)."""
    c, o = spec.controllers[item.controller].label, spec.observers[item.observer].label
    return shlex.join(["usv-mj", "sweep", spec.path, "--out", f"{out_dir}/rerun-{item.run_id(spec)}",
                       "--seed", str(item.seed), "--controller", c, "--observer", o, "--keep-logs"])
