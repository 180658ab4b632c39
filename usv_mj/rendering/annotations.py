"""What a video frame says besides the scene: vessel names, a scale bar and a key for the lines.

Names are ``mjGEOM_LABEL`` user geoms above each vessel (MuJoCo projects them for any camera);
the scale bar and the key are drawn in the GL framebuffer after ``mjr_render`` with
``mjr_rectangle``/``mjr_text``, before the pixels are read back. The scale bar is drawn only for
the top camera, whose image scale is uniform: metres per pixel = 2 d tan(fovy / 2) / height.
"""
from __future__ import annotations

import math

import mujoco
import numpy as np

from usv_mj.rendering.overlays import REFERENCE_RGBA, WAKE_RGBA

_NAME_HEIGHT_M = 0.4          # label height above the vessel's origin [m]
_BAR_FRACTION = 0.2           # the scale bar is the nice length nearest this fraction of the width
_MARGIN_PX = 12
_SWATCH_PX = (28, 5)
_ROW_PX = 22
_TEXT_RGB = (1.0, 1.0, 1.0)
_IDENTITY_MAT = np.eye(3).ravel()
_WHITE = np.ones(4, dtype=np.float32)


def add_names(scn: mujoco.MjvScene, data: mujoco.MjData, bodies: list[int], names: list[str]) -> None:
    """A text label with each vessel's name just above it (skipped if the scene is full)."""
    for body, name in zip(bodies, names):
        if scn.ngeom >= scn.maxgeom:
            return
        geom = scn.geoms[scn.ngeom]
        pos = data.xpos[body] + (0.0, 0.0, _NAME_HEIGHT_M)
        mujoco.mjv_initGeom(geom, mujoco.mjtGeom.mjGEOM_LABEL, np.zeros(3), pos, _IDENTITY_MAT, _WHITE)
        geom.label = name
        scn.ngeom += 1


def nice_length(target: float) -> float:
    """The length 1, 2 or 5 x 10^k [m] nearest ``target`` (> 0) on a log scale."""
    exponent = math.floor(math.log10(target))
    candidates = [m * 10.0 ** e for e in (exponent, exponent + 1) for m in (1.0, 2.0, 5.0)]
    return min(candidates, key=lambda c: abs(math.log(c / target)))


def _format_length(metres: float) -> str:
    return f"{metres:g} m" if metres >= 1 else f"{metres * 100:g} cm"


def draw_scale_bar(ctx: mujoco.MjrContext, viewport: mujoco.MjrRect, metres_per_px: float) -> float:
    """A white bar of a nice length, bottom right, labelled; returns its length [m]."""
    length = nice_length(_BAR_FRACTION * viewport.width * metres_per_px)
    px = max(int(round(length / metres_per_px)), 1)
    x0 = viewport.width - _MARGIN_PX - px
    mujoco.mjr_rectangle(mujoco.MjrRect(x0 - 1, _MARGIN_PX - 1, px + 2, 8), 0.0, 0.0, 0.0, 0.6)
    mujoco.mjr_rectangle(mujoco.MjrRect(x0, _MARGIN_PX, px, 6), 1.0, 1.0, 1.0, 1.0)
    mujoco.mjr_text(mujoco.mjtFont.mjFONT_NORMAL, _format_length(length), ctx,
                    x0 / viewport.width, (_MARGIN_PX + 12) / viewport.height, *_TEXT_RGB)
    return length


def key_entries(references: bool, wake_seconds: float) -> list[tuple[str, tuple]]:
    """(text, rgba) of the line colours a frame shows (no wake entry for ``wake_seconds`` = 0)."""
    entries = [("reference (eta_d)", REFERENCE_RGBA)] if references else []
    return entries + ([(f"wake (last {wake_seconds:g} s)", WAKE_RGBA)] if wake_seconds > 0 else [])


def draw_key(ctx: mujoco.MjrContext, viewport: mujoco.MjrRect, entries: list[tuple[str, tuple]]) -> None:
    """A swatch and a name per line colour, bottom left, on a dark backing."""
    if not entries:
        return
    height = _ROW_PX * len(entries) + 6
    mujoco.mjr_rectangle(mujoco.MjrRect(_MARGIN_PX - 6, _MARGIN_PX - 6, 190, height), 0.0, 0.0, 0.0, 0.45)
    for row, (text, rgba) in enumerate(reversed(entries)):
        y = _MARGIN_PX + row * _ROW_PX
        mujoco.mjr_rectangle(mujoco.MjrRect(_MARGIN_PX, y + 4, *_SWATCH_PX), *rgba[:3], 1.0)
        mujoco.mjr_text(mujoco.mjtFont.mjFONT_NORMAL, text, ctx, (_MARGIN_PX + _SWATCH_PX[0] + 8) / viewport.width,
                        (y + 2) / viewport.height, *_TEXT_RGB)
