"""Cameras of a video: top-down fitted to the fleet, chase behind one vessel, or the model's own.

Every camera has ``cam`` (the ``mujoco.MjvCamera`` to render with), ``sees_sky`` (whether a
skybox can be in view) and ``update(data, fleet_xy, dt)``, called once a frame after the
kinematics with the vessels' world ``x, y`` ``(n, 2)`` [m] and ``dt`` [s] since the last frame.
The vessels' size comes from the compiled model: the bounding radius of their bodies' geoms
(``model.geom_rbound``), whatever the geoms' shapes.
"""
from __future__ import annotations

import math

import mujoco
import numpy as np

_TOP_MARGIN = 1.3             # frame 30 % more than the fleet's bounding box
_TOP_MIN_HALF_SPAN_M = 3.0    # never zoom in closer than +-3 m (CyberShip II is 1.255 m long)
_TOP_TAU_GROW_S = 0.15        # zoom out fast, so that no vessel leaves the frame ...
_TOP_TAU_SHRINK_S = 1.5       # ... and zoom in slowly, so that the view does not pump
_TOP_TAU_CENTER_S = 0.3
_CHASE_ELEVATION_DEG = -20.0
_CHASE_TAU_HEADING_S = 0.5
_CHASE_DISTANCE_HULLS = 4.0   # chase camera distance, in hull bounding diameters
# A vessel body without geoms: the top camera pads by 1 m, the chase camera takes a 1 m hull.
_TOP_DEFAULT_PAD_M = 1.0
_CHASE_DEFAULT_DIAMETER_M = 1.0


def vessel_body_ids(model: mujoco.MjModel, vessel_bodies: list[str] | None) -> list[int]:
    """Body ids of the vessels: ``vessel_bodies`` by name, or by default the bodies that carry
    a planar joint named ``<body>_x`` (the scene builder's convention)."""
    if vessel_bodies is not None:
        ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name) for name in vessel_bodies]
        missing = [name for name, i in zip(vessel_bodies, ids) if i < 0]
        if missing:
            raise ValueError(f"vessel_bodies {missing} are not bodies of the model")
        return ids
    return [b for b in range(1, model.nbody)
            if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"{model.body(b).name}_x") >= 0]


def _bounding_radius(model: mujoco.MjModel, bodies: list[int], default: float) -> float:
    """The largest geom bounding radius [m] of ``bodies``; ``default`` if they have no geoms."""
    geoms = np.isin(model.geom_bodyid, bodies)
    return float(model.geom_rbound[geoms].max()) if geoms.any() else default


def _smooth(current: float, target: float, dt: float, tau: float) -> float:
    return current + (1.0 - math.exp(-dt / tau)) * (target - current)


def _free_camera() -> mujoco.MjvCamera:
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    return cam


class TopCamera:
    """Looks straight down (screen up = +y), fitted to the fleet's bounding box, smoothed."""

    sees_sky = False

    def __init__(self, model: mujoco.MjModel, aspect: float, pad: float):
        self.cam = _free_camera()
        self.cam.elevation = -90.0
        self.cam.azimuth = 90.0
        self._tan = math.tan(math.radians(model.vis.global_.fovy) / 2)
        self._aspect = aspect
        self._pad = pad
        self._state: list[float] | None = None

    def update(self, data: mujoco.MjData, xy: np.ndarray, dt: float) -> None:
        lo, hi = xy.min(axis=0), xy.max(axis=0)
        cx, cy = 0.5 * (lo + hi)
        half_x, half_y = (0.5 * (hi - lo) + self._pad) * _TOP_MARGIN
        half = max(half_y, half_x / self._aspect, _TOP_MIN_HALF_SPAN_M)
        target = [cx, cy, half / self._tan]
        if self._state is None:
            self._state = target
        else:
            s = self._state
            s[0] = _smooth(s[0], cx, dt, _TOP_TAU_CENTER_S)
            s[1] = _smooth(s[1], cy, dt, _TOP_TAU_CENTER_S)
            tau = _TOP_TAU_GROW_S if target[2] > s[2] else _TOP_TAU_SHRINK_S
            s[2] = _smooth(s[2], target[2], dt, tau)
        self.cam.lookat[:] = (self._state[0], self._state[1], 0.0)
        self.cam.distance = self._state[2]


class ChaseCamera:
    """A free camera behind one vessel, looking along its (smoothed) heading."""

    sees_sky = True

    def __init__(self, model: mujoco.MjModel, body: int):
        self.cam = _free_camera()
        self.cam.elevation = _CHASE_ELEVATION_DEG
        diameter = 2.0 * _bounding_radius(model, [body], 0.5 * _CHASE_DEFAULT_DIAMETER_M)
        self.cam.distance = _CHASE_DISTANCE_HULLS * diameter
        self._body = body
        self._heading: float | None = None

    def update(self, data: mujoco.MjData, xy: np.ndarray, dt: float) -> None:
        xmat = data.xmat[self._body]
        heading = math.atan2(xmat[3], xmat[0])
        if self._heading is None:
            self._heading = heading
        else:
            delta = (heading - self._heading + math.pi) % (2 * math.pi) - math.pi
            self._heading += (1.0 - math.exp(-dt / _CHASE_TAU_HEADING_S)) * delta
        self.cam.lookat[:] = data.xpos[self._body]
        self.cam.azimuth = math.degrees(self._heading)


class FixedCamera:
    """A camera of the model, as placed there."""

    sees_sky = True

    def __init__(self, cam_id: int):
        self.cam = mujoco.MjvCamera()
        self.cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self.cam.fixedcamid = cam_id

    def update(self, data: mujoco.MjData, xy: np.ndarray, dt: float) -> None:
        pass


def make_camera(model: mujoco.MjModel, camera: str, bodies: list[int], aspect: float):
    """``"top"``, ``"chase:<vessel body>"`` or the name of one of the model's cameras."""
    if camera == "top":
        if not bodies:
            raise ValueError("camera='top' needs vessel bodies; pass vessel_bodies=[...]")
        return TopCamera(model, aspect, _bounding_radius(model, bodies, _TOP_DEFAULT_PAD_M))
    if camera.startswith("chase:"):
        name = camera.split(":", 1)[1]
        body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
        if body < 0:
            raise ValueError(f"camera={camera!r}: no body named {name!r}")
        return ChaseCamera(model, body)
    cam_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
    if cam_id < 0:
        names = [model.camera(i).name for i in range(model.ncam)]
        raise ValueError(f"camera={camera!r} is not 'top', 'chase:<vessel>' or one of the "
                         f"model's cameras {names}")
    return FixedCamera(cam_id)
