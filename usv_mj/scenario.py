"""Scenario files (TOML): parsed, validated, with errors that name the file, key, value and expectation.

```toml
[simulation]
duration = 60.0          # s
timestep = 0.001         # s, physics step (RK4)
log_rate = 100.0         # Hz, rate of the /<vessel>/state channel
control_rate = 1000.0    # Hz, default 1/timestep; must divide the physics rate
seed = 0
settle_after = 10.0      # s, metrics such as the RMS error start here

[[vessels]]
name = "usv0"
model = "cybership2"
eta0 = [0.0, 0.0, 0.0]   # x [m], y [m], psi [rad], world frame, z up
nu0 = [0.0, 0.0, 0.0]    # u [m/s], v [m/s], r [rad/s], body frame
controller = { kind = "open_loop", tau = [2.0, 0.5, 0.3] }
params = { x_g = 0.046 } # overrides of the model's hydrodynamic preset
```
"""
from __future__ import annotations

import copy
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from usv_mj import hydrodynamics as hd

SCENARIOS_DIR = Path(__file__).resolve().parent / "scenarios"
if not SCENARIOS_DIR.is_dir():  # running from a source checkout
    SCENARIOS_DIR = Path(__file__).resolve().parent.parent / "scenarios"


class ScenarioError(ValueError):
    """A scenario that cannot run; the message names the file, the key, the value, the expectation."""


_SIMULATION_DEFAULTS = {"duration": 60.0, "timestep": 0.001, "log_rate": 100.0, "control_rate": None,
                        "seed": 0, "settle_after": 10.0, "integrator": "RK4"}
_VESSEL_DEFAULTS = {"model": "cybership2", "eta0": [0.0, 0.0, 0.0], "nu0": [0.0, 0.0, 0.0],
                    "controller": {"kind": "open_loop", "tau": [0.0, 0.0, 0.0]}, "observer": {"kind": "none"},
                    "reference": None, "disturbance": {"kind": "none"}, "params": {},
                    "actuators": {"kind": "generalized"}, "sensors": None, "preset": "cybership2"}
_TOP_KEYS = {"simulation", "vessels", "formation", "obstacles", "video", "name", "description", "sweep"}
INTEGRATORS = ("RK4", "Euler", "implicitfast")


@dataclass
class Scenario:
    """A validated scenario: plain data (dicts and lists), the source text and its path."""

    path: str
    text: str
    name: str
    simulation: dict[str, Any]
    vessels: list[dict[str, Any]]
    formation: dict[str, Any] | None = None
    obstacles: list[dict[str, Any]] = field(default_factory=list)
    video: dict[str, Any] = field(default_factory=dict)
    sweep: dict[str, Any] | None = None

    @property
    def vessel_names(self) -> list[str]:
        return [v["name"] for v in self.vessels]

    def hull_params(self, vessel: dict) -> hd.HullParams:
        return hd.PRESETS[vessel["preset"]]().replace(**vessel["params"])

    def with_overrides(self, **simulation) -> "Scenario":
        clone = copy.deepcopy(self)
        clone.simulation.update({k: v for k, v in simulation.items() if v is not None})
        _check_simulation(clone.path, clone.simulation)
        return clone


def resolve(path_or_name: str | Path) -> Path:
    """A scenario path, or the name of a bundled scenario (``paper_fig13_15_formation``)."""
    path = Path(path_or_name)
    if path.is_file():
        return path
    bundled = SCENARIOS_DIR / (path.name if path.suffix == ".toml" else f"{path.name}.toml")
    if bundled.is_file():
        return bundled
    raise ScenarioError(f"{path}: cannot read the scenario file: no such file "
                        f"(bundled scenarios: {', '.join(sorted(p.stem for p in SCENARIOS_DIR.glob('*.toml')))})")


def load(path_or_name: str | Path) -> Scenario:
    path = resolve(path_or_name)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"{path}: cannot read the scenario file: {exc}") from None
    return parse(text, str(path))


def parse(text: str, path: str = "<string>") -> Scenario:
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML: {exc}") from None
    _no_unknown(path, "", raw, _TOP_KEYS)
    simulation = {**_SIMULATION_DEFAULTS, **_table(path, "simulation", raw.get("simulation", {}))}
    _no_unknown(path, "simulation.", simulation, _SIMULATION_DEFAULTS)
    _check_simulation(path, simulation)
    vessels_raw = raw.get("vessels")
    if not isinstance(vessels_raw, list) or not vessels_raw:
        raise ScenarioError(f"{path}: vessels = {vessels_raw!r}: expected at least one [[vessels]] table")
    vessels = [_vessel(path, i, v) for i, v in enumerate(vessels_raw)]
    names = [v["name"] for v in vessels]
    for i, name in enumerate(names):
        if name in names[:i]:
            raise ScenarioError(f"{path}: vessels[{i}].name = {name!r}: expected a unique name")
    obstacles = [_obstacle(path, i, o) for i, o in enumerate(raw.get("obstacles", []))]
    formation = raw.get("formation")
    if formation is not None:
        formation = _table(path, "formation", formation)
        leader = formation.get("leader")
        if leader not in names:
            raise ScenarioError(f"{path}: formation.leader = {leader!r}: expected one of the vessel names {names}")
    return Scenario(path=path, text=text, name=raw.get("name", Path(path).stem), simulation=simulation,
                    vessels=vessels, formation=formation, obstacles=obstacles,
                    video=_table(path, "video", raw.get("video", {})), sweep=raw.get("sweep"))


def _table(path, key, value) -> dict:
    if not isinstance(value, dict):
        raise ScenarioError(f"{path}: {key} = {value!r}: expected a table")
    return dict(value)


def _no_unknown(path, prefix, table, allowed) -> None:
    for key in table:
        if key not in allowed:
            raise ScenarioError(f"{path}: {prefix}{key}: unknown key; expected one of {', '.join(sorted(allowed))}")


def _number(path, key, value, *, positive=False, nonnegative=False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ScenarioError(f"{path}: {key} = {value!r}: expected a finite number")
    if positive and value <= 0:
        raise ScenarioError(f"{path}: {key} = {value!r}: expected a positive number")
    if nonnegative and value < 0:
        raise ScenarioError(f"{path}: {key} = {value!r}: expected a number >= 0")
    return float(value)


def vector(path, key, value, length=3) -> list[float]:
    if not isinstance(value, list) or len(value) != length:
        raise ScenarioError(f"{path}: {key} = {value!r}: expected a list of {length} numbers")
    return [_number(path, f"{key}[{i}]", x) for i, x in enumerate(value)]


def _check_simulation(path, sim) -> None:
    for key in ("duration", "timestep", "log_rate"):
        sim[key] = _number(path, f"simulation.{key}", sim[key], positive=True)
    sim["settle_after"] = _number(path, "simulation.settle_after", sim["settle_after"], nonnegative=True)
    if isinstance(sim["seed"], bool) or not isinstance(sim["seed"], int) or sim["seed"] < 0:
        raise ScenarioError(f"{path}: simulation.seed = {sim['seed']!r}: expected an integer >= 0")
    if sim["integrator"] not in INTEGRATORS:
        raise ScenarioError(f"{path}: simulation.integrator = {sim['integrator']!r}: expected one of {INTEGRATORS}")
    rate = sim["control_rate"]
    physics_rate = 1.0 / sim["timestep"]
    if rate is None:
        sim["control_rate"] = physics_rate
    else:
        rate = _number(path, "simulation.control_rate", rate, positive=True)
        ratio = physics_rate / rate
        if abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 1:
            raise ScenarioError(f"{path}: simulation.control_rate = {rate!r}: expected the physics rate "
                                f"{physics_rate:g} Hz divided by a whole number")
        sim["control_rate"] = rate
    ratio = physics_rate / sim["log_rate"]
    if sim["log_rate"] > physics_rate or abs(ratio - round(ratio)) > 1e-6:
        raise ScenarioError(f"{path}: simulation.log_rate = {sim['log_rate']!r}: expected the physics rate "
                            f"{physics_rate:g} Hz divided by a whole number")


def _spec(path, key, value, default_kind=None) -> dict | None:
    """A component spec: a table with a string ``kind`` (or a list of them, for disturbances)."""
    if value is None:
        return None
    if isinstance(value, list):
        return [_spec(path, f"{key}[{i}]", v) for i, v in enumerate(value)]
    if not isinstance(value, dict) or not isinstance(value.get("kind", default_kind), str):
        raise ScenarioError(f"{path}: {key} = {value!r}: expected a table with a string 'kind'")
    return dict(value)


def _vessel(path, index, raw) -> dict:
    where = f"vessels[{index}]"
    if not isinstance(raw, dict):
        raise ScenarioError(f"{path}: {where} = {raw!r}: expected a table")
    _no_unknown(path, f"{where}.", raw, {"name", *_VESSEL_DEFAULTS})
    vessel = {**copy.deepcopy(_VESSEL_DEFAULTS), **raw}
    name = vessel.get("name", f"usv{index}")
    if not isinstance(name, str) or not name.isidentifier():
        raise ScenarioError(f"{path}: {where}.name = {name!r}: expected an identifier such as 'usv0'")
    vessel["name"] = name
    from usv_mj.scene import available_models
    models = available_models()
    if vessel["model"] not in models:
        raise ScenarioError(f"{path}: {where}.model = {vessel['model']!r}: unknown model; expected one of {models}")
    if vessel["preset"] not in hd.PRESETS:
        raise ScenarioError(f"{path}: {where}.preset = {vessel['preset']!r}: expected one of {sorted(hd.PRESETS)}")
    vessel["eta0"] = vector(path, f"{where}.eta0", vessel["eta0"])
    vessel["nu0"] = vector(path, f"{where}.nu0", vessel["nu0"])
    params = _table(path, f"{where}.params", vessel["params"])
    for key, value in params.items():
        if key not in hd.PARAM_NAMES:
            raise ScenarioError(f"{path}: {where}.params.{key}: unknown hydrodynamic parameter; "
                                f"expected one of {', '.join(hd.PARAM_NAMES)}")
        params[key] = _number(path, f"{where}.params.{key}", value)
    try:
        hd.PRESETS[vessel["preset"]]().replace(**params)
    except hd.ParameterError as exc:
        raise ScenarioError(f"{path}: {where}.params: {exc}") from None
    vessel["params"] = params
    for key in ("controller", "observer", "reference", "disturbance", "actuators"):
        vessel[key] = _spec(path, f"{where}.{key}", vessel[key])
    if vessel["actuators"]["kind"] not in ("generalized", "thrusters"):
        raise ScenarioError(f"{path}: {where}.actuators.kind = {vessel['actuators']['kind']!r}: "
                            f"expected 'generalized' or 'thrusters'")
    if vessel["sensors"] is not None:
        vessel["sensors"] = _table(path, f"{where}.sensors", vessel["sensors"])
    return vessel


def _obstacle(path, index, raw) -> dict:
    where = f"obstacles[{index}]"
    from usv_mj.scene import OBSTACLE_KINDS
    if not isinstance(raw, dict):
        raise ScenarioError(f"{path}: {where} = {raw!r}: expected a table")
    _no_unknown(path, f"{where}.", raw, {"kind", "name", "pos", "radius", "size", "height", "yaw_deg"})
    if raw.get("kind") not in OBSTACLE_KINDS:
        raise ScenarioError(f"{path}: {where}.kind = {raw.get('kind')!r}: expected one of {OBSTACLE_KINDS}")
    out = {"kind": raw["kind"], "name": raw.get("name", f"obstacle{index}"),
           "pos": vector(path, f"{where}.pos", raw.get("pos"), 2)}
    for key, default in (("radius", 0.5), ("height", 0.5), ("yaw_deg", 0.0)):
        out[key] = _number(path, f"{where}.{key}", raw.get(key, default), positive=key != "yaw_deg")
    out["size"] = vector(path, f"{where}.size", raw.get("size", [0.5, 0.5]), 2)
    return out
