"""The sea surface of a video: the water plane kept under the camera, so it covers the fleet anywhere.

The scene's water is a plane of finite size (``models/<vessel>/scene.xml``: 1 km square). A
fleet that travels further, or a top camera zoomed out past the plane's edge, would look at
the void. Every frame, after ``mjv_updateScene``, the plane's scene geom (the rendered copy,
not the model) is moved under the camera's look-at point by whole texture tiles -- so the
pattern stays fixed on the water and does not slide with the camera -- and enlarged to
:data:`_COVER` times the half span the camera can see. Cameras that can see the horizon are
rendered with the scene's fog, which fades the sea into a sky-coloured haze.
"""
from __future__ import annotations

import math

import mujoco
import numpy as np

_COVER = 1.5          # plane half size / visible half span of the camera (corners included)
_WATER_NAMES = ("water",)


def water_geom(model: mujoco.MjModel) -> int:
    """The id of the water plane: the geom named ``water``, else the first plane; -1 if none."""
    for name in _WATER_NAMES:
        geom = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)
        if geom >= 0 and model.geom_type[geom] == mujoco.mjtGeom.mjGEOM_PLANE:
            return geom
    planes = np.flatnonzero(model.geom_type == mujoco.mjtGeom.mjGEOM_PLANE)
    return int(planes[0]) if planes.size else -1


def tile_size(model: mujoco.MjModel, geom: int) -> float:
    """The period [m] of the plane's texture pattern (0 if untextured or not uniform)."""
    mat = model.geom_matid[geom]
    if mat < 0 or not model.mat_texuniform[mat]:
        return 0.0
    repeat = float(model.mat_texrepeat[mat][0])
    return 1.0 / repeat if repeat > 0 else 0.0


class Sea:
    """Re-centre and resize the water plane's scene geom under a camera, every frame; with a
    ``surface`` (:class:`~usv_mj.rendering.sea_surface.SeaSurface`), also the displaced patch."""

    def __init__(self, model: mujoco.MjModel, surface=None):
        self.surface = surface if surface is not None and surface.active else None
        self.geom = water_geom(model)
        self.tile = tile_size(model, self.geom) if self.geom >= 0 else 0.0
        self.half_size = model.geom_size[self.geom, :2].copy() if self.geom >= 0 else np.zeros(2)
        self.tan_half_fovy = math.tan(math.radians(model.vis.global_.fovy) / 2)
        self._index = -1

    def place(self, scn: mujoco.MjvScene, cam: mujoco.MjvCamera, aspect: float, t: float = 0.0,
              con: mujoco.MjrContext | None = None) -> None:
        """Move the plane under ``cam.lookat`` and make it cover what a free camera sees; with a
        surface, refresh its patch at time ``t`` [s] (uploaded to ``con``) under the camera."""
        geom = self._find(scn) if self.geom >= 0 else None
        if geom is None:
            return
        free = cam.type == mujoco.mjtCamera.mjCAMERA_FREE
        if not free and self.surface is None:
            return
        look, distance = (np.array(cam.lookat[:2], dtype=float), cam.distance) if free else _gl_look(scn)
        span = distance * self.tan_half_fovy * max(aspect, 1.0) * math.sqrt(2.0)
        if free:  # a fixed camera sees the plane its scene's author placed for it
            center = np.round(look / self.tile) * self.tile if self.tile > 0 else look
            geom.pos[:2] = center
            geom.size[:2] = np.maximum(self.half_size, _COVER * span)
        if self.surface is not None and con is not None:
            self.surface.update(t, look, _COVER * span, con)
            self.surface.add_geom(scn, geom)

    def _find(self, scn: mujoco.MjvScene):
        """The plane's geom in ``scn`` (its index is cached: the scene's order does not change)."""
        i = self._index
        if 0 <= i < scn.ngeom and self._is_water(scn.geoms[i]):
            return scn.geoms[i]
        for i in range(scn.ngeom):
            if self._is_water(scn.geoms[i]):
                self._index = i
                return scn.geoms[i]
        return None

    def _is_water(self, g) -> bool:
        return g.objtype == mujoco.mjtObj.mjOBJ_GEOM and g.objid == self.geom


def _gl_look(scn: mujoco.MjvScene) -> tuple[np.ndarray, float]:
    """Where a (fixed) camera's view axis meets z = 0 and how far that is [m] (the camera's
    ground point and height when it looks up or level)."""
    gl = scn.camera[0]
    pos, forward = np.array(gl.pos, dtype=float), np.array(gl.forward, dtype=float)
    if forward[2] < -1e-3:
        distance = float(pos[2] / -forward[2])
        return pos[:2] + distance * forward[:2], distance
    return pos[:2], max(abs(float(pos[2])), 1.0)
