"""A sea surface displaced by the run's elevation field: a MuJoCo height field under the camera.

When a run has a sea state, its log holds the wave components (``/sea/components``,
:mod:`usv_mj.recording.sea`) and the video shows that field, the one the physics used: every
frame the elevation ``zeta(t, x, y)`` is evaluated on an ``N x N`` grid around the camera's
look-at point (:meth:`usv_mj.recording.sea.SeaComponents.grid`), written into a height field and
re-uploaded (``mujoco.mjr_uploadHField``); the water plane stays as the far sea, lowered under
the patch's lowest point, so the water still covers wherever the fleet goes.

The height field lives in a *render-assets model*: the scene's compiled model has none, and a
compiled model cannot be extended, so :func:`render_assets_model` compiles a model holding the
scene's textures, materials and planes (same order, so the scene's material and plane ids hold)
and the visual settings, plus the height field; the GL context is made from it, while ``mjv_updateScene`` still
runs on the scene's model. A scene with meshes, height fields or skins of its own is not copied
(:func:`render_assets_model` returns ``None``) and keeps the flat plane.

Heights: the height field stores ``(zeta - z_min) / (z_max - z_min)`` as float32, placed at
``z_min``; the heights rendered equal ``zeta`` to float32 quantisation, ``(z_max - z_min) 2^-24``
(~3e-9 m for H_s = 2 cm; ``tests/test_sea_surface.py`` measures it). The grid spacing is a power
of two metres, but no larger than a quarter of the peak wavelength (else the grid would alias the
waves), and the patch centre snaps to the spacing, so vertices do not slide with the camera.
The surface and the far plane are drawn in the water texture's mean colour: the speckles of the
texture would hide the shading of the slopes, the only cue of a wave under MuJoCo's lights.
"""
from __future__ import annotations

import math

import mujoco
import numpy as np

from usv_mj.recording.sea import SeaComponents

POINTS = 49             # height-field samples per axis (re-uploading costs ~5 ms a frame at 49)
_SAMPLES_PER_WAVELENGTH = 4.0
_BASE_M = 1e-3          # the height field's base (MuJoCo needs > 0)
_PLANE_BELOW_M = 1e-3   # the far-sea plane sits this far under the patch's lowest point


def render_assets_model(model: mujoco.MjModel, points: int = POINTS) -> mujoco.MjModel | None:
    """``model``'s textures, materials and visual settings plus one ``points`` x ``points`` height
    field (the last); ``None`` if ``model`` has meshes, height fields or skins (not copied)."""
    if model.nmesh or model.nhfield or model.nskin:
        return None
    spec = mujoco.MjSpec()
    for i in range(model.ntex):
        w, h, c = int(model.tex_width[i]), int(model.tex_height[i]), int(model.tex_nchannel[i])
        tex = spec.add_texture(name=f"tex{i}", type=mujoco.mjtTexture(int(model.tex_type[i])),
                               width=w, height=h, nchannel=c)
        adr = int(model.tex_adr[i])
        tex.data = model.tex_data[adr:adr + w * h * c].tobytes()
    for i in range(model.nmat):
        mat = spec.add_material(name=f"mat{i}", rgba=model.mat_rgba[i], emission=float(model.mat_emission[i]),
                                specular=float(model.mat_specular[i]), shininess=float(model.mat_shininess[i]),
                                reflectance=float(model.mat_reflectance[i]), texrepeat=model.mat_texrepeat[i],
                                texuniform=bool(model.mat_texuniform[i]))
        mat.metallic, mat.roughness = float(model.mat_metallic[i]), float(model.mat_roughness[i])
        mat.textures = [f"tex{t}" if t >= 0 else "" for t in model.mat_texid[i]]
    for i in np.flatnonzero(model.geom_type == mujoco.mjtGeom.mjGEOM_PLANE):  # their display lists, in order
        mat = int(model.geom_matid[i])
        spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=model.geom_size[i],
                                material=f"mat{mat}" if mat >= 0 else "", contype=0, conaffinity=0)
    spec.add_hfield(name="sea", nrow=points, ncol=points, size=[1.0, 1.0, 1.0, _BASE_M],
                    userdata=[0.0] * (points * points))
    assets = spec.compile()
    for group in ("global_", "headlight", "map", "quality", "rgba", "scale"):
        src, dst = getattr(model.vis, group), getattr(assets.vis, group)
        for name in dir(src):
            if not name.startswith("_"):
                try:
                    setattr(dst, name, getattr(src, name))
                except (AttributeError, TypeError):
                    pass
    for name in ("extent", "center", "meansize", "meanmass", "meaninertia"):
        setattr(assets.stat, name, getattr(model.stat, name))
    return assets


def grid_spacing(sea: SeaComponents, half_span: float, points: int = POINTS) -> float:
    """The patch's grid spacing [m]: a power of two covering ``half_span`` [m] with ``points``
    samples, but no coarser than a quarter of the peak wavelength g T_p^2 / (2 pi) (a constant:
    a camera that zooms out past it sees the far plane beyond the patch)."""
    finest = sea.peak_wavelength / _SAMPLES_PER_WAVELENGTH
    need = max(2.0 * half_span / (points - 1), 1e-6)
    return min(2.0 ** math.ceil(math.log2(need)), finest)


class SeaSurface:
    """The height-field patch of one sea, refreshed under a free camera every frame."""

    def __init__(self, model: mujoco.MjModel, sea: SeaComponents, points: int = POINTS):
        self.sea, self.points = sea, int(points)
        self.assets = render_assets_model(model, self.points)
        self.hfield = self.assets.nhfield - 1 if self.assets is not None else -1
        self.zeta = np.zeros((self.points, self.points))
        self.xs = self.ys = np.zeros(self.points)
        self.z_min = 0.0
        self.rgba = None

    @property
    def active(self) -> bool:
        return self.assets is not None

    def update(self, t: float, center, half_span: float, con: mujoco.MjrContext) -> None:
        """Evaluate zeta at ``t`` [s] on the patch around ``center`` [m] and upload it."""
        step = grid_spacing(self.sea, half_span, self.points)
        c = np.round(np.asarray(center, dtype=float)[:2] / step) * step
        self.xs, self.ys, self.zeta = self.sea.square(t, c, step, self.points)
        z_min, z_max = float(self.zeta.min()), float(self.zeta.max())
        span = max(z_max - z_min, 1e-9)
        m, h = self.assets, self.hfield
        m.hfield_size[h] = (0.5 * (self.xs[-1] - self.xs[0]), 0.5 * (self.ys[-1] - self.ys[0]), span, _BASE_M)
        adr = int(m.hfield_adr[h])
        m.hfield_data[adr:adr + self.zeta.size] = ((self.zeta - z_min) / span).ravel()  # row = y, col = x
        self.z_min = z_min
        mujoco.mjr_uploadHField(m, con, h)

    def _plain_rgba(self, water) -> np.ndarray:
        """The water's colour without its texture: the texture's mean times the material's rgba.
        A speckled texture hides the shading of the waves' slopes, so the sea surface and the
        far plane are drawn in this plain colour."""
        rgba = np.array(water.rgba, dtype=np.float32)
        tex = int(self.assets.mat_texid[water.matid, mujoco.mjtTextureRole.mjTEXROLE_RGB]) if water.matid >= 0 else -1
        if tex >= 0:
            m = self.assets
            w, h, c = int(m.tex_width[tex]), int(m.tex_height[tex]), int(m.tex_nchannel[tex])
            texels = m.tex_data[int(m.tex_adr[tex]):int(m.tex_adr[tex]) + w * h * c].reshape(-1, c)
            rgba[:3] *= texels[:, :3].mean(axis=0) / 255.0
        return rgba

    def heights(self) -> np.ndarray:
        """The heights [m] the renderer draws, ``(ny, nx)`` at ``(xs, ys)``: from the height field."""
        m, h = self.assets, self.hfield
        adr = int(m.hfield_adr[h])
        data = m.hfield_data[adr:adr + self.points ** 2].astype(float).reshape(self.points, self.points)
        return self.z_min + data * float(m.hfield_size[h, 2])

    def add_geom(self, scn: mujoco.MjvScene, water) -> None:
        """Append the patch to ``scn`` with ``water``'s (the plane's scene geom) material, and
        lower the plane under it."""
        if scn.ngeom >= scn.maxgeom:
            return
        g = scn.geoms[scn.ngeom]
        pos = np.array([0.5 * (self.xs[0] + self.xs[-1]), 0.5 * (self.ys[0] + self.ys[-1]), self.z_min])
        size = self.assets.hfield_size[self.hfield, :3]
        if self.rgba is None:
            self.rgba = self._plain_rgba(water)
        mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_HFIELD, size, pos, np.eye(3).ravel(), self.rgba)
        g.dataid, g.matid = self.hfield, -1
        water.matid, water.rgba[:] = -1, self.rgba
        g.emission, g.specular, g.shininess, g.reflectance = (water.emission, water.specular,
                                                              water.shininess, water.reflectance)
        g.category = mujoco.mjtCatBit.mjCAT_STATIC
        scn.ngeom += 1
        water.pos[2] = self.z_min - _PLANE_BELOW_M
