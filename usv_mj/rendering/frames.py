"""Offscreen frames: one GL context and ``mjvScene``, ``qpos`` in, an RGB frame out."""
from __future__ import annotations

import mujoco
import numpy as np

from usv_mj.rendering import annotations
from usv_mj.rendering.backend import gl_context_class
from usv_mj.rendering.cameras import TopCamera
from usv_mj.rendering.overlays import Overlays
from usv_mj.rendering.sea import Sea

_EXTRA_GEOMS = 4000  # user geoms for the overlays, past the model's own


class FrameRenderer:
    """One offscreen GL context and ``mjvScene``: qpos in, an RGB frame (GL row order) out.

    While open, the model's offscreen size is raised to the frame size and, for the fast mode,
    multisampling is off; both are restored on exit.

    Args:
        model: the scene's model.
        backend: the GL backend (:func:`usv_mj.rendering.select_backend`).
        width, height: frame size [px].
        camera: a camera of :mod:`usv_mj.rendering.cameras`.
        bodies: vessel body ids, whose ``x, y`` feed the camera and the wakes.
        fast: no shadows, reflections or multisampling, and no skybox a camera cannot see.
        references: name -> ``(N, 2)`` world ``x, y`` [m], drawn as lines.
        wake_frames: length of each vessel's drawn track, in frames.
        n_frames: frames to be rendered (the wake's history).
        annotate: vessel names, a key for the line colours and (top camera) a scale bar.
        wake_seconds: the wake's length [s], for the key.

    Every frame the water plane is kept under the camera (:mod:`~usv_mj.rendering.sea`);
    cameras that see the sky get the scene's fog as a horizon. With a ``surface``
    (:mod:`~usv_mj.rendering.sea_surface`), the GL context is made from its render-assets
    model, the displaced patch is refreshed at each frame's time, and the lines are lifted by
    the sea's H_s above the crests.
    """

    def __init__(self, model: mujoco.MjModel, backend: str, width: int, height: int, camera,
                 bodies: list[int], fast: bool, references, wake_frames: int, n_frames: int,
                 annotate: bool = True, wake_seconds: float = 0.0, surface=None):
        self.model, self.camera, self.bodies, self.fast = model, camera, bodies, fast
        self.data = mujoco.MjData(model)
        self.opt = mujoco.MjvOption()
        self.scn = mujoco.MjvScene(model, maxgeom=model.ngeom + _EXTRA_GEOMS)
        if fast:
            self.scn.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
            self.scn.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
            if not camera.sees_sky:  # looking straight down at the water
                self.scn.flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = False
        if camera.sees_sky:
            self.scn.flags[mujoco.mjtRndFlag.mjRND_FOG] = True
        self.sea = Sea(model, surface)
        lift = self.sea.surface.sea.hs if self.sea.surface is not None else 0.0  # over the crests
        self.overlays = Overlays(self.scn, references, wake_frames, lift)
        self.annotate = annotate
        self.names = [model.body(b).name for b in bodies]
        self.key = annotations.key_entries(bool(references), wake_seconds if wake_frames > 0 else 0.0)
        self.track = np.zeros((n_frames, len(bodies), 2))
        self.pixels = np.empty((height, width, 3), dtype=np.uint8)
        self.viewport = mujoco.MjrRect(0, 0, width, height)
        self._backend, self._size = backend, (width, height)
        self._gl = self._ctx = None

    def __enter__(self) -> FrameRenderer:
        vis = self.model.vis
        self._saved = (vis.global_.offwidth, vis.global_.offheight, vis.quality.offsamples)
        vis.global_.offwidth = max(vis.global_.offwidth, self._size[0])
        vis.global_.offheight = max(vis.global_.offheight, self._size[1])
        if self.fast:
            vis.quality.offsamples = 0
        try:
            self._gl = gl_context_class(self._backend)(*self._size)
            self._gl.make_current()
            assets = self.sea.surface.assets if self.sea.surface is not None else self.model
            assets.vis.global_.offwidth, assets.vis.global_.offheight = vis.global_.offwidth, vis.global_.offheight
            assets.vis.quality.offsamples = vis.quality.offsamples
            self._ctx = mujoco.MjrContext(assets, mujoco.mjtFontScale.mjFONTSCALE_100)
            mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._ctx)
        except BaseException:
            self.__exit__()
            raise
        return self

    def __exit__(self, *exc) -> None:
        if self._ctx is not None:
            self._ctx.free()
        if self._gl is not None:
            self._gl.free()
        vis = self.model.vis
        vis.global_.offwidth, vis.global_.offheight, vis.quality.offsamples = self._saved

    def render(self, k: int, qpos: np.ndarray, dt: float, t: float = 0.0) -> np.ndarray:
        """Frame ``k`` at ``qpos`` and sim time ``t`` [s] (the sea surface's); ``dt`` [s] since
        the previous frame (camera smoothing)."""
        m, d = self.model, self.data
        d.qpos[:] = qpos
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_camlight(m, d)
        if self.bodies:
            self.track[k] = d.xpos[self.bodies, :2]
        self.camera.update(d, self.track[k], dt)
        mujoco.mjv_updateScene(m, d, self.opt, None, self.camera.cam, mujoco.mjtCatBit.mjCAT_ALL,
                               self.scn)
        self.sea.place(self.scn, self.camera.cam, self._size[0] / self._size[1], t, self._ctx)
        self.overlays.add(self.track, k)
        if self.annotate:
            annotations.add_names(self.scn, d, self.bodies, self.names)
        mujoco.mjr_render(self.viewport, self.scn, self._ctx)
        if self.annotate:
            self._draw_annotations()
        mujoco.mjr_readPixels(self.pixels, None, self.viewport, self._ctx)
        return self.pixels

    def _draw_annotations(self) -> None:
        """The key (bottom left) and, for the top camera, the scale bar (bottom right)."""
        annotations.draw_key(self._ctx, self.viewport, self.key)
        if isinstance(self.camera, TopCamera):
            metres_per_px = 2.0 * self.camera.cam.distance * self.sea.tan_half_fovy / self._size[1]
            annotations.draw_scale_bar(self._ctx, self.viewport, metres_per_px)
