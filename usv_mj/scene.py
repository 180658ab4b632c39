"""Compose a scene of N vessels, the water and static obstacles with ``mujoco.MjSpec``.

Each vessel is a renamed copy of its folder's MJCF (:mod:`usv_mj.vessels`) attached at the world
origin (its joints' zero is the world origin, so qpos = eta): body ``usv0``, joints ``usv0_x``,
``usv0_y``, ``usv0_yaw``, sites ``usv0_thruster_port``, actuators ``usv0_tau_x``, ... The water,
sky, lights and fixed cameras come from the first vessel's ``scene.xml`` with its own vessel removed.
"""
from __future__ import annotations

import re
from dataclasses import dataclass

import mujoco
import numpy as np

from usv_mj import hydrodynamics as hd

OBSTACLE_KINDS = ("cylinder", "box", "sphere")


@dataclass(frozen=True, kw_only=True)
class SceneVessel:
    """One vessel of a scene: its name, its definition (folder), hull parameters and the MJCF
    motors it keeps (the others of its MJCF are deleted)."""

    name: str
    definition: object  # usv_mj.vessels.VesselDefinition
    params: hd.HullParams  # otter_6dof: the usv_mj.otter_model.OtterModel
    actuators: tuple[str, ...]


@dataclass(frozen=True, kw_only=True)
class Obstacle:
    """A static obstacle: ``kind`` cylinder (radius), box (size = half extents x, y) or sphere."""

    name: str
    kind: str
    pos: tuple[float, float]
    radius: float = 0.5
    size: tuple[float, float] = (0.5, 0.5)
    height: float = 0.5
    yaw: float = 0.0


def build_scene(vessels: list[SceneVessel], obstacles: list[Obstacle] = (), *,
                timestep: float = 0.001, integrator: str = "RK4") -> mujoco.MjModel:
    """Compile the scene; hull inertia is taken from each vessel's parameters (m, I_z, x_g)."""
    return switch_off_unused(build_spec(vessels, obstacles, timestep=timestep, integrator=integrator).compile())


def switch_off_unused(model: mujoco.MjModel) -> mujoco.MjModel:
    """Disable MuJoCo's constraint pipeline (collision detection included) on a model that can have
    no constraint at all: at most one geom that collides, no explicit pairs, equalities, flexes,
    limited joints or tendons, no dry friction. Nothing it skips could produce a force, so the
    trajectory is bit-identical (tests/test_digests.py); a lone hull's RK4 step is ~20 % cheaper
    (bench/profile_step.py). Any model that could touch something keeps the full pipeline."""
    colliding = int(np.count_nonzero((model.geom_contype != 0) | (model.geom_conaffinity != 0)))
    if (colliding <= 1 and model.npair == 0 and model.neq == 0 and model.nflex == 0
            and not model.jnt_limited.any() and not model.tendon_limited.any()
            and not (model.dof_frictionloss > 0).any() and not (model.tendon_frictionloss > 0).any()):
        model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
    return model


def build_spec(vessels: list[SceneVessel], obstacles: list[Obstacle] = (), *,
               timestep: float = 0.001, integrator: str = "RK4") -> mujoco.MjSpec:
    """The scene as an uncompiled ``MjSpec`` (for callers that add cameras, sensors, ...)."""
    if not vessels:
        raise ValueError("a scene needs at least one vessel")
    spec = mujoco.MjSpec.from_file(str(vessels[0].definition.scene))
    spec.delete(spec.body("vessel"))
    for actuator in list(spec.actuators):
        spec.delete(actuator)
    _attach_fleet(spec, vessels)
    for obstacle in obstacles:
        _add_obstacle(spec, obstacle)
    spec.option.timestep = timestep
    spec.option.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{integrator.upper()}")
    return spec


# attach_body costs time proportional to the spec attached into (~14 ms a vessel at 400), so a
# large fleet is attached in batches: BATCH vessels into a small spec, then each batch's world
# into the scene (bench/bench_build.py prints the build time against the fleet size).
BATCH = 32
_BATCH_PREFIX = "usvmjbatch"
BATCH_FROM = 128  # smaller fleets (every bundled scenario) are attached one by one, as before
# MuJoCo's arena (constraints, contacts) grows with the fleet: bytes per vessel beyond the
# scene's own size ("Insufficient arena memory" from ~400 vessels otherwise).
ARENA_BYTES_PER_VESSEL = 128 * 1024


def _attach_fleet(spec: mujoco.MjSpec, vessels: list[SceneVessel]) -> None:
    children: dict = {}  # one parsed MJCF per vessel definition, copied per vessel
    if len(vessels) <= BATCH_FROM:
        for vessel in vessels:
            _attach_vessel(spec, vessel, children)
        return
    for start in range(0, len(vessels), BATCH):
        batch = _empty_like(vessels[start], children)
        for vessel in vessels[start:start + BATCH]:
            _attach_vessel(batch, vessel, children)
        # the prefix keeps each batch's copy of the assets apart; stripped from the rest below
        spec.attach(batch, frame=spec.worldbody.add_frame(), prefix=f"{_BATCH_PREFIX}{start}_")
    _strip_prefix(spec)
    memory = len(vessels) * ARENA_BYTES_PER_VESSEL
    if spec.memory < memory:
        spec.memory = memory


def _strip_prefix(spec: mujoco.MjSpec) -> None:
    """Give the batches' bodies, joints, geoms, sites and motors their vessel names back."""
    strip = re.compile(rf"^{_BATCH_PREFIX}\d+_").sub
    for group in (spec.bodies, spec.joints, spec.geoms, spec.sites, spec.actuators, spec.sensors,
                  spec.cameras, spec.lights):
        for element in group:
            if element.name.startswith(_BATCH_PREFIX):
                element.name = strip("", element.name)
    for element, refs in [(a, ("target", "refsite", "slidersite")) for a in spec.actuators] + \
                         [(s, ("objname", "refname")) for s in spec.sensors]:
        for ref in refs:
            value = getattr(element, ref)
            if value.startswith(_BATCH_PREFIX):
                setattr(element, ref, strip("", value))


def _empty_like(vessel: SceneVessel, children: dict) -> mujoco.MjSpec:
    """A spec with ``vessel``'s MJCF options and assets but no body or motor: a batch to fill."""
    path = str(vessel.definition.mjcf)
    if path not in children:
        children[path] = mujoco.MjSpec.from_file(path)
    batch = children[path].copy()
    batch.delete(batch.body("vessel"))
    for actuator in list(batch.actuators):
        batch.delete(actuator)
    return batch


def _attach_vessel(spec: mujoco.MjSpec, vessel: SceneVessel, children: dict | None = None) -> None:
    path = str(vessel.definition.mjcf)
    if children is None:
        child = mujoco.MjSpec.from_file(path)
    else:
        if path not in children:
            children[path] = mujoco.MjSpec.from_file(path)
        child = children[path].copy()
    keep = vessel.actuators
    for actuator in list(child.actuators):
        if actuator.name not in keep:
            child.delete(actuator)
    body = spec.worldbody.add_frame().attach_body(child.body("vessel"), f"{vessel.name}_", "")
    body.name = vessel.name
    if vessel.definition.dynamics == "otter_6dof":  # free body: Fossen's rigid body, propeller filters
        from usv_mj import coupling6
        coupling6.set_mass_properties(body, vessel.params)
        coupling6.set_propellers(spec, f"{vessel.name}_", vessel.params)
        return
    p = vessel.params
    # MuJoCo's inertia is about the CG; Fossen's I_z is about the origin.
    body.ipos = [p.x_g, 0.0, 0.0]
    body.mass = p.m
    # Roll and pitch inertias do not act on the planar joints; scale them with yaw so the
    # triangle inequality MuJoCo checks still holds.
    inertia = np.array(body.inertia, dtype=float)
    izz = p.I_z - p.m * p.x_g ** 2
    body.inertia = inertia * (izz / inertia[2])


def _add_obstacle(spec: mujoco.MjSpec, obstacle: Obstacle) -> None:
    if obstacle.kind not in OBSTACLE_KINDS:
        raise ValueError(f"obstacle {obstacle.name!r}: kind {obstacle.kind!r}, expected one of {OBSTACLE_KINDS}")
    body = spec.worldbody.add_body(name=obstacle.name, pos=[*obstacle.pos, 0.0])
    half_height = obstacle.height / 2
    geom = body.add_geom(name=f"{obstacle.name}_geom", rgba=[0.55, 0.55, 0.5, 1.0])
    if obstacle.kind == "cylinder":
        geom.type, geom.size = mujoco.mjtGeom.mjGEOM_CYLINDER, [obstacle.radius, half_height, 0]
    elif obstacle.kind == "sphere":
        geom.type, geom.size = mujoco.mjtGeom.mjGEOM_SPHERE, [obstacle.radius, 0, 0]
    else:
        geom.type, geom.size = mujoco.mjtGeom.mjGEOM_BOX, [*obstacle.size, half_height]
        c, s = np.cos(obstacle.yaw / 2), np.sin(obstacle.yaw / 2)
        body.quat = [c, 0, 0, s]


def vessel_actuators(model: mujoco.MjModel, vessel: str, actuators: tuple[str, ...],
                     names: list[str] | None = None) -> list[str]:
    """The scene names of ``vessel``'s motors ``actuators`` (unprefixed MJCF names), in model order;
    ``names``: :func:`actuator_names` of the model, computed once for a whole fleet."""
    keep = {f"{vessel}_{a}" for a in actuators}
    names = actuator_names(model) if names is None else names
    return [name for name in names if name in keep]


def actuator_names(model: mujoco.MjModel) -> list[str]:
    return [model.actuator(i).name for i in range(model.nu)]
