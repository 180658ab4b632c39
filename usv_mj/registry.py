"""One registry per family of components: the one place where kinds are known.

Families: ``vessels``, ``references``, ``disturbances``, ``observers``, ``controllers``,
``actuators``, ``sensors``. A kind is one module that registers its typed spec (:mod:`usv_mj.specs`)
and its builder::

    from usv_mj.registry import CONTROLLERS
    from usv_mj.specs import field, spec

    @CONTROLLERS.register("my_law", build=lambda s, *, dt, params, n: MyLaw(s, dt=dt, params=params, n=n))
    @spec
    class MyLawSpec:
        k: float = field(1.0, unit="1/s", gt=0, doc="the gain")

The built-in kinds' modules are listed below (``BUILTINS``) and imported on first use. Third-party
kinds come in through an entry point per family, ``usv_mj.<family>`` (e.g. ``usv_mj.controllers``),
whose value is a module that registers its kinds when imported::

    [project.entry-points."usv_mj.controllers"]
    my_law = "my_package.my_law"

The builders' calling conventions, per family (``spec`` is the kind's spec instance):

- ``controllers``, ``observers``: ``build(spec, *, dt, params, n)`` -> the law (n vessels' hull params)
- ``references``: ``build(spec)`` -> a :class:`usv_mj.guidance.Reference`
- ``disturbances``: ``build(spec, *, n, rng, hulls)``, ``hulls`` n objects with ``.wind`` and ``.waves``
  (each vessel's geometry, :class:`usv_mj.environment.HullGeometry`); the spec's ``effect`` class
  attribute says how the result acts: ``"analytic"`` (a harmonic d(t) evaluated in the callback, or
  None), ``"current"`` or ``"force"``
- ``sensors``: ``build(spec, *, n, rng)``; a ``sensors`` table without ``kind`` is ``"navigation"``
- ``actuators``: ``build(spec, *, vessel)`` -> the vessel's actuation (``vessel``: its definition)
- ``vessels``: one kind per vessel folder (``models/<name>/vessel.toml``); ``VESSELS.get(name).build()``
  -> its :class:`usv_mj.vessels.VesselDefinition`

Pure Python: importing this module imports no kind.
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass
from importlib import metadata
from typing import Any, Callable

from usv_mj import specs
from usv_mj.specs import SpecError, join, parse

__all__ = ["Kind", "Registry", "family", "FAMILIES", "VESSELS", "REFERENCES", "DISTURBANCES", "OBSERVERS",
           "CONTROLLERS", "ACTUATORS", "SENSORS"]


@dataclass(frozen=True)
class Kind:
    """A registered kind: its name, its spec class and its builder."""

    name: str
    spec: type
    build: Callable[..., Any]
    doc: str = ""


_ENTRY_POINTS: list = []  # [metadata.EntryPoints of every group], read once per process


def _entry_points(group: str):
    """The installed entry points of ``group``: one scan of the installed distributions for every
    family (each ``entry_points(group=...)`` call rescans them all, ~6 ms here)."""
    if not _ENTRY_POINTS:
        _ENTRY_POINTS.append(metadata.entry_points())
    return _ENTRY_POINTS[0].select(group=group)


class Registry:
    """The kinds of one family, by name; built-ins load on first use, then the entry points."""

    def __init__(self, name: str, builtins: tuple[str, ...]):
        self.name, self.builtins = name, builtins
        self.group = f"usv_mj.{name}"
        self._kinds: dict[str, Kind] = {}
        self._loaded = False
        specs.FAMILIES[name] = self.parse  # spec fields of this family (field(family=name)) parse here

    def register(self, name: str, *, build: Callable[..., Any], doc: str = ""):
        """Class decorator: register the spec class as kind ``name`` with its builder."""
        def wrap(cls):
            cls.kind = name
            self.add(Kind(name, cls, build, doc or (cls.__doc__ or "").strip().split("\n")[0]))
            return cls
        return wrap

    def add(self, kind: Kind) -> None:
        """Register ``kind`` (what :meth:`register` does; for families whose kinds are not spec classes)."""
        old = self._kinds.get(kind.name)
        if old is not None and old != kind:
            raise ValueError(f"{self.name}: kind {kind.name!r} is registered twice "
                             f"({getattr(old.spec, '__module__', old.spec)} and {getattr(kind.spec, '__module__', kind.spec)})")
        self._kinds[kind.name] = kind

    def _load(self) -> None:
        if self._loaded:
            return
        self._loaded = True
        for module in self.builtins:
            importlib.import_module(module)
        for entry in _entry_points(self.group):
            try:
                entry.load()
            except Exception as exc:  # a broken plugin names itself, once, and does not hide the others
                raise RuntimeError(f"plugin {entry.name!r} ({entry.value}) of entry point group "
                                   f"{self.group!r} failed to load: {type(exc).__name__}: {exc}") from exc

    def names(self) -> list[str]:
        self._load()
        return sorted(self._kinds)

    def get(self, name: str, where: str = "kind") -> Kind:
        self._load()
        if not isinstance(name, str) or name not in self._kinds:
            raise SpecError(where, name, f"unknown {self.name[:-1]} kind; expected one of {', '.join(self.names())}")
        return self._kinds[name]

    def parse(self, value: Any, where: str, *, default_kind: str | None = None):
        """A spec of this family from a table ``{kind = "...", ...}`` (``kind`` may be left out
        where the family has a ``default_kind``)."""
        if not isinstance(value, dict):
            raise SpecError(where, value, f"expected a table with a 'kind' (one of {', '.join(self.names())})")
        if "kind" not in value and default_kind is None:
            raise SpecError.missing(join(where, "kind"), f"missing; expected one of {', '.join(self.names())}")
        kind = self.get(value.get("kind", default_kind), join(where, "kind"))
        return parse(kind.spec, value, where, ignore=("kind",))

    def build(self, spec, **context):
        """The component a spec describes (the family's calling convention, see the module doc)."""
        return self.get(spec.kind).build(spec, **context)


VESSELS = Registry("vessels", ("usv_mj.vessels",))
REFERENCES = Registry("references", ("usv_mj.guidance", "usv_mj.los"))
DISTURBANCES = Registry("disturbances", ("usv_mj.environment.analytic", "usv_mj.environment.current",
                                         "usv_mj.environment.wind", "usv_mj.environment.waves"))
OBSERVERS = Registry("observers", ("usv_mj.observers.ftdo", "usv_mj.observers.oracle", "usv_mj.observers.eso",
                                   "usv_mj.observers.none"))
CONTROLLERS = Registry("controllers", ("usv_mj.controllers.ftfism", "usv_mj.controllers.backstepping",
                                       "usv_mj.controllers.tsm", "usv_mj.controllers.pid",
                                       "usv_mj.controllers.open_loop", "usv_mj.controllers.autopilot",
                                       "usv_mj.controllers.heading_autopilot",
                                       "usv_mj.controllers.maneuver"))
ACTUATORS = Registry("actuators", ("usv_mj.actuation",))
SENSORS = Registry("sensors", ("usv_mj.sensors",))
FAMILIES = {r.name: r for r in (VESSELS, REFERENCES, DISTURBANCES, OBSERVERS, CONTROLLERS, ACTUATORS, SENSORS)}


def family(name: str) -> Registry:
    return FAMILIES[name]
