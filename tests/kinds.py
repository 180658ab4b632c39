"""Tests' shorthand for building components from plain tables, through the registries exactly as
the composition root does (``FAMILY.build(FAMILY.parse(table, where), ...)``)."""
from usv_mj import vessels
from usv_mj.environment.hulls import HullGeometry
from usv_mj.registry import CONTROLLERS, DISTURBANCES, OBSERVERS, REFERENCES, SENSORS
from usv_mj.sensors import DEFAULT_KIND

CS2 = vessels.get(vessels.DEFAULT)

# A short open-loop scenario the CLI and output tests run and mutate.
GOOD = """
[simulation]
duration = 0.5
timestep = 0.001
log_rate = 100.0

[[vessels]]
name = "usv0"
eta0 = [0.0, 0.0, 0.0]
controller = { kind = "open_loop", tau = [2.0, 0.5, 0.3] }
"""


def make_controller(table, *, dt, params, n, where="controller"):
    return CONTROLLERS.build(CONTROLLERS.parse(table, where), dt=dt, params=params, n=n)


def make_observer(table, *, dt, params, n, where="observer"):
    return OBSERVERS.build(OBSERVERS.parse(table, where), dt=dt, params=params, n=n)


def make_reference(table, *, where="reference"):
    return REFERENCES.build(REFERENCES.parse(table, where))


def make_disturbance(table, n, rng, *, where="disturbance", hull=None):
    """A disturbance model for ``n`` hulls (default: the default vessel's geometry)."""
    geometry = hull or HullGeometry(wind=CS2.wind, waves=CS2.waves)
    return DISTURBANCES.build(DISTURBANCES.parse(table, where), n=n, rng=rng, hulls=[geometry] * n)


def make_sensors(table, n, rng, *, where="sensors"):
    return SENSORS.build(SENSORS.parse(table, where, default_kind=DEFAULT_KIND), n=n, rng=rng)


CONTROLLER_KINDS = tuple(CONTROLLERS.names())
OBSERVER_KINDS = tuple(OBSERVERS.names())


def _field(kind):
    def make(table, n, rng, *, hull=None):
        """A ``%s`` model from a table whose ``kind`` may be left out.""" % kind
        return make_disturbance({"kind": kind, **table}, n, rng, where=kind, hull=hull)
    return make


make_current, make_wind, make_waves = _field("current"), _field("wind"), _field("waves")


def scene_vessel(name, *, params=None, actuators="generalized"):
    """A :class:`usv_mj.scene.SceneVessel` of the default vessel (hull ``params``, actuation mode)."""
    from usv_mj.scene import SceneVessel
    return SceneVessel(name=name, definition=CS2, params=params or CS2.hull, actuators=CS2.actuator_names(actuators))


def actuators_of(model, vessel):
    """The scene names of a :func:`scene_vessel`'s motors."""
    from usv_mj.scene import vessel_actuators
    return vessel_actuators(model, vessel.name, vessel.actuators)


def formation_inputs(scenario):
    """The built references and initial states :func:`usv_mj.formation.build_formation` takes, as
    :func:`usv_mj.compose.compose` passes them."""
    refs = [None if v.reference is None else REFERENCES.build(v.reference) for v in scenario.vessels]
    return (scenario.formation, scenario.vessel_names, refs), dict(
        eta0=[v.eta0 for v in scenario.vessels], nu0=[v.nu0 for v in scenario.vessels],
        hulls=[v.hull for v in scenario.vessels])


def formation_of(scenario):
    from usv_mj.formation import build_formation
    args, kw = formation_inputs(scenario)
    return build_formation(*args, **kw)


def references_of(scenario):
    from usv_mj.formation import build_references
    args, kw = formation_inputs(scenario)
    return build_references(*args, **kw)
