"""Vessels as packages: one folder per vessel holds everything known about it.

``models/<name>/`` (a MuJoCo Menagerie-style model folder) holds the MJCF of the vessel alone, a
``scene.xml`` around one copy of it, the model card ``README.md`` (every number, its unit, its
source) and ``vessel.toml``: the hull's rigid-body, added-mass and damping parameters, principal
dimensions and collision shape, the thruster layouts, the wind-load areas and the wave-load box.
:func:`load` reads a folder into a :class:`VesselDefinition`, checking every key (errors name the
file and the key path); scene composition, coupling, actuation, wind and waves read the vessel's
definition, and nothing outside the folder names a vessel.

In TOML alone: no ``mjcf``/``scene`` keys and the MJCF is generated (:mod:`usv_mj.vessel_mjcf`);
``dynamics = "fossen_6dof"`` takes Fossen's 6-DOF matrices (:mod:`usv_mj.fossen6`); :func:`get`
takes a registered name or a path.

Bundled vessels are listed in :data:`BUNDLED` and registered in :data:`usv_mj.registry.VESSELS`;
a plugin registers its own folder with :func:`register_folder` (entry point group
``usv_mj.vessels``, see :mod:`usv_mj.registry`).
"""
from __future__ import annotations

import functools
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from usv_mj import fossen6, hull_check, vessel_mjcf
from usv_mj import hydrodynamics as hd
from usv_mj import otter_model as om
from usv_mj.actuation import ThrusterLayout
from usv_mj.environment.waves import BoxHull
from usv_mj.environment.waves6 import StripHull
from usv_mj.environment.wind import WindLoadParams
from usv_mj.registry import VESSELS, Kind
from usv_mj.specs import SpecError, field, join, parse, spec

__all__ = ["VesselDefinition", "Geometry", "Envelope", "load", "register_folder", "get", "is_path", "names", "MODELS_DIR", "BUNDLED", "DEFAULT"]

MODELS_DIR = Path(__file__).resolve().parent / "models"
if not MODELS_DIR.is_dir():  # running from a source checkout
    MODELS_DIR = Path(__file__).resolve().parent.parent / "models"

BUNDLED = ("cybership2", "otter")  # folders of MODELS_DIR registered on import
DEFAULT = BUNDLED[0]       # a scenario vessel's ``model`` when it names none; the suite's hulls
DYNAMICS = ("planar_3dof", "otter_6dof")  # the vessel model the coupling applies
FORMS = {"fossen_6dof": "otter_6dof"}  # vessel.toml dynamics that are another [hull] form of one of DYNAMICS


@spec
class Geometry:
    """Principal dimensions and collision shape (logs, video, obstacle clearance)."""

    length: float = field(unit="m", gt=0, doc="length overall")
    beam: float = field(unit="m", gt=0, doc="beam")
    height: float = field(unit="m", gt=0, doc="hull height drawn in logs and video")
    collision: Literal["capsule", "box"] = field(doc="shape of the MJCF collision geom")


@spec
class Envelope:
    """``[envelope]``: the speeds and forces inside which the hull's model (and the vessel) is
    valid. A run beyond them is reported (``metrics.json`` ``envelope_excursions``), not stopped;
    a missing table means no envelope (every bound infinite)."""

    max_speed: float = field(math.inf, unit="m/s", gt=0, allow_inf=True, doc="horizontal speed |[u, v]|")
    max_force: float = field(math.inf, unit="N", gt=0, allow_inf=True, doc="horizontal force |[X, Y]| applied")
    max_moment: float = field(math.inf, unit="N m", gt=0, allow_inf=True, doc="yaw moment |N| applied")
    source: str = field("", doc="where the numbers come from")


@spec
class _Header:
    name: str = field(doc="the vessel's name: the folder's name and the scenario's `model`")
    description: str = field("", doc="one line")
    mjcf: str = field("", doc="MJCF of the vessel alone, relative to the folder; none: generated (usv_mj.vessel_mjcf)")
    scene: str = field("", doc="scene around one copy of the vessel, relative to the folder; none: generated")
    dynamics: str = field(doc="the vessel model: planar_3dof, otter_6dof, or fossen_6dof (otter_6dof from matrices)")


@spec
class _Thrusters:
    names: tuple[str, ...] = field(min_len=1, max_len=16, doc="suffixes of MJCF sites/motors thruster_<name>")
    positions: tuple[tuple[float, float], ...] = field(unit="m", min_len=1, max_len=16)
    directions: tuple[tuple[float, float], ...] = field(min_len=1, max_len=16, doc="unit thrust directions")
    k_forward: tuple[float, ...] = field(unit="N/(rev/s)^2", gt=0, min_len=1, max_len=16)
    k_reverse: tuple[float, ...] = field(unit="N/(rev/s)^2", gt=0, min_len=1, max_len=16)
    n_max: float = field(unit="rev/s", gt=0)
    time_constant: float = field(unit="s", gt=0)
    rate_limit: float = field(unit="rev/s^2", gt=0)
    source: str = ""


@spec
class _WaveBox:
    L: float = field(unit="m", gt=0)
    B: float = field(unit="m", gt=0)
    rho: float = field(unit="kg/m^3", gt=0)
    source: str = ""


@spec
class _Actuators:
    generalized: tuple[str, str, str] = field(doc="MJCF motors applying X, Y, N at the body origin")


@dataclass(frozen=True)
class VesselDefinition:
    """Everything about one vessel, read from its folder (see the module doc)."""

    name: str
    description: str
    folder: Path
    mjcf: Path
    scene: Path
    dynamics: str
    hull: hd.HullParams | om.OtterModel     # planar_3dof: HullParams; otter_6dof: the built 6-DOF model
    geometry: Geometry
    thrusters: dict[str, ThrusterLayout]     # otter_6dof: {} (its propellers are part of the model)
    wind: WindLoadParams | None              # None: no [wind] (wind refused at load); 6-DOF: loads in the plane
    waves: BoxHull | StripHull | None       # otter_6dof: the strip waterplane of its wave loads
    generalized_actuators: tuple[str, ...]
    envelope: Envelope = Envelope()

    @property
    def default_layout(self) -> str:
        return next(iter(self.thrusters))

    def layout(self, name: str | None = None) -> ThrusterLayout:
        return self.thrusters[self.default_layout if name is None else name]

    def actuator_names(self, kind: str, layout: str | None = None) -> tuple[str, ...]:
        """MJCF motors (unprefixed) used by actuation ``kind`` ("generalized" or "thrusters")."""
        if kind == "generalized":
            return self.generalized_actuators
        return tuple(f"thruster_{n}" for n in self.layout(layout).names)


def _section(table: dict, key: str, where: str) -> dict:
    value = table.get(key)
    if not isinstance(value, dict):
        raise SpecError(join(where, key), value, "expected a table")
    return value


def wave_box(box: _WaveBox, hull: hd.HullParams) -> BoxHull:
    """The wave-load box: draught T = m / (rho L B) keeps the displacement; long-wave diffraction
    factors 1 + A_ii / (rho V) (surge, sway) and 1 - N_rdot / I_box (yaw, I_box of a uniform box)."""
    T = hull.m / (box.rho * box.L * box.B)
    inertia = hull.m * (box.L * box.L + box.B * box.B) / 12.0
    c = (1.0 - hull.X_udot / hull.m, 1.0 - hull.Y_vdot / hull.m, 1.0 - hull.N_rdot / inertia)
    return BoxHull(L=box.L, B=box.B, T=T, rho=box.rho, diffraction=c, source=box.source)


def _layouts(table: dict, where: str) -> dict[str, ThrusterLayout]:
    if not table:
        raise SpecError.missing(where, "expected at least one thruster layout table")
    out = {}
    for name, value in table.items():
        t = parse(_Thrusters, value, join(where, name))
        k = len(t.names)
        for key in ("positions", "directions", "k_forward", "k_reverse"):
            if len(getattr(t, key)) != k:
                raise SpecError(join(where, f"{name}.{key}"), list(getattr(t, key)), f"expected {k} entries, one per thruster")
        try:
            out[name] = ThrusterLayout(names=t.names, positions=list(map(list, t.positions)),
                                       directions=list(map(list, t.directions)), k_forward=list(t.k_forward),
                                       k_reverse=list(t.k_reverse), n_max=t.n_max, time_constant=t.time_constant,
                                       rate_limit=t.rate_limit, source=t.source)
        except ValueError as exc:
            raise SpecError.missing(join(where, name), str(exc)) from None
    return out


def load(path: str | Path) -> VesselDefinition:
    """The vessel of ``path``: a folder holding ``vessel.toml``, or a vessel TOML file itself (its
    ``mjcf`` and ``scene`` relative to its folder). A bad file raises :class:`SpecError` naming the
    file and the key."""
    path = Path(path)
    file = path if path.suffix == ".toml" else path / "vessel.toml"
    try:
        table = tomllib.loads(file.read_text(encoding="utf-8"))
        return _definition(file.parent, table, file.name)
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise SpecError.missing(str(file), f"cannot read the vessel file: {exc}") from None
    except SpecError as exc:
        raise SpecError(f"{file}: {exc.key}", exc.value, exc.expected) from None


_SECTIONS = ("hull", "geometry", "thrusters", "wind", "waves", "actuators", "envelope", "propellers")


def _definition(folder: Path, table: dict, file_name: str = "vessel.toml") -> VesselDefinition:
    header = parse(_Header, {k: v for k, v in table.items() if k not in _SECTIONS})
    if header.dynamics not in DYNAMICS and header.dynamics not in FORMS:
        raise SpecError("dynamics", header.dynamics, f"expected one of {', '.join((*DYNAMICS, *FORMS))}")
    generated = header.dynamics != "otter_6dof" and not header.mjcf and not header.scene
    given = () if generated else ("mjcf", "scene")
    for key in given:
        if not getattr(header, key):
            raise SpecError.missing(key, "missing; give both mjcf and scene, or neither (a planar_3dof vessel's "
                                    "MJCF is then generated from [geometry] and [thrusters])")
    for key in given:
        if not (folder / getattr(header, key)).is_file():
            raise SpecError(key, getattr(header, key), f"expected a file in {folder}")
    if header.dynamics == "otter_6dof":
        return _otter_definition(folder, header, table)
    if header.dynamics == "fossen_6dof":
        return _fossen6_definition(folder, header, table, generated, f"{folder.name}/{file_name}")
    if "propellers" in table:
        raise SpecError.missing("propellers", "unknown section of a planar_3dof vessel (its thrusters: [thrusters.<layout>])")
    hull = hull_check.parse_hull(_section(table, "hull", ""), "hull")
    thrusters = _layouts(_section(table, "thrusters", ""), "thrusters")
    if generated:
        geometry, mjcf, scene, generalized = _generated(header, table, hull, thrusters, f"{folder.name}/{file_name}")
    else:
        geometry = parse(Geometry, _section(table, "geometry", ""), "geometry")
        mjcf, scene = folder / header.mjcf, folder / header.scene
        generalized = parse(_Actuators, _section(table, "actuators", ""), "actuators").generalized
    return VesselDefinition(
        name=header.name, description=header.description, folder=folder, mjcf=mjcf, scene=scene,
        dynamics=header.dynamics, hull=hull, geometry=geometry, thrusters=thrusters,
        wind=parse(WindLoadParams, _section(table, "wind", ""), "wind"),
        waves=wave_box(parse(_WaveBox, _section(table, "waves", ""), "waves"), hull),
        generalized_actuators=generalized,
        envelope=parse(Envelope, _section(table, "envelope", "") if "envelope" in table else {}, "envelope"))


GENERATED_ACTUATORS = ("tau_x", "tau_y", "tau_n")  # the generalized-force motors of a generated MJCF


def _generated(header: _Header, table: dict, hull, thrusters, source: str):
    """Geometry, MJCF and scene paths and generalized motors of a vessel whose MJCF is generated."""
    if not header.name.isidentifier():
        raise SpecError("name", header.name, "expected an identifier (it names the generated MJCF)")
    shape = parse(vessel_mjcf.HullShape, _section(table, "geometry", ""), "geometry")
    if "actuators" in table:
        given = parse(_Actuators, _section(table, "actuators", ""), "actuators").generalized
        if given != GENERATED_ACTUATORS:
            raise SpecError("actuators.generalized", list(given), f"expected {list(GENERATED_ACTUATORS)} (the "
                            "motors of the generated MJCF), or no [actuators] table")
    mjcf, scene = vessel_mjcf.write(header.name, vessel_mjcf.vessel_xml(header.name, shape, thrusters, hull, source))
    geometry = Geometry(length=shape.length, beam=shape.beam, height=shape.height, collision=shape.collision)
    return geometry, mjcf, scene, GENERATED_ACTUATORS


def _otter_definition(folder: Path, header: _Header, table: dict) -> VesselDefinition:
    """A 6-DOF Otter-type vessel: [hull] is :class:`usv_mj.otter_model.OtterParams`, plus [geometry]."""
    for key in table:
        if key not in ("hull", "geometry", "waves", "wind") and key not in _Header.__dataclass_fields__:
            raise SpecError.missing(key, "unknown section; an otter_6dof vessel has [hull], [geometry], [waves], [wind]")
    hull = om.build(parse(om.OtterParams, _section(table, "hull", ""), "hull"))
    waves = strip_hull(parse(_StripWaves, _section(table, "waves", ""), "waves"), hull) if "waves" in table else None
    return VesselDefinition(
        name=header.name, description=header.description, folder=folder, mjcf=folder / header.mjcf,
        scene=folder / header.scene, dynamics=header.dynamics, hull=hull,
        geometry=parse(Geometry, _section(table, "geometry", ""), "geometry"), thrusters={}, wind=_wind(table),
        waves=waves, generalized_actuators=())


def _wind(table: dict) -> WindLoadParams | None:
    """A 6-DOF vessel's optional [wind] (without it, a wind disturbance is refused at load)."""
    return parse(WindLoadParams, _section(table, "wind", ""), "wind") if "wind" in table else None


@spec
class _StripWaves:
    y: tuple[float, ...] = field(unit="m", min_len=1, max_len=16, doc="FRD y of each strip series")
    x_aft: float = field(unit="m")
    x_fore: float = field(unit="m")
    beams: tuple[float, ...] = field(unit="m", gt=0, min_len=1, max_len=1000)
    n_strips: int = field(ge=1, le=1000)
    source: str = ""


def strip_hull(w: _StripWaves, hull: om.OtterModel) -> StripHull:
    """The 6-DOF wave-load waterplane: [waves] strips, water (rho, g) of the hull, and the draught
    T = nabla / A_strips of the wall-sided boxes that hold the hull's displacement."""
    try:
        shape = StripHull(y=w.y, x_aft=w.x_aft, x_fore=w.x_fore, beams=w.beams, n_strips=w.n_strips,
                          T=1.0, rho=hull.params.rho, g=hull.params.g, source=w.source)
    except SpecError as exc:
        raise exc.at("waves") from None
    return StripHull(y=w.y, x_aft=w.x_aft, x_fore=w.x_fore, beams=w.beams, n_strips=w.n_strips,
                     T=hull.nabla / shape.waterplane_area, rho=hull.params.rho, g=hull.params.g, source=w.source)


def _fossen6_definition(folder: Path, header: _Header, table: dict, generated: bool, source: str) -> VesselDefinition:
    """``dynamics = "fossen_6dof"``: [hull] :class:`usv_mj.fossen6.Fossen6Hull`, [propellers]
    :class:`usv_mj.fossen6.TwinPropellers` and [geometry]; it runs as an ``otter_6dof`` vessel."""
    for key in table:
        if key not in ("hull", "propellers", "geometry", "wind") and key not in _Header.__dataclass_fields__:
            raise SpecError.missing(key, "unknown section; a fossen_6dof vessel has [hull], [propellers], [geometry] "
                                         "and [wind]")
    shape = parse(vessel_mjcf.HullShape, _section(table, "geometry", ""), "geometry")
    props = parse(fossen6.TwinPropellers, _section(table, "propellers", ""), "propellers")
    for key, value, half in (("x", props.x, shape.length / 2), ("y", list(props.y), shape.beam / 2)):
        if max(map(abs, value if key == "y" else [value])) > half:
            raise SpecError(f"propellers.{key}", value, f"expected propellers on the hull, |{key}| <= {half:g} m")
    spec6 = parse(fossen6.Fossen6Hull, _section(table, "hull", ""), "hull")
    try:
        hull = fossen6.build(spec6, props, shape.length, shape.beam)
    except SpecError as exc:
        raise exc.at("hull") from None
    if generated:
        if not header.name.isidentifier():
            raise SpecError("name", header.name, "expected an identifier (it names the generated MJCF)")
        mjcf, scene = vessel_mjcf.write(header.name, vessel_mjcf.vessel6_xml(header.name, shape, props, hull, source))
    else:
        mjcf, scene = folder / header.mjcf, folder / header.scene
    geometry = Geometry(length=shape.length, beam=shape.beam, height=shape.height, collision=shape.collision)
    return VesselDefinition(
        name=header.name, description=header.description, folder=folder, mjcf=mjcf, scene=scene,
        dynamics=FORMS[header.dynamics], hull=hull, geometry=geometry, thrusters={}, wind=_wind(table), waves=None,
        generalized_actuators=())


def register_folder(folder: str | Path) -> None:
    """Register the vessel of ``folder`` (its name is the folder's name); loaded on first use."""
    folder = Path(folder)
    VESSELS.add(Kind(folder.name, VesselDefinition, functools.partial(_cached, str(folder.resolve())),
                     f"vessel folder {folder}"))


@functools.lru_cache(maxsize=None)
def _cached(folder: str) -> VesselDefinition:
    definition = load(folder)
    if definition.name != Path(folder).name:
        raise SpecError(f"{Path(folder) / 'vessel.toml'}: name", definition.name,
                        f"expected the folder's name {Path(folder).name!r}")
    return definition


def is_path(model) -> bool:
    """Does a ``model`` name a vessel by path (it holds a ``/`` or ends in ``.toml``) rather than by
    its registered name? A registered name is the folder's name, which has neither."""
    return isinstance(model, str) and ("/" in model or "\\" in model or model.endswith(".toml"))


def get(name: str, where: str = "model") -> VesselDefinition:
    """The registered vessel ``name`` (``SpecError`` at ``where`` listing the valid names), or the
    vessel at path ``name`` (:func:`is_path`: a folder holding ``vessel.toml`` or a vessel TOML file,
    relative to the working directory; scenarios make theirs absolute). A path is never registered."""
    if not is_path(name):
        return VESSELS.get(name, where).build()
    path = Path(name)
    file = path if path.suffix == ".toml" else path / "vessel.toml"
    if not file.is_file():
        raise SpecError(where, name, "expected a registered vessel name, a vessel folder holding vessel.toml "
                        "or a vessel .toml file")
    try:
        return _from_path(str(file.resolve()))
    except SpecError as exc:
        raise SpecError.missing(where, str(exc)) from None


@functools.lru_cache(maxsize=64)
def _from_path(file: str) -> VesselDefinition:
    return load(file)


def names() -> list[str]:
    return VESSELS.names()


for _name in BUNDLED:
    register_folder(MODELS_DIR / _name)
