"""Open loop: a constant body force, or a schedule of propeller shaft speeds, whatever the state and
the reference (a free-running hull).

``tau = [X, Y, N]`` is a body force the vessel's actuators produce (``commands = "tau"``, as every
law); ``propeller_speed = [[t, n_1, n_2], ...]`` (:mod:`usv_mj.controllers.propeller_schedule`) are
shaft-speed commands written to the propellers directly (``commands = "actuators"``: no allocation),
checked at load against the vessel's propellers. Exactly one of the two is given.
"""
from __future__ import annotations

import numba
import numpy as np

from usv_mj.controllers.common import Controller, SaturationSpec, saturate
from usv_mj.controllers.propeller_schedule import PropellerSchedule, PropellerScheduleSpec
from usv_mj.registry import CONTROLLERS
from usv_mj.specs import SpecError, field, spec

__all__ = ["OpenLoopSpec", "OpenLoop", "PropellerOpenLoop"]


def _build(s, *, dt, params, n):
    if s.propeller_speed is not None:
        return PropellerOpenLoop(s, dt=dt, n=n)
    return OpenLoop(s, dt=dt, params=params, n=n)


@CONTROLLERS.register("open_loop", build=_build)
@spec
class OpenLoopSpec(SaturationSpec):
    """A constant body force, or a shaft-speed schedule (no default: an open-loop run states its input)."""

    vessel_dynamics = ("planar_3dof", "otter_6dof")  # the vessel models this kind runs on
    tau: tuple[float, float, float] | None = field(None, unit="N, N, N m",
                                                   doc="the body force [X, Y, N] applied to every vessel")
    propeller_speed: tuple[tuple[float, ...], ...] | None = field(
        None, unit="s, rad/s", min_len=1, max_len=10_000,
        doc="rows [t, n_1, ..., n_k]: shaft speeds held from t (zero-order hold), written to the propellers")

    def check(self) -> None:
        if self.tau is None and self.propeller_speed is None:
            raise SpecError.missing("tau", "missing; expected a list of 3 finite numbers, or propeller_speed = "
                                    "[[t, n_1, ...], ...]")
        if self.tau is not None and self.propeller_speed is not None:
            raise SpecError("propeller_speed", [list(r) for r in self.propeller_speed[:1]],
                            "expected no propeller_speed with tau (give one of the two)")
        if self.propeller_speed is not None:
            if self.tau_max is not None:
                raise SpecError("tau_max", list(self.tau_max), "expected none with propeller_speed (shaft speeds are not clipped by tau_max)")
            PropellerScheduleSpec(propeller_speed=self.propeller_speed)

    @property
    def commands(self) -> str:
        """"actuators" (propeller_speed) or "tau"."""
        return "tau" if self.propeller_speed is None else "actuators"

    @property
    def actuator_count(self) -> int | None:
        """Columns of propeller commands (k of [t, n_1, ..., n_k]), or None."""
        return None if self.propeller_speed is None else len(self.propeller_speed[0]) - 1


class OpenLoop(Controller):
    """tau = constant ``tau`` [N, N, N m] (broadcast to ``(n, 3)``), ignoring the reference.
    ``compute`` stays numpy (it is a saturated copy and accepts ``None`` inputs); the compiled
    form is :func:`open_loop_kernel`."""

    name = "open_loop"
    commands = "tau"

    def __init__(self, spec: OpenLoopSpec, *, dt, params, n):
        super().__init__(dt=dt, params=params, n=n, tau_max=spec.tau_max)
        self.tau = np.broadcast_to(np.asarray(spec.tau, dtype=float), (n, 3)).copy()
        self._state = (self._packed(), self.tau)

    def compute(self, t, eta, nu, ref, delta_hat):
        return saturate(self.tau.copy(), self.tau_max)

    def kernel_spec(self):
        """``(open_loop_kernel, (packed tau_max, tau (n, 3)))``; see :class:`Controller`."""
        return open_loop_kernel, self._state


class PropellerOpenLoop:
    """Shaft-speed commands (n, k) [rad/s] of a schedule, the same for the ``n`` vessels of its group;
    the loop writes them to the propellers' ctrl (``commands = "actuators"``)."""

    name = "propeller_schedule"
    commands = "actuators"

    def __init__(self, spec: OpenLoopSpec, *, dt, n):
        self.dt, self.n = float(dt), int(n)
        self.schedule = PropellerSchedule(PropellerScheduleSpec(propeller_speed=spec.propeller_speed))
        self.internals: dict[str, np.ndarray] = {}

    def reset(self, t, eta, nu, ref) -> None:
        pass

    def compute(self, t, eta, nu, ref, delta_hat) -> np.ndarray:
        return np.broadcast_to(self.schedule.at(t), (self.n, self.schedule.speeds.shape[1])).copy()


@numba.njit(cache=True)
def open_loop_kernel(eta, nu, ref, delta_hat, dt, tau_out, p, tau):
    """tau_out = tau clipped to +-p[0:3]; the measured state and reference are ignored."""
    if tau_out.shape[0] != tau.shape[0] or tau_out.shape[1] != 3:
        raise ValueError("open_loop kernel: expected tau_out (n, 3)")
    for i in range(tau.shape[0]):
        for j in range(3):
            tau_out[i, j] = min(max(tau[i, j], -p[j]), p[j])
