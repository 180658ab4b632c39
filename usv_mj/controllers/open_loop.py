"""Open loop: a constant body force, whatever the state and the reference (a free-running hull)."""
from __future__ import annotations

import numba
import numpy as np

from usv_mj.controllers.common import Controller, SaturationSpec, saturate
from usv_mj.registry import CONTROLLERS
from usv_mj.specs import field, spec

__all__ = ["OpenLoopSpec", "OpenLoop"]


@CONTROLLERS.register("open_loop", build=lambda s, *, dt, params, n: OpenLoop(s, dt=dt, params=params, n=n))
@spec
class OpenLoopSpec(SaturationSpec):
    """A constant body force (no default: an open-loop run states its force)."""

    tau: tuple[float, float, float] = field(unit="N, N, N m", doc="the body force [X, Y, N] applied to every vessel")


class OpenLoop(Controller):
    """tau = constant ``tau`` [N, N, N m] (broadcast to ``(n, 3)``), ignoring the reference.
    ``compute`` stays numpy (it is a saturated copy and accepts ``None`` inputs); the compiled
    form is :func:`open_loop_kernel`."""

    name = "open_loop"

    def __init__(self, spec: OpenLoopSpec, *, dt, params, n):
        super().__init__(dt=dt, params=params, n=n, tau_max=spec.tau_max)
        self.tau = np.broadcast_to(np.asarray(spec.tau, dtype=float), (n, 3)).copy()
        self._state = (self._packed(), self.tau)

    def compute(self, t, eta, nu, ref, delta_hat):
        return saturate(self.tau.copy(), self.tau_max)

    def kernel_spec(self):
        """``(open_loop_kernel, (packed tau_max, tau (n, 3)))``; see :class:`Controller`."""
        return open_loop_kernel, self._state


@numba.njit(cache=True)
def open_loop_kernel(eta, nu, ref, delta_hat, dt, tau_out, p, tau):
    """tau_out = tau clipped to +-p[0:3]; the measured state and reference are ignored."""
    if tau_out.shape[0] != tau.shape[0] or tau_out.shape[1] != 3:
        raise ValueError("open_loop kernel: expected tau_out (n, 3)")
    for i in range(tau.shape[0]):
        for j in range(3):
            tau_out[i, j] = min(max(tau[i, j], -p[j]), p[j])
