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
- ``disturbances``: ``build(spec, *, n, rng)``; the spec's ``effect`` class attribute says how the
  result acts: ``"analytic"`` (a harmonic d(t) evaluated in the callback), ``"current"`` or ``"force"``
- ``actuators``: ``build(spec, *, vessel)`` -> the vessel's actuation (``vessel``: its definition)
- ``sensors``: ``build(spec, *, n, rng)``
- ``vessels``: ``build(spec)`` -> a :class:`usv_mj.vessels.VesselDefinition`

Pure Python: importing this module imports no kind.
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass
from importlib import metadata
from typing import Any, Callable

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


class Registry:
    """The kinds of one family, by name; built-ins load on first use, then the entry points."""

    def __init__(self, name: str, builtins: tuple[str, ...]):
        self.name, self.builtins = name, builtins
        self.group = f"usv_mj.{name}"
        self._kinds: dict[str, Kind] = {}
        self._loaded = False

    def register(self, name: str, *, build: Callable[..., Any], doc: str = ""):
        """Class decorator: register the spec class as kind ``name`` with its builder."""
        def wrap(cls):
            if name in self._kinds and self._kinds[name].spec is not cls:
                raise ValueError(f"{self.name}: kind {name!r} is registered twice "
                                 f"({self._kinds[name].spec.__module__} and {cls.__module__})")
            cls.kind = name
            self._kinds[name] = Kind(name, cls, build, doc or (cls.__doc__ or "").strip().split("\n")[0])
            return cls
        return wrap

    def _load(self) -> None:
        if self._loaded:
            return
        self._loaded = True
        for module in self.builtins:
            importlib.import_module(module)
        for entry in metadata.entry_points(group=self.group):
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
REFERENCES = Registry("references", ("usv_mj.guidance",))
DISTURBANCES = Registry("disturbances", ("usv_mj.environment.analytic", "usv_mj.environment.current",
                                         "usv_mj.environment.wind", "usv_mj.environment.waves"))
OBSERVERS = Registry("observers", ("usv_mj.observers.ftdo", "usv_mj.observers.oracle", "usv_mj.observers.eso",
                                   "usv_mj.observers.none"))
CONTROLLERS = Registry("controllers", ("usv_mj.controllers.ftfism", "usv_mj.controllers.backstepping",
                                       "usv_mj.controllers.tsm", "usv_mj.controllers.pid",
                                       "usv_mj.controllers.open_loop"))
ACTUATORS = Registry("actuators", ("usv_mj.actuation",))
SENSORS = Registry("sensors", ("usv_mj.sensors",))
FAMILIES = {r.name: r for r in (VESSELS, REFERENCES, DISTURBANCES, OBSERVERS, CONTROLLERS, ACTUATORS, SENSORS)}


def family(name: str) -> Registry:
    return FAMILIES[name]
