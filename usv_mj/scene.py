"""Compose a scene of N vessels, the water and static obstacles with ``mujoco.MjSpec``.

Each vessel is a renamed copy of its folder's MJCF (:mod:`usv_mj.vessels`) attached at the world
origin (its joints' zero is the world origin, so qpos = eta): body ``usv0``, joints ``usv0_x``,
``usv0_y``, ``usv0_yaw``, sites ``usv0_thruster_port``, actuators ``usv0_tau_x``, ... The water,
sky, lights and fixed cameras come from the first vessel's ``scene.xml`` with its own vessel removed.
"""
from __future__ import annotations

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
    for vessel in vessels:
        _attach_vessel(spec, vessel)
    for obstacle in obstacles:
        _add_obstacle(spec, obstacle)
    spec.option.timestep = timestep
    spec.option.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{integrator.upper()}")
    return spec


def _attach_vessel(spec: mujoco.MjSpec, vessel: SceneVessel) -> None:
    child = mujoco.MjSpec.from_file(str(vessel.definition.mjcf))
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


def vessel_actuators(model: mujoco.MjModel, vessel: str, actuators: tuple[str, ...]) -> list[str]:
    """The scene names of ``vessel``'s motors ``actuators`` (unprefixed MJCF names), in model order."""
    keep = {f"{vessel}_{a}" for a in actuators}
    return [model.actuator(i).name for i in range(model.nu) if model.actuator(i).name in keep]
