"""Compose a scene of N vessels, the water and static obstacles with ``mujoco.MjSpec``.

Each vessel is a renamed copy of ``models/<model>/<model>.xml`` attached at the world origin (its
joints' zero is the world origin, so qpos = eta): body ``usv0``, joints ``usv0_x``, ``usv0_y``,
``usv0_yaw``, sites ``usv0_thruster_port``, actuators ``usv0_tau_x``, ... The water, sky, lights
and fixed cameras come from ``models/<model>/scene.xml`` with its own vessel removed.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from usv_mj import hydrodynamics as hd

MODELS_DIR = Path(__file__).resolve().parent / "models"
if not MODELS_DIR.is_dir():  # running from a source checkout
    MODELS_DIR = Path(__file__).resolve().parent.parent / "models"

GENERALIZED_ACTUATORS = ("tau_x", "tau_y", "tau_n")
THRUSTER_ACTUATORS = ("thruster_port", "thruster_stbd", "thruster_bow")
ACTUATOR_SETS = {"generalized": GENERALIZED_ACTUATORS, "thrusters": THRUSTER_ACTUATORS}
OBSTACLE_KINDS = ("cylinder", "box", "sphere")


def available_models() -> list[str]:
    return sorted(p.name for p in MODELS_DIR.iterdir() if (p / f"{p.name}.xml").is_file())


@dataclass(frozen=True, kw_only=True)
class VesselSpec:
    """One vessel of a scene: its name, model folder, hull parameters and actuator set."""

    name: str
    model: str = "cybership2"
    params: hd.HullParams = field(default_factory=hd.HullParams.cybership2)
    actuators: str = "generalized"  # or "thrusters"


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


def build_scene(vessels: list[VesselSpec], obstacles: list[Obstacle] = (), *,
                timestep: float = 0.001, integrator: str = "RK4") -> mujoco.MjModel:
    """Compile the scene; hull inertia is taken from each vessel's parameters (m, I_z, x_g)."""
    return build_spec(vessels, obstacles, timestep=timestep, integrator=integrator).compile()


def build_spec(vessels: list[VesselSpec], obstacles: list[Obstacle] = (), *,
               timestep: float = 0.001, integrator: str = "RK4") -> mujoco.MjSpec:
    """The scene as an uncompiled ``MjSpec`` (for callers that add cameras, sensors, ...)."""
    if not vessels:
        raise ValueError("a scene needs at least one vessel")
    spec = mujoco.MjSpec.from_file(str(MODELS_DIR / vessels[0].model / "scene.xml"))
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


def _attach_vessel(spec: mujoco.MjSpec, vessel: VesselSpec) -> None:
    path = MODELS_DIR / vessel.model / f"{vessel.model}.xml"
    if not path.is_file():
        raise ValueError(f"unknown model {vessel.model!r}: expected one of {available_models()}")
    child = mujoco.MjSpec.from_file(str(path))
    keep = ACTUATOR_SETS[vessel.actuators]
    for actuator in list(child.actuators):
        if actuator.name not in keep:
            child.delete(actuator)
    body = spec.worldbody.add_frame().attach_body(child.body("vessel"), f"{vessel.name}_", "")
    body.name = vessel.name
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


def vessel_actuators(model: mujoco.MjModel, vessel: str) -> list[str]:
    """Names of a vessel's actuators in the scene, in model order."""
    prefix = f"{vessel}_"
    return [model.actuator(i).name for i in range(model.nu) if model.actuator(i).name.startswith(prefix)]


def hull_dimensions(model: mujoco.MjModel, vessel: str) -> tuple[float, float, float]:
    """(length, beam, height) [m] of a vessel's collision hull (for logs and video)."""
    geom = model.geom(f"{vessel}_hull_collision")
    radius, half_length = geom.size[0], geom.size[1]
    return 2 * (half_length + radius), 2 * radius, 0.12
