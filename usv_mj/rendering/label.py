"""The sim-time label: a 3x5 bitmap font drawn into the frame (no font dependency, ~0.1 ms)."""
from __future__ import annotations

import numpy as np

_LABEL_SCALE = 4               # pixels per font dot
_LABEL_MARGIN_PX = 8
# 3x5 glyphs, rows top to bottom, "#" = dot (a data table: `duplicates` pairs its alike rows).
_GLYPHS = {
    "0": ("###", "#.#", "#.#", "#.#", "###"), "1": (".#.", "##.", ".#.", ".#.", "###"),
    "2": ("###", "..#", "###", "#..", "###"), "3": ("###", "..#", ".##", "..#", "###"),
    "4": ("#.#", "#.#", "###", "..#", "..#"), "5": ("###", "#..", "###", "..#", "###"),
    "6": ("###", "#..", "###", "#.#", "###"), "7": ("###", "..#", ".#.", ".#.", ".#."),
    "8": ("###", "#.#", "###", "#.#", "###"), "9": ("###", "#.#", "###", "..#", "###"),
    ".": ("...", "...", "...", "...", ".#."), "-": ("...", "...", "###", "...", "..."),
    "=": ("...", "###", "...", "###", "..."), " ": ("...", "...", "...", "...", "..."),
    "t": (".#.", "###", ".#.", ".#.", ".##"), "s": (".##", "#..", ".#.", "..#", "##."),
}
_GLYPH_MASKS = {c: np.array([[ch == "#" for ch in row] for row in g]) for c, g in _GLYPHS.items()}


def draw_label(image: np.ndarray, text: str, *, scale: int = _LABEL_SCALE,
               margin: int = _LABEL_MARGIN_PX) -> None:
    """Draw ``text`` (digits, ``t s . - =`` and space) white on a dark box, top left, in place.

    ``image`` is ``(H, W, 3)`` uint8 with row 0 at the top (pass ``pixels[::-1]`` for GL rows).
    """
    w = (4 * len(text) - 1) * scale
    h = 5 * scale
    box = image[margin:margin + h + 2 * scale, margin:margin + w + 2 * scale]
    box[:] = box // 3
    for i, ch in enumerate(text):
        mask = np.kron(_GLYPH_MASKS.get(ch, _GLYPH_MASKS[" "]), np.ones((scale, scale), bool))
        x0 = margin + scale + 4 * scale * i
        cell = image[margin + scale:margin + scale + h, x0:x0 + 3 * scale]
        cell[mask[:cell.shape[0], :cell.shape[1]]] = 255
