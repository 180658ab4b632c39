"""No observer (``none``): Delta_hat = 0."""
from __future__ import annotations

import numba

from usv_mj.observers.common import Observer
from usv_mj.registry import OBSERVERS
from usv_mj.specs import spec

__all__ = ["NoObserverSpec", "NoObserver", "no_observer_kernel"]


@OBSERVERS.register("none", build=lambda s, *, dt, params, n: NoObserver(dt=dt, params=params, n=n))
@spec
class NoObserverSpec:
    """No estimate: Delta_hat = 0 (no fields)."""


class NoObserver(Observer):
    """Delta_hat = 0 (whatever ``delta_hat`` holds: zero after ``reset``)."""

    name = "none"

    def kernel_spec(self):
        """``(no_observer_kernel, (delta_hat (n, 3),))``; see :class:`Observer`."""
        return no_observer_kernel, self._state


@numba.njit(cache=True)
def no_observer_kernel(eta, nu, tau_applied, dt, delta_hat_out, delta_hat):
    """delta_hat_out = delta_hat (the inputs are ignored)."""
    if delta_hat_out.shape[0] != delta_hat.shape[0] or delta_hat_out.shape[1] != 3:
        raise ValueError("observer kernel: expected delta_hat_out (n, 3)")
    for i in range(delta_hat.shape[0]):
        for j in range(3):
            delta_hat_out[i, j] = delta_hat[i, j]
