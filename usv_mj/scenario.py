"""Scenario files (TOML) -> a typed, frozen :class:`Scenario`, every value checked at load.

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
model = "cybership2"     # a registered vessel (models/<model>/), or a path to a vessel folder or
                         # vessel .toml, relative to this file (usv_mj.vessels.get)
eta0 = [0.0, 0.0, 0.0]   # x [m], y [m], psi [rad], world frame, z up
nu0 = [0.0, 0.0, 0.0]    # u [m/s], v [m/s], r [rad/s], body frame
controller = { kind = "open_loop", tau = [2.0, 0.5, 0.3] }
params = { x_g = 0.046 } # overrides of the vessel's hull parameters
```

Every component table (``reference``, ``disturbance``, ``observer``, ``controller``, ``actuators``,
``sensors``) is parsed by its family's registry (:mod:`usv_mj.registry`) into that kind's typed
spec; every error is raised here, before any MuJoCo model is built, as one line naming the file,
the key path, the value and what was expected::

    s.toml: vessels[1].controller.k_s = -1.0: expected a number > 0
"""
from __future__ import annotations

import dataclasses
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from usv_mj import hydrodynamics as hd
from usv_mj import vessels as vessel_registry
from usv_mj.formation import FormationSpec, check_formation
from usv_mj.environment import parse_disturbances
from usv_mj.scenario_checks import check_dynamics
from usv_mj.registry import ACTUATORS, CONTROLLERS, OBSERVERS, REFERENCES, SENSORS
from usv_mj.sensors import DEFAULT_KIND as SENSORS_DEFAULT_KIND
from usv_mj.specs import SpecError, field, join, parse as parse_spec, spec

__all__ = ["Scenario", "SimulationSpec", "VesselSpec", "ObstacleSpec", "VideoSpec", "ScenarioError", "load",
           "parse", "resolve", "bundled", "SCENARIOS_DIR", "MAX_VESSELS", "MAX_OBSTACLES"]

SCENARIOS_DIR = Path(__file__).resolve().parent / "scenarios"
if not SCENARIOS_DIR.is_dir():  # running from a source checkout
    SCENARIOS_DIR = Path(__file__).resolve().parent.parent / "scenarios"

MAX_VESSELS = 1000     # vessels in one scenario
MAX_OBSTACLES = 500    # static obstacles in one scene
MAX_NESTING = 64       # tables/arrays inside each other
_DEFAULT_MODEL = vessel_registry.DEFAULT


class ScenarioError(ValueError):
    """A scenario that cannot run; the message names the file, the key, the value, the expectation."""


@spec
class SimulationSpec:
    """``[simulation]``: duration, rates, seed and integrator of a run."""

    duration: float = field(60.0, unit="s", gt=0, le=1e7, doc="simulated time")
    timestep: float = field(0.001, unit="s", ge=1e-5, le=1.0, doc="physics step")
    log_rate: float = field(100.0, unit="Hz", gt=0, doc="rate of the /<vessel>/state channel")
    control_rate: float | None = field(None, unit="Hz", gt=0, doc="zero-order-hold control rate; none: 1/timestep")
    seed: int = field(0, ge=0, doc="seed of every random draw (sea, sensors)")
    settle_after: float = field(10.0, unit="s", ge=0, doc="metrics such as the RMS error start here")
    integrator: Literal["RK4", "Euler", "implicitfast"] = field("RK4", doc="MuJoCo's integrator")
    max_speed: float | None = field(None, unit="m/s", gt=0, le=1e8,
                                    doc="stop the run (status stopped) when a hull's |[u, v]| exceeds it; none: report only")
    state_rate: float | None = field(None, unit="Hz", gt=0, doc="rate of the log's /<vessel>/state, /pose and /tf "
                                     "(a large fleet's lighter log; metrics keep log_rate): log_rate divided by a "
                                     "whole number; none: log_rate")

    def check(self) -> None:
        physics = 1.0 / self.timestep
        rate = physics if self.control_rate is None else self.control_rate
        ratio = physics / rate
        if abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 1:
            raise SpecError("control_rate", self.control_rate,
                            f"expected the physics rate {physics:g} Hz divided by a whole number")
        ratio = physics / self.log_rate
        if self.log_rate > physics or abs(ratio - round(ratio)) > 1e-6:
            raise SpecError("log_rate", self.log_rate, f"expected the physics rate {physics:g} Hz divided by a whole number")
        ratio = self.log_rate / (self.state_rate or self.log_rate)
        if ratio < 1 - 1e-9 or abs(ratio - round(ratio)) > 1e-6:
            raise SpecError("state_rate", self.state_rate, f"expected log_rate {self.log_rate:g} Hz divided by a whole number")

    @property
    def state_every(self) -> int:
        """Log records per state record: log_rate / state_rate (1 without a ``state_rate``)."""
        return 1 if self.state_rate is None else max(1, round(self.log_rate / self.state_rate))

    @property
    def control_hz(self) -> float:
        """The control rate [Hz] (the physics rate when ``control_rate`` is not given)."""
        return 1.0 / self.timestep if self.control_rate is None else self.control_rate


@spec
class ObstacleSpec:
    """``[[obstacles]]``: a static obstacle (cylinder: radius; box: half extents ``size``; sphere)."""

    kind: Literal["cylinder", "box", "sphere"] = field(doc="shape")
    name: str = field("", doc="MJCF body name; default obstacle<i>")
    pos: tuple[float, float] = field(unit="m", doc="centre in the world frame")
    radius: float = field(0.5, unit="m", gt=0, le=1e4)
    size: tuple[float, float] = field((0.5, 0.5), unit="m", gt=0, le=1e4, doc="box half extents x, y")
    height: float = field(0.5, unit="m", gt=0, le=1e3)
    yaw_deg: float = field(0.0, unit="deg", doc="box yaw")


@spec
class VideoSpec:
    """``[video]``: defaults of ``--video`` / ``replay`` (command-line options override them)."""

    camera: str = field("top", doc="top, chase:<vessel>, or a fixed camera of the scene")
    width: int = field(640, unit="px", ge=16, le=3840)
    height: int = field(480, unit="px", ge=16, le=2160)
    fps: float = field(30.0, unit="1/s", gt=0, le=240)


@dataclass(frozen=True)
class VesselSpec:
    """One ``[[vessels]]`` entry, every component a typed spec of its family."""

    name: str
    model: str
    eta0: tuple[float, float, float]
    nu0: tuple[float, float, float]
    reference: Any | None
    disturbance: tuple[Any, ...]
    observer: Any
    controller: Any
    actuators: Any
    sensors: Any | None
    params: tuple[tuple[str, float], ...]  # hull parameter overrides, in file order
    hull: hd.HullParams                    # the vessel's hull with the overrides applied

    @property
    def definition(self):
        """The vessel's :class:`usv_mj.vessels.VesselDefinition` (its folder)."""
        return vessel_registry.get(self.model)

    def replace(self, **changes) -> "VesselSpec":
        return dataclasses.replace(self, **changes)


@dataclass(frozen=True)
class Scenario:
    """A validated scenario: typed specs, the source text and its path."""

    path: str
    text: str
    name: str
    description: str
    simulation: SimulationSpec
    vessels: tuple[VesselSpec, ...]
    formation: FormationSpec | None = None
    obstacles: tuple[ObstacleSpec, ...] = ()
    video: VideoSpec = VideoSpec()
    sweep: dict | None = None  # the raw [sweep] table, validated by usv_mj.sweep

    @property
    def vessel_names(self) -> list[str]:
        return [v.name for v in self.vessels]

    def with_simulation(self, **changes) -> "Scenario":
        """A copy with ``[simulation]`` values changed (``None`` values ignored), re-validated."""
        changes = {k: v for k, v in changes.items() if v is not None}
        try:
            simulation = dataclasses.replace(self.simulation, **changes)
        except SpecError as exc:
            raise ScenarioError(f"{self.path}: {exc.at('simulation')}") from None
        except TypeError as exc:
            raise ScenarioError(f"{self.path}: simulation: {exc}") from None
        return dataclasses.replace(self, simulation=simulation)

    def with_vessels(self, vessels) -> "Scenario":
        return dataclasses.replace(self, vessels=tuple(vessels))


def bundled() -> list[str]:
    """Names of the bundled scenarios."""
    return sorted(p.stem for p in SCENARIOS_DIR.glob("*.toml"))


def resolve(path_or_name: str | Path) -> Path:
    """A scenario path, or the name of a bundled scenario (``paper_fig13_15_formation``)."""
    path = Path(path_or_name)
    if path.is_file():
        return path
    bundled_path = SCENARIOS_DIR / (path.name if path.suffix == ".toml" else f"{path.name}.toml")
    if bundled_path.is_file() and path.parent == Path("."):
        return bundled_path
    raise ScenarioError(f"{path}: cannot read the scenario file: no such file "
                        f"(bundled scenarios: {', '.join(bundled())})")


def load(path_or_name: str | Path) -> Scenario:
    path = resolve(path_or_name)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"{path}: cannot read the scenario file: {exc}") from None
    return parse(text, str(path))


def parse(text: str, path: str = "<string>") -> Scenario:
    """The scenario of ``text``; any bad value raises :class:`ScenarioError` (file: key = value: expected)."""
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML: {exc}") from None
    except RecursionError:
        raise ScenarioError(f"{path}: not valid TOML: nested too deeply") from None
    try:
        _check_depth(raw, "", 0)
        return _scenario(path, text, _vessel_paths(raw, Path(path).parent))
    except SpecError as exc:
        raise ScenarioError(f"{path}: {exc}") from None


def _vessel_paths(raw: dict, base: Path) -> dict:
    """``raw`` with each vessel's ``model`` that is a path (``usv_mj.vessels.is_path``: a vessel
    folder or ``.toml`` file, ``model = "../examples/vessels/harbour_usv"``) made absolute from the
    scenario file's folder ``base``; registered names are left as they are."""
    entries = raw.get("vessels")
    if not isinstance(entries, list):
        return raw
    fixed = [dict(e, model=str((base / e["model"]).absolute()))
             if isinstance(e, dict) and vessel_registry.is_path(e.get("model")) else e for e in entries]
    return dict(raw, vessels=fixed)


def _check_depth(value, where: str, depth: int) -> None:
    if depth > MAX_NESTING:
        raise SpecError.missing(where, f"nested more than {MAX_NESTING} levels deep")
    if isinstance(value, dict):
        for key, item in value.items():
            _check_depth(item, join(where, str(key)), depth + 1)
    elif isinstance(value, list):
        for i, item in enumerate(value[:MAX_VESSELS + 1]):
            _check_depth(item, f"{where}[{i}]", depth + 1)


_TOP_KEYS = ("name", "description", "simulation", "vessels", "formation", "obstacles", "video", "sweep")


def _scenario(path: str, text: str, raw: dict) -> Scenario:
    for key in raw:
        if key not in _TOP_KEYS:
            raise SpecError.missing(key, f"unknown key; expected one of {', '.join(_TOP_KEYS)}")
    for key in ("name", "description"):
        if not isinstance(raw.get(key, ""), str):
            raise SpecError(key, raw[key], "expected a string")
    simulation = parse_spec(SimulationSpec, raw.get("simulation", {}), "simulation")
    vessels = _vessels(raw.get("vessels"))
    names = [v.name for v in vessels]
    formation = None
    if "formation" in raw:
        formation = parse_spec(FormationSpec, raw["formation"], "formation")
        six = [i for i, v in enumerate(vessels) if v.definition.dynamics != "planar_3dof"]
        if six:
            raise SpecError.missing("formation", f"expected planar_3dof vessels only (the formation laws use planar "
                                    f"hulls); vessels[{six[0]}] ({vessels[six[0]].model}) is {vessels[six[0]].definition.dynamics}")
        check_formation(formation, names, [v.reference is not None for v in vessels])
    _check_references(vessels, formation)
    obstacles = _obstacles(raw.get("obstacles", []), names)
    video = parse_spec(VideoSpec, raw.get("video", {}), "video")
    if video.camera.startswith("chase:") and video.camera[6:] not in names:
        raise SpecError("video.camera", video.camera, f"expected top, a scene camera, or chase:<vessel> of {names}")
    sweep = raw.get("sweep")
    if sweep is not None and not isinstance(sweep, dict):
        raise SpecError("sweep", sweep, "expected a table")
    return Scenario(path=path, text=text, name=raw.get("name", Path(path).stem), description=raw.get("description", ""),
                    simulation=simulation, vessels=vessels, formation=formation, obstacles=obstacles, video=video,
                    sweep=sweep)


def _vessels(raw) -> tuple[VesselSpec, ...]:
    if not isinstance(raw, list) or not raw:
        raise SpecError("vessels", raw, "expected at least one [[vessels]] table")
    if len(raw) > MAX_VESSELS:
        raise SpecError.missing("vessels", f"{len(raw)} vessels: expected at most {MAX_VESSELS}")
    out = []
    for i, entry in enumerate(raw):
        vessel = _vessel(f"vessels[{i}]", i, entry)
        if vessel.name in (v.name for v in out):
            raise SpecError(f"vessels[{i}].name", vessel.name, "expected a unique name")
        out.append(vessel)
    _check_prefixes([v.name for v in out])
    return tuple(out)


def _check_references(vessels, formation) -> None:
    """A closed-loop controller tracks something: its own reference, or a formation slot."""
    for i, v in enumerate(vessels):
        follower = formation is not None and v.name != formation.leader
        tracks = getattr(type(v.controller), "tracks_reference", True) and v.controller.kind != "open_loop"
        if v.reference is None and tracks and not follower:
            raise SpecError.missing(f"vessels[{i}].reference", f"missing; controller {v.controller.kind!r} tracks a "
                                    "reference (give one, or make the vessel a formation follower)")


def _check_prefixes(names: list[str]) -> None:
    """MJCF elements are named ``<vessel>_<element>``: refuse a name that is a reserved MuJoCo name."""
    for i, name in enumerate(names):
        if name == "world":
            raise SpecError(f"vessels[{i}].name", name, "expected a name other than 'world' (MuJoCo's world body)")


_VESSEL_KEYS = ("name", "model", "eta0", "nu0", "reference", "disturbance", "observer", "controller", "actuators",
                "sensors", "params")


@spec
class _Pose:
    eta0: tuple[float, float, float] = field((0.0, 0.0, 0.0), unit="m, m, rad")
    nu0: tuple[float, float, float] = field((0.0, 0.0, 0.0), unit="m/s, m/s, rad/s")


def _vessel(where: str, index: int, raw) -> VesselSpec:
    if not isinstance(raw, dict):
        raise SpecError(where, raw, "expected a table")
    for key in raw:
        if key not in _VESSEL_KEYS:
            raise SpecError.missing(join(where, key), f"unknown key; expected one of {', '.join(_VESSEL_KEYS)}")
    name = raw.get("name", f"usv{index}")
    if not isinstance(name, str) or not name.isidentifier() or len(name) > 64:
        raise SpecError(f"{where}.name", name, "expected an identifier such as 'usv0' (at most 64 characters)")
    model = raw.get("model", _DEFAULT_MODEL)
    definition = vessel_registry.get(model, f"{where}.model")
    pose = parse_spec(_Pose, {k: raw[k] for k in ("eta0", "nu0") if k in raw}, where)
    six = definition.dynamics != "planar_3dof"
    if six and raw.get("params"):
        raise SpecError(f"{where}.params", raw["params"], f"expected no hull overrides on a {definition.dynamics} "
                        f"vessel (its parameters: models/{model}/vessel.toml)")
    params, hull = ((), definition.hull) if six else _hull(raw.get("params", {}), definition.hull, f"{where}.params")
    actuators = ACTUATORS.parse(raw.get("actuators", {"kind": "propellers" if six else "generalized"}),
                                f"{where}.actuators")
    if getattr(actuators, "layout", None) is not None and actuators.layout not in definition.thrusters:
        raise SpecError(f"{where}.actuators.layout", actuators.layout,
                        f"expected a thruster layout of {model}: {', '.join(definition.thrusters)}")
    controller = CONTROLLERS.parse(raw.get("controller", {"kind": "open_loop", "tau": [0.0, 0.0, 0.0]}),
                                   f"{where}.controller")
    reference = None if "reference" not in raw else REFERENCES.parse(raw["reference"], f"{where}.reference")
    disturbance = parse_disturbances(raw.get("disturbance", {"kind": "none"}), f"{where}.disturbance")
    sensors = None if "sensors" not in raw else SENSORS.parse(raw["sensors"], f"{where}.sensors",
                                                               default_kind=SENSORS_DEFAULT_KIND)
    observer = OBSERVERS.parse(raw.get("observer", {"kind": "none"}), f"{where}.observer")
    check_dynamics(where, definition, actuators, controller, observer, disturbance)
    return VesselSpec(name=name, model=model, eta0=pose.eta0, nu0=pose.nu0, reference=reference,
                      disturbance=disturbance, observer=observer, controller=controller, actuators=actuators, sensors=sensors, params=params, hull=hull)


def _hull(table, base: hd.HullParams, where: str):
    if not isinstance(table, dict):
        raise SpecError(where, table, "expected a table of hull parameters")
    params = []
    for key, value in table.items():
        if key not in hd.PARAM_NAMES:
            raise SpecError.missing(join(where, key), f"unknown hull parameter; expected one of {', '.join(hd.PARAM_NAMES)}")
        if isinstance(value, bool) or not isinstance(value, (int, float)) or value != value or abs(value) == float("inf"):
            raise SpecError(join(where, key), value, "expected a finite number")
        params.append((key, float(value)))
    try:
        return tuple(params), base.replace(**dict(params))
    except hd.ParameterError as exc:
        raise SpecError.missing(where, str(exc)) from None


def _obstacles(raw, vessel_names: list[str]) -> tuple[ObstacleSpec, ...]:
    if not isinstance(raw, list):
        raise SpecError("obstacles", raw, "expected a list of [[obstacles]] tables")
    if len(raw) > MAX_OBSTACLES:
        raise SpecError.missing("obstacles", f"{len(raw)} obstacles: expected at most {MAX_OBSTACLES}")
    out = []
    for i, table in enumerate(raw):
        o = parse_spec(ObstacleSpec, table, f"obstacles[{i}]")
        name = o.name or f"obstacle{i}"
        if not name.isidentifier():
            raise SpecError(f"obstacles[{i}].name", o.name, "expected an identifier")
        taken = set(vessel_names) | {"world"} | {x.name for x in out}
        if name in taken or any(name.startswith(f"{v}_") for v in vessel_names):
            raise SpecError(f"obstacles[{i}].name", name, "expected a name no vessel, other obstacle or MuJoCo uses")
        out.append(dataclasses.replace(o, name=name))
    return tuple(out)
