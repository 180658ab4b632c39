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

import contextlib
import copy
import csv
import hashlib
import json
import math
import os
import shlex
import sys
import time
import tomllib
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from usv_mj.scenario import Scenario, ScenarioError

RESULTS_NAME = "results.csv"
SPEC_NAME = "sweep.json"
LOGS_DIR = "logs"
MAX_RUNS_PER_TASK = 50
TASKS_PER_WORKER = 4          # auto batch size: enough tasks to balance the workers
RAY_MAX_RETRIES = 2           # Ray re-runs a task whose worker process died
_VARY_STREAM = 0x5EED         # mixed into each sample's seed for the variation draws
# Test-only fault injection: "crash-once:<path>" makes the first run that sees no <path> create it
# and kill its worker process (os._exit), as a segfault or the OOM killer would.
FAULT_ENV = "USV_MJ_SWEEP_FAULT"

ADDED_MASS = ("X_udot", "Y_vdot", "Y_rdot", "N_vdot", "N_rdot")
DAMPING = ("X_u", "X_uu", "X_uuu", "Y_v", "Y_vv", "Y_rv", "Y_r", "Y_vr", "Y_rr",
           "N_v", "N_vv", "N_rv", "N_r", "N_vr", "N_rr")
_STATE_TARGETS = tuple(f"{s}[{k}]" for s in ("eta0", "nu0") for k in range(3))
_DISTURBANCE_TARGETS = ("disturbance.scale", "disturbance.phase", "disturbance.time_shift")
_RUN_TARGETS = ("waves.hs", "waves.tp")   # one sea for the fleet: one draw per run
_DISTRIBUTIONS = ("uniform", "normal", "choice")
_SWEEP_KEYS = {"scenario", "runs", "seed", "controllers", "observers", "vary", "simulation", "runs_per_task"}
SCALAR_METRICS = ("rms_position_error", "settling_time", "iae", "ise", "itae", "final_position_error",
                  "observer_rms_error", "disturbance_rms", "control_energy")
VECTOR_METRICS = ("peak_tau", "chattering")
AXES = ("X", "Y", "N")


# --- the sweep file -------------------------------------------------------------------------
@dataclass(frozen=True)
class Variation:
    """One ``[sweep.vary]`` entry: ``target`` drawn from ``dist(args)`` for ``vessels`` (or the run)."""

    target: str
    dist: str
    args: tuple
    vessels: tuple[str, ...] | None   # None: a run-level target (one draw for the whole fleet)

    @property
    def columns(self) -> list[str]:
        return [self.target] if self.vessels is None else [f"{v}.{self.target}" for v in self.vessels]

    def draw(self, rng: np.random.Generator) -> float:
        if self.dist == "uniform":
            return float(rng.uniform(*self.args))
        if self.dist == "normal":
            return float(rng.normal(*self.args))
        return float(self.args[int(rng.integers(len(self.args)))])


@dataclass(frozen=True)
class Law:
    """A grid entry: ``label`` (the row's controller/observer), ``kind`` or a full ``spec``."""

    label: str
    kind: str | None = None     # replace the kind, keep tau_max, default gains (compare.variant)
    spec: dict | None = None    # replace the whole spec (gains included)


@dataclass
class SweepSpec:
    """A validated sweep: the base scenario (simulation overrides applied) and what varies."""

    path: str
    text: str
    scenario: Scenario
    runs: int
    seed: int
    controllers: list[Law]
    observers: list[Law]
    variations: list[Variation]
    runs_per_task: int | None = None

    @property
    def varied_columns(self) -> list[str]:
        return [c for v in self.variations for c in v.columns]

    def sample_seeds(self) -> list[int]:
        """Per-sample seeds, 63-bit, from ``SeedSequence(seed).spawn(runs)``."""
        return [int(s.generate_state(1, np.uint64)[0] >> np.uint64(1))
                for s in np.random.SeedSequence(self.seed).spawn(self.runs)]

    def fingerprint(self) -> str:
        return hashlib.sha256((self.text + "\0" + self.scenario.text).encode()).hexdigest()


def load_sweep(path: str | Path) -> SweepSpec:
    """A sweep from a scenario with a ``[sweep]`` table, or a file ``scenario = "..."`` + ``[sweep]``."""
    from usv_mj import scenario as scenario_mod
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
        raw = tomllib.loads(text)
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise ScenarioError(f"{path}: cannot read the sweep file: {exc}") from None
    if "scenario" in raw:
        extra = sorted(set(raw) - {"scenario", "sweep"})
        if extra:
            raise ScenarioError(f"{path}: {extra[0]}: unknown key in a sweep file; expected scenario and [sweep]")
        name = raw["scenario"]
        if not isinstance(name, str):
            raise ScenarioError(f"{path}: scenario = {name!r}: expected a scenario path or bundled name")
        beside = path.parent / name
        base = scenario_mod.load(beside if beside.is_file() else name)
        table = raw.get("sweep")
    else:
        base = scenario_mod.parse(text, str(path))
        table = base.sweep
    if not isinstance(table, dict):
        raise ScenarioError(f"{path}: sweep = {table!r}: expected a [sweep] table")
    return _spec(str(path), text, base, table)


def _spec(path: str, text: str, base: Scenario, table: dict) -> SweepSpec:
    for key in table:
        if key not in _SWEEP_KEYS - {"scenario"}:
            raise ScenarioError(f"{path}: sweep.{key}: unknown key; expected one of "
                                f"{', '.join(sorted(_SWEEP_KEYS - {'scenario'}))}")
    runs = _int(path, "sweep.runs", table.get("runs"), 1)
    seed = _int(path, "sweep.seed", table.get("seed", base.simulation["seed"]), 0)
    per_task = table.get("runs_per_task")
    if per_task is not None:
        per_task = _int(path, "sweep.runs_per_task", per_task, 1)
    scenario = _simulation_overrides(path, base, table.get("simulation", {}))
    vary = _table(path, "sweep.vary", table.get("vary", {}))
    variations = [_variation(path, key, value, scenario) for key, value in vary.items()]
    return SweepSpec(path=path, text=text, scenario=scenario, runs=runs, seed=seed,
                     controllers=_grid(path, "controllers", table.get("controllers"), scenario),
                     observers=_grid(path, "observers", table.get("observers"), scenario),
                     variations=variations, runs_per_task=per_task)


def _int(path, key, value, low) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise ScenarioError(f"{path}: {key} = {value!r}: expected an integer >= {low}")
    return value


def _table(path, key, value) -> dict:
    if not isinstance(value, dict):
        raise ScenarioError(f"{path}: {key} = {value!r}: expected a table")
    return value


def _simulation_overrides(path, base: Scenario, overrides) -> Scenario:
    overrides = dict(_table(path, "sweep.simulation", overrides))
    sim = base.simulation
    for key in overrides:
        if key not in sim:
            raise ScenarioError(f"{path}: sweep.simulation.{key}: unknown key; "
                                f"expected one of {', '.join(sorted(sim))}")
    # A control rate left at its default (the physics rate) follows a new timestep.
    if "timestep" in overrides and "control_rate" not in overrides \
            and abs(sim["control_rate"] * sim["timestep"] - 1.0) < 1e-9:
        overrides["control_rate"] = 1.0 / overrides["timestep"]
    try:
        return base.with_overrides(**overrides)
    except ScenarioError as exc:
        raise ScenarioError(f"{path}: sweep.simulation: {exc}") from None


def _grid(path, key, value, scenario: Scenario) -> list[Law]:
    from usv_mj.controllers import CONTROLLER_KINDS
    from usv_mj.observers import OBSERVER_KINDS
    kinds = CONTROLLER_KINDS if key == "controllers" else OBSERVER_KINDS
    if value is None:
        return [Law(label=_own_label(scenario, key[:-1]))]
    if not isinstance(value, list) or not value:
        raise ScenarioError(f"{path}: sweep.{key} = {value!r}: expected a non-empty list of kinds or tables")
    laws = []
    for i, entry in enumerate(value):
        kind = entry.get("kind") if isinstance(entry, dict) else entry
        if kind not in kinds:
            raise ScenarioError(f"{path}: sweep.{key}[{i}] = {entry!r}: expected one of {', '.join(kinds)} "
                                f"or a table with such a 'kind'")
        if isinstance(entry, dict):
            spec = {k: v for k, v in entry.items() if k != "label"}
            laws.append(Law(label=str(entry.get("label", kind)), spec=spec))
        else:
            laws.append(Law(label=kind, kind=kind))
    labels = [law.label for law in laws]
    for i, label in enumerate(labels):
        if label in labels[:i] or not label.replace("_", "").isalnum():
            raise ScenarioError(f"{path}: sweep.{key}[{i}] label {label!r}: expected a unique name "
                                f"of letters, digits and '_' (give tables a 'label')")
    return laws


def _closed_loop(scenario: Scenario) -> list[dict]:
    return [v for v in scenario.vessels if v["controller"]["kind"] != "open_loop"] or scenario.vessels


def _own_label(scenario: Scenario, key: str) -> str:
    kinds = {v[key]["kind"] for v in _closed_loop(scenario)}
    return kinds.pop() if len(kinds) == 1 else "scenario"


def _variation(path, target, value, scenario: Scenario) -> Variation:
    from usv_mj.hydrodynamics import PARAM_NAMES
    where = f"sweep.vary.{target}"
    value = _table(path, where, value)
    unknown = sorted(set(value) - {*_DISTRIBUTIONS, "vessels"})
    dists = [d for d in _DISTRIBUTIONS if d in value]
    if unknown or len(dists) != 1:
        raise ScenarioError(f"{path}: {where} = {value!r}: expected exactly one of uniform = [low, high], "
                            f"normal = [mean, std], choice = [values...], and optionally vessels = [names]")
    dist, args = dists[0], value[dists[0]]
    if not isinstance(args, list) or not args or not all(
            isinstance(a, (int, float)) and not isinstance(a, bool) and math.isfinite(a) for a in args) \
            or (dist != "choice" and len(args) != 2) or (dist == "uniform" and args[0] > args[1]) \
            or (dist == "normal" and args[1] < 0):
        raise ScenarioError(f"{path}: {where}.{dist} = {args!r}: expected " + {
            "uniform": "[low, high] with low <= high", "normal": "[mean, std] with std >= 0",
            "choice": "a non-empty list of numbers"}[dist])
    model_targets = {f"model.{p}" for p in (*PARAM_NAMES, "added_mass", "damping")}
    vessel_targets = {*_STATE_TARGETS, *_DISTURBANCE_TARGETS, "reference.time_shift", *model_targets}
    if target in _RUN_TARGETS:
        if "vessels" in value:
            raise ScenarioError(f"{path}: {where}.vessels: {target} is one sea for the whole fleet; drop 'vessels'")
        if not any(s.get("kind") == "waves" for v in scenario.vessels for s in _disturbances(v)):
            raise ScenarioError(f"{path}: {where}: the scenario has no waves disturbance to vary")
        return Variation(target, dist, tuple(float(a) for a in args), None)
    if target not in vessel_targets:
        raise ScenarioError(f"{path}: {where}: unknown target; expected one of eta0[k], nu0[k], "
                            f"{', '.join(_DISTURBANCE_TARGETS)}, reference.time_shift, waves.hs, waves.tp, "
                            f"model.added_mass, model.damping, model.<hull parameter>")
    vessels = _vessels(path, where, value.get("vessels"), scenario, target)
    return Variation(target, dist, tuple(float(a) for a in args), vessels)


def _vessels(path, where, chosen, scenario: Scenario, target: str) -> tuple[str, ...]:
    from usv_mj.environment import ANALYTIC_KINDS
    names = scenario.vessel_names
    if chosen is None:
        chosen = names
    if not isinstance(chosen, list) or not chosen or any(c not in names for c in chosen):
        raise ScenarioError(f"{path}: {where}.vessels = {chosen!r}: expected a list of vessel names from {names}")
    for name in chosen:
        v = scenario.vessels[names.index(name)]
        if target.startswith("disturbance.") and not any(
                s.get("kind") in ANALYTIC_KINDS and s.get("kind") != "none" for s in _disturbances(v)):
            raise ScenarioError(f"{path}: {where}: vessel {name!r} has no analytic disturbance "
                                f"(paper_leader, paper_follower, constant, sinusoids) to vary")
        if target == "reference.time_shift" and v["reference"] is None:
            raise ScenarioError(f"{path}: {where}: vessel {name!r} has no reference to shift")
    return tuple(chosen)


def _disturbances(vessel: dict) -> list[dict]:
    d = vessel["disturbance"]
    return d if isinstance(d, list) else [d]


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
    """The scenario of one run: its controller/observer and the data-level variations applied."""
    from usv_mj.compare import variant
    c, o = spec.controllers[item.controller], spec.observers[item.observer]
    scenario = variant(spec.scenario, c.kind, o.kind)
    for v in scenario.vessels:
        if c.spec is not None and v["controller"]["kind"] != "open_loop":
            v["controller"] = copy.deepcopy(c.spec)
        if o.spec is not None:
            v["observer"] = copy.deepcopy(o.spec)
    by_name = {v["name"]: v for v in scenario.vessels}
    for column, value in values.items():
        name, target = split_column(column, by_name)
        if target in _STATE_TARGETS:
            by_name[name][target[:-3]][int(target[-2])] = value
        elif target in _RUN_TARGETS:
            for vessel in scenario.vessels:
                for s in _disturbances(vessel):
                    if s.get("kind") == "waves":
                        s[target.split(".")[1]] = value
    for name, vessel in by_name.items():
        tweak = {t: values[f"{name}.{t}"] for t in _DISTURBANCE_TARGETS if f"{name}.{t}" in values}
        if tweak:
            vessel["disturbance"] = [_reshaped(s, **tweak) for s in _disturbances(vessel)]
    return scenario


def split_column(column: str, vessel_names) -> tuple[str | None, str]:
    """``"usv0.eta0[1]"`` -> ``("usv0", "eta0[1]")``; a run-level ``"waves.hs"`` -> ``(None, "waves.hs")``."""
    name, _, target = column.partition(".")
    return (name, target) if name in vessel_names else (None, column)


def _reshaped(spec: dict, **tweak) -> dict:
    """An analytic disturbance as an explicit sinusoids spec, scaled/phased/time-shifted:
    s d(t + t_s) with every harmonic's phase advanced by phi."""
    from usv_mj.environment import ANALYTIC_KINDS, analytic_disturbance
    if spec.get("kind") not in ANALYTIC_KINDS or spec["kind"] == "none":
        return spec
    h = analytic_disturbance(spec, "disturbance")
    s, phi, ts = tweak.get("disturbance.scale", 1.0), tweak.get("disturbance.phase", 0.0), \
        tweak.get("disturbance.time_shift", 0.0)
    return {"kind": "sinusoids", "amplitude": (s * h.amplitude).tolist(), "omega": h.omega.tolist(),
            "phase": (h.phase + phi + h.omega * ts).tolist(), "offset": (s * (h.offset + h.ramp * ts)).tolist(),
            "ramp": (s * h.ramp).tolist()}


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


class _TimeShifted:
    """A reference sampled ``shift`` seconds ahead: eta_d(t + shift)."""

    def __init__(self, inner, shift: float):
        if not getattr(inner, "precomputable", True):
            raise ValueError("reference.time_shift: a measured (formation) reference cannot be shifted in time")
        self.inner, self.shift, self.precomputable = inner, shift, True

    def sample(self, t):
        return self.inner.sample(t + self.shift)


def build_simulation(spec: SweepSpec, item: RunItem, values: dict[str, float]):
    """The run's Simulation: the varied scenario, its seed, and the law-side variations.

    The plant keeps the true hull parameters; the observers and controllers are rebuilt with the
    perturbed ones (``model.*``), and references are shifted in time (``reference.time_shift``).
    """
    from usv_mj import hydrodynamics as hd
    from usv_mj.controllers import make_controller
    from usv_mj.observers import make_observer
    from usv_mj.sim import Simulation
    scenario = varied_scenario(spec, item, values)
    sim = Simulation(scenario, seed=item.seed)
    factors = law_params_factors(spec, values)
    shifts = {name: values[f"{name}.reference.time_shift"] for name in sim.names
              if f"{name}.reference.time_shift" in values}
    if not factors and not shifts:
        return sim
    hulls = [h.replace(**{p: getattr(h, p) * f for p, f in factors.get(name, {}).items()})
             for name, h in zip(sim.names, sim.hulls)]
    for g in sim.groups:
        if any(sim.names[i] in factors for i in g.index):
            v = scenario.vessels[g.index[0]]
            kw = dict(dt=sim.control_dt, params=hd.FleetParams(tuple(hulls[i] for i in g.index)), n=len(g.index))
            g.observer, g.controller = make_observer(v["observer"], **kw), make_controller(v["controller"], **kw)
    sim.references = [(_TimeShifted(ref, shifts[sim.names[index[0]]]) if sim.names[index[0]] in shifts else ref, index)
                      for ref, index in sim.references]
    sim.reset()
    return sim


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
            row.update(_metric_cells(result, sim.scenario.simulation["settle_after"]))
    except Exception as exc:  # noqa: BLE001 - a failing run is a row, not a crashed sweep
        row.update(status="error", error=f"{type(exc).__name__}: {exc}".replace("\n", " "))
    row["wall_time"] = time.perf_counter() - started
    return row


def _metric_cells(result, settle_after: float) -> dict:
    from usv_mj.metrics import run_metrics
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
    """Run into ``log_dir/<run_id>.mcap`` through a temporary name, renamed once complete."""
    from usv_mj import recording
    from usv_mj.scene import hull_dimensions
    final = Path(log_dir) / f"{row['run_id']}.mcap"
    tmp = final.with_name(f".{final.name}.{os.getpid()}.tmp")
    meta = {"seed": row["seed"], "scenario": sim.scenario.path, "command": row["command"],
            "sweep": spec.path, "varied": json.dumps({k: row[k] for k in spec.varied_columns})}
    try:
        with recording.Recorder(tmp, vessels=sim.names, scenario_text=sim.scenario.text,
                                scenario_name=Path(sim.scenario.path).name, metadata=meta) as rec:
            rec.write_scene(0.0, hulls={n: hull_dimensions(sim.model, n) for n in sim.names},
                            references=_reference_tracks(sim), obstacles=sim.scenario.obstacles)
            result = sim.run(recorder=rec)
        os.replace(tmp, final)
    finally:
        tmp.unlink(missing_ok=True)
    return result


def _reference_tracks(sim) -> dict:
    t = np.linspace(0.0, sim.scenario.simulation["duration"], 400)
    return {sim.names[i]: np.array([ref.sample(ti)[0, :2] for ti in t]) for ref, index in sim.references for i in index}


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
    from usv_mj.sim import Simulation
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


# --- the results file -----------------------------------------------------------------------
def columns(spec: SweepSpec) -> list[str]:
    """The header of results.csv: identity, varied values, status, metrics, the rerun command."""
    metric = [f"{n}.{k}" for n in spec.scenario.vessel_names for k in
              (*SCALAR_METRICS, *(f"{m}_{a}" for m in VECTOR_METRICS for a in AXES))]
    fleet = ["min_separation", "collisions"] if len(spec.scenario.vessels) > 1 else []
    return ["run_id", "sample", "seed", "controller", "observer", *spec.varied_columns,
            "status", "diverged_at", "error", "wall_time", *metric, *fleet, "command"]


def _cell(value) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else ""
    return str(value)


class ResultsWriter:
    """results.csv, one whole line per row, flushed: a killed sweep leaves only complete rows
    (plus at most one torn last line, which :func:`read_results` drops)."""

    def __init__(self, path: Path, fields: list[str], *, append: bool):
        self.fields = fields
        self._file = open(path, "a" if append else "w", newline="", encoding="utf-8")
        self._csv = csv.writer(self._file, lineterminator="\n")
        if not append:
            self._csv.writerow(fields)
            self._file.flush()

    def write(self, row: dict) -> None:
        self._csv.writerow([_cell(row.get(f)) for f in self.fields])
        self._file.flush()

    def close(self) -> None:
        self._file.close()


def read_results(path: Path) -> tuple[list[str], list[dict[str, str]]]:
    """(header, complete rows) of a results.csv; a torn trailing line is cut off the file."""
    data = path.read_bytes()
    end = data.rfind(b"\n") + 1
    if end < len(data):
        with open(path, "r+b") as f:
            f.truncate(end)
    reader = csv.reader(data[:end].decode("utf-8").splitlines())
    header = next(reader, [])
    rows = [dict(zip(header, r)) for r in reader if len(r) == len(header)]
    return header, rows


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
    """Run the missing rows of ``items`` (default: the whole sweep) into ``out_dir/results.csv``."""
    out_dir.mkdir(parents=True, exist_ok=True)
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
        bar.update(len(rows))
        bar.set_postfix_str(f"diverged {counts['diverged']}, error {counts['error']}", refresh=False)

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


def _bar(quiet: bool, total: int, initial: int):
    from tqdm import tqdm
    show = not quiet and (sys.stderr.isatty() or os.environ.get("USV_MJ_PROGRESS", "") not in ("", "0"))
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
    try:
        ray.init(num_cpus=num_cpus, include_dashboard=False, _node_ip_address="127.0.0.1",
                 log_to_driver=False, configure_logging=False)
        yield ray
    finally:
        ray.shutdown()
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


# --- CLI ------------------------------------------------------------------------------------
def add_subcommands(subparsers) -> None:
    """Register ``sweep`` and ``sweep-report`` on the ``usv-mj`` sub-parsers."""
    p = subparsers.add_parser("sweep", help="Monte-Carlo sweep: seeded variations x controllers x observers")
    p.add_argument("sweep", help="a sweep file, or a scenario with a [sweep] table")
    p.add_argument("--out", required=True, help="output folder: results.csv, sweep.json, logs/")
    p.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                   help="parallel workers (default: the CPU count; 0 = run in this process)")
    p.add_argument("--backend", choices=("local", "ray"), default="local")
    p.add_argument("--address", default=None, help="Ray cluster: 'auto' on a node, ray://host:10001 from outside")
    p.add_argument("--resume", action="store_true", help="complete an interrupted sweep in --out")
    p.add_argument("--keep-logs", action="store_true", help="write DIR/logs/<run_id>.mcap for every run")
    p.add_argument("--seed", type=int, default=None, help="run only the sample with this seed (a row's seed)")
    p.add_argument("--controller", default=None, help="only this controller of the grid")
    p.add_argument("--observer", default=None, help="only this observer of the grid")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=main_sweep)
    r = subparsers.add_parser("sweep-report", help="report.md with box plots, success rates and worst seeds")
    r.add_argument("dir", help="a sweep's output folder")
    r.add_argument("--worst", type=int, default=5, help="worst runs listed per controller x observer")
    r.add_argument("--html", action="store_true", help="also write report.html")
    r.set_defaults(func=main_report)


def _usage(message: str):
    from usv_mj.cli import UsageError
    return UsageError(message)


def main_sweep(args) -> int:
    if args.workers < 0:
        raise _usage(f"--workers {args.workers}: expected an integer >= 0")
    if args.backend == "ray" and args.workers == 0:
        raise _usage("--workers 0 runs in this process: use --backend local")
    if args.address and args.backend != "ray":
        raise _usage("--address needs --backend ray")
    try:
        spec = load_sweep(args.sweep)
        items = plan(spec, seed=args.seed, controller=args.controller, observer=args.observer)
        summary = run_sweep(spec, Path(args.out), items=items, workers=args.workers, backend=args.backend,
                            address=args.address, resume=args.resume, keep_logs=args.keep_logs,
                            quiet=args.quiet, out_label=args.out)
    except ScenarioError as exc:
        raise _usage(str(exc)) from None
    c = summary.counts
    rate = summary.done / summary.elapsed if summary.elapsed > 0 else float("nan")
    print(f"wrote {summary.results}: {summary.done} runs in {summary.elapsed:.1f} s ({rate:.2f} runs/s; "
          f"ok {c['ok']}, diverged {c['diverged']}, error {c['error']}"
          + (f"; {summary.skipped} already done" if summary.skipped else "") + ")")
    return 0


def main_report(args) -> int:
    from usv_mj import sweep_report
    out = Path(args.dir)
    if not (out / RESULTS_NAME).is_file():
        raise _usage(f"{out}: no {RESULTS_NAME} (run usv-mj sweep SWEEP --out {out} first)")
    path = sweep_report.write_report(out, worst=args.worst, with_html=args.html)
    print(f"wrote {path}")
    return 0
