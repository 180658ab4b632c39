"""The sweep file: what varies, over which controller x observer grid (docs/sweep.md)."""
from __future__ import annotations

import dataclasses

import hashlib
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from usv_mj.registry import CONTROLLERS, OBSERVERS
from usv_mj.scenario import Scenario, ScenarioError, SimulationSpec
from usv_mj.specs import SpecError, parse as parse_spec


def is_analytic(spec) -> bool:
    """A disturbance evaluated as d(t) inside the callback (usv_mj.environment)."""
    return getattr(type(spec), "effect", None) == "analytic"


RESULTS_NAME = "results.csv"
SPEC_NAME = "sweep.json"
LOGS_DIR = "logs"
MAX_RUNS_PER_TASK = 50
TASKS_PER_WORKER = 4          # auto batch size: enough tasks to balance the workers
MAX_RUNS = 100_000            # sweep.runs: seeds are planned up front (a resource cap, not physics)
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
    spec: object | None = None  # replace the whole spec (gains included): a typed spec of the family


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
    runs = _int(path, "sweep.runs", table.get("runs"), 1, MAX_RUNS)
    seed = _int(path, "sweep.seed", table.get("seed", base.simulation.seed), 0)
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


def _int(path, key, value, low, high=None) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < low or (high is not None and value > high):
        bound = f" and <= {high}" if high is not None else ""
        raise ScenarioError(f"{path}: {key} = {value!r}: expected an integer >= {low}{bound}")
    return value


def _table(path, key, value) -> dict:
    if not isinstance(value, dict):
        raise ScenarioError(f"{path}: {key} = {value!r}: expected a table")
    return value


def _simulation_overrides(path, base: Scenario, overrides) -> Scenario:
    overrides = _table(path, "sweep.simulation", overrides)
    sim = base.simulation
    # A control rate at the physics rate follows a new timestep.
    if "timestep" in overrides and "control_rate" not in overrides and abs(sim.control_hz * sim.timestep - 1.0) < 1e-9:
        overrides = {**overrides, "control_rate": None}
    try:
        merged = {f.name: getattr(sim, f.name) for f in dataclasses.fields(sim)}
        return dataclasses.replace(base, simulation=parse_spec(SimulationSpec, {**_set(merged), **overrides},
                                                               "sweep.simulation"))
    except SpecError as exc:
        raise ScenarioError(f"{path}: {exc}") from None


def _set(values: dict) -> dict:
    """Spec values as a table (fields left at None dropped)."""
    return {k: (list(v) if isinstance(v, tuple) else v) for k, v in values.items() if v is not None}


def _grid(path, key, value, scenario: Scenario) -> list[Law]:
    registry = CONTROLLERS if key == "controllers" else OBSERVERS
    kinds = registry.names()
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
            try:
                spec = registry.parse({k: v for k, v in entry.items() if k != "label"}, f"sweep.{key}[{i}]")
            except SpecError as exc:
                raise ScenarioError(f"{path}: {exc}") from None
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
    return [v for v in scenario.vessels if v.controller.kind != "open_loop"] or list(scenario.vessels)


def _own_label(scenario: Scenario, key: str) -> str:
    kinds = {getattr(v, key).kind for v in _closed_loop(scenario)}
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
        if not any(s.kind == "waves" for v in scenario.vessels for s in v.disturbance):
            raise ScenarioError(f"{path}: {where}: the scenario has no waves disturbance to vary")
        return Variation(target, dist, tuple(float(a) for a in args), None)
    if target not in vessel_targets:
        raise ScenarioError(f"{path}: {where}: unknown target; expected one of eta0[k], nu0[k], "
                            f"{', '.join(_DISTURBANCE_TARGETS)}, reference.time_shift, waves.hs, waves.tp, "
                            f"model.added_mass, model.damping, model.<hull parameter>")
    vessels = _vessels(path, where, value.get("vessels"), scenario, target)
    return Variation(target, dist, tuple(float(a) for a in args), vessels)


def _vessels(path, where, chosen, scenario: Scenario, target: str) -> tuple[str, ...]:
    names = scenario.vessel_names
    if chosen is None:
        chosen = names
    if not isinstance(chosen, list) or not chosen or any(c not in names for c in chosen):
        raise ScenarioError(f"{path}: {where}.vessels = {chosen!r}: expected a list of vessel names from {names}")
    for name in chosen:
        v = scenario.vessels[names.index(name)]
        if target.startswith("disturbance.") and not any(
                is_analytic(s) and s.kind != "none" for s in v.disturbance):
            raise ScenarioError(f"{path}: {where}: vessel {name!r} has no analytic disturbance "
                                f"(paper_leader, paper_follower, constant, sinusoids) to vary")
        if target == "reference.time_shift" and v.reference is None:
            raise ScenarioError(f"{path}: {where}: vessel {name!r} has no reference to shift")
    return tuple(chosen)
