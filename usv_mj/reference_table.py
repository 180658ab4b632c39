"""The one reference table: every vessel's eta_d, eta_d', eta_d'' on the control grid.

References are sampled vectorized, a block of control instants t_k = k dt at a time (a sample of
a spline reference costs ~100 us called alone, ~1 us per instant in a block). The simulation loop,
the compiled inner loop (which reads the block as an array) and the suite's tasks (which read
previews ahead) all read their references from a :class:`ReferenceTable`. References that are not
precomputable (a formation slot following the measured leader) are sampled at the instant.
"""
from __future__ import annotations

import numpy as np

__all__ = ["ReferenceTable"]

_ON_GRID = 1e-9  # s: an instant this close to k dt is the grid instant k


class ReferenceTable:
    """Samples of ``references`` ((reference, vessel indices) pairs over ``n`` vessels; vessels
    without a reference hold zeros) at t_k = k ``dt``, in a window of at least ``block`` rows."""

    def __init__(self, references, n: int, dt: float, block: int = 2000):
        self.references, self.n, self.dt, self.block = list(references), int(n), float(dt), int(block)
        self.precomputable = all(getattr(r, "precomputable", True) for r, _ in self.references)
        self.table = np.zeros((0, self.n, 3, 3))
        self.k0 = 0

    def reset(self) -> None:
        """Forget the window (references that observe the fleet were reset)."""
        self.table, self.k0 = np.zeros((0, self.n, 3, 3)), 0
        for reference, _ in self.references:
            if hasattr(reference, "observe"):  # built from the fleet's measured state
                reference.reset()

    def fill(self, k0: int, count: int) -> None:
        """Sample every reference at the ``count`` instants from k0 at once (the new window)."""
        t = (k0 + np.arange(count)) * self.dt
        table = np.zeros((count, self.n, 3, 3))
        for reference, index in self.references:
            table[:, index] = np.asarray(reference.sample(t)).reshape(count, -1, 3, 3)
        self.table, self.k0 = table, k0

    def rows(self, k: int, count: int = 1) -> np.ndarray:
        """Rows k .. k + count - 1 (count, n, 3, 3), refilling the window from k when needed."""
        if k < self.k0 or k + count > self.k0 + len(self.table):
            self.fill(k, max(self.block, count))
        return self.table[k - self.k0:k - self.k0 + count]

    def window(self, k: int) -> tuple[np.ndarray, int] | None:
        """(table, row of instant k) if the current window holds k, else None."""
        row = k - self.k0
        return (self.table, row) if 0 <= row < len(self.table) else None

    def sample(self, t: float) -> np.ndarray:
        """All vessels' references at ``t`` (n, 3, 3): from the window when t is a grid instant it
        holds, else sampled."""
        k = int(round(t / self.dt))
        if self.precomputable and abs(k * self.dt - t) < _ON_GRID and self.window(k) is not None:
            return self.table[k - self.k0]
        return self.direct(t)

    def direct(self, t) -> np.ndarray:
        """References sampled at ``t`` (a time or an array of times (T,)): (n, 3, 3) or (T, n, 3, 3)."""
        times = np.atleast_1d(np.asarray(t, dtype=float))
        out = np.zeros((len(times), self.n, 3, 3))
        for reference, index in self.references:
            samples = np.asarray(reference.sample(times if np.ndim(t) else t))
            out[:, index] = samples.reshape(len(times), -1, 3, 3)
        return out if np.ndim(t) else out[0]
