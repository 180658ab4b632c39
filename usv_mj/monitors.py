"""What the loop watches at log instants without changing the run: contact events and the hulls'
validity envelopes (moved out of :mod:`usv_mj.sim`, which re-exports both)."""
from __future__ import annotations

import mujoco
import numpy as np

__all__ = ["ContactMonitor", "EnvelopeMonitor", "SimulationStopped", "NUMERIC_LIMIT"]

NUMERIC_LIMIT = 1e8  # [m, rad, m/s, rad/s] a generalized coordinate or velocity beyond it has exploded


class SimulationStopped(RuntimeError):
    """The run stopped at ``time`` because of ``vessel`` (a name, or None if MuJoCo does not say)."""

    def __init__(self, time: float, reason: str, vessel: str | None = None):
        where = f" ({vessel})" if vessel else ""
        super().__init__(f"simulation {self.verb} at t = {time:.3f} s{where}: {reason}")
        self.time, self.reason, self.vessel = time, reason, vessel

    verb = "stopped"


class ContactMonitor:
    """Counts contact events: a pair of bodies that starts touching (time, bodies, impact speed)
    after being apart for more than :attr:`REBOUND` seconds. Hulls that grind or bounce against
    each other make MuJoCo's contact flicker at millisecond intervals (after the impact of
    ``paper_fig13_15_formation_saturated_antiwindup`` at 2.009 s its pair touched again 92 times in
    20 s, 39 of them in the next 0.26 s); those are one event, the first touch's.

    :meth:`update` must see every instant at which the set of touching pairs changes, releases
    included: the loops call it after a period whose physics left a contact or while
    :attr:`touching`; the compiled blocks return for it only when the set changed
    (:func:`usv_mj.fastloop_contacts.contacts_changed` on :meth:`block_args`)."""

    CAPACITY = 64  # touching pairs the compiled check holds (beyond: every contact returns to Python)
    REBOUND = 0.5  # [s] a pair apart for at most this long that touches again: the same event

    def __init__(self, model: mujoco.MjModel):
        self.model = model
        self.events: list[dict] = []
        self._touching: set[tuple[int, int]] = set()
        self._released: dict[tuple[int, int], float] = {}  # pair -> when it was last seen apart
        self._codes, self._count = np.zeros(self.CAPACITY, np.int64), np.zeros(1, np.int64)
        self._where = np.array([0, 0, 0, model.nbody], np.int64)
        self._args = (self._where, np.ascontiguousarray(model.geom_bodyid, np.int32), self._codes, self._count,
                      np.zeros(self.CAPACITY, np.int64))
        self._data = None

    @property
    def touching(self) -> bool:
        """Whether some pair of bodies touched at the last :meth:`update`."""
        return bool(self._touching)

    def update(self, data: mujoco.MjData, recorder=None) -> None:
        now = set()
        if data.ncon:
            contacts = data.contact
            self._bind(data, contacts)
            for c in contacts[:data.ncon]:
                pair = tuple(sorted((int(self.model.geom_bodyid[c.geom1]), int(self.model.geom_bodyid[c.geom2]))))
                if pair in now:
                    continue
                now.add(pair)
                if pair not in self._touching and data.time - self._released.get(pair, -np.inf) > self.REBOUND:
                    self._record(data, pair, np.asarray(c.frame[:3]), recorder)
        for pair in self._touching - now:
            self._released[pair] = float(data.time)
        self._touching = now
        codes = sorted(a * self.model.nbody + b for a, b in now)
        self._count[0] = len(codes) if len(codes) <= self.CAPACITY else self.CAPACITY + 1
        self._codes[:min(len(codes), self.CAPACITY)] = codes[:self.CAPACITY]

    def _bind(self, data, contacts) -> None:
        """Where ``data``'s contacts are (read while it holds one: an empty list has no address)."""
        if self._data is not data:
            self._data = data
            self._where[:3] = contacts.geom1.ctypes.data, contacts.geom2.ctypes.data, contacts.geom1.strides[0]

    def block_args(self, data: mujoco.MjData) -> tuple:
        """The compiled blocks' ``con`` for ``data`` (usv_mj/fastloop_contacts.py)."""
        if self._data is not data:
            self._data = None
            self._where[:3] = 0
            if data.ncon:
                self._bind(data, data.contact)
        return self._args

    def _record(self, data, pair, normal, recorder) -> None:
        vel = np.zeros((2, 6))
        for k, body in enumerate(pair):
            mujoco.mj_objectVelocity(self.model, data, mujoco.mjtObj.mjOBJ_BODY, body, vel[k], 0)
        speed = float(abs(np.dot(vel[0, 3:] - vel[1, 3:], normal)))
        event = {"t": float(data.time), "body1": self.model.body(pair[0]).name,
                 "body2": self.model.body(pair[1]).name, "impact_speed": speed}
        self.events.append(event)
        if recorder is not None:
            recorder.write_event(data.time, "/events/contact", event)


class EnvelopeMonitor:
    """Speeds and forces beyond each hull's validity envelope (``vessel.toml`` ``[envelope]``),
    checked at every log instant: the first excursion per vessel and quantity (time, value,
    envelope) and the peaks. Reported, never stopped, except that a speed above ``max_speed``
    (``[simulation] max_speed``, if given) raises :class:`SimulationStopped`."""

    QUANTITIES = (("speed", "m/s", "max_speed"), ("force", "N", "max_force"), ("moment", "N m", "max_moment"))

    def __init__(self, names, envelopes, max_speed=None):
        self.names, self.max_speed = list(names), max_speed
        self.limits = np.array([[getattr(e, key) for _, _, key in self.QUANTITIES] for e in envelopes])
        self.peaks = np.zeros_like(self.limits)
        self._seen = np.zeros(self.limits.shape, bool)
        self.excursions: list[dict] = []

    def update(self, t: float, nu: np.ndarray, tau: np.ndarray) -> None:
        values = np.stack([np.hypot(nu[:, 0], nu[:, 1]), np.hypot(tau[:, 0], tau[:, 1]), np.abs(tau[:, 2])], 1)
        np.maximum(self.peaks, values, out=self.peaks)
        for i, q in zip(*np.nonzero((values > self.limits) & ~self._seen)):
            self._seen[i, q] = True
            name, unit, key = self.QUANTITIES[q]
            self.excursions.append({"t": float(t), "vessel": self.names[i], "quantity": name, "unit": unit,
                                    "value": float(values[i, q]), "envelope": float(self.limits[i, q])})
        self._stop(t, values)

    def update_block(self, t: np.ndarray, nu: np.ndarray, tau: np.ndarray) -> None:
        """:meth:`update` at each of the instants ``t`` (m,) in turn, ``nu``, ``tau`` (m, n, 3)."""
        values = np.stack([np.hypot(nu[..., 0], nu[..., 1]), np.hypot(tau[..., 0], tau[..., 1]), np.abs(tau[..., 2])], 2)
        np.maximum(self.peaks, values.max(axis=0), out=self.peaks)
        over = (values > self.limits) & ~self._seen
        first = np.where(over.any(axis=0), over.argmax(axis=0), -1)  # each (vessel, quantity)'s first instant
        for r, i, q in sorted((int(first[i, q]), i, q) for i, q in zip(*np.nonzero(first >= 0))):
            self._seen[i, q] = True
            name, unit, key = self.QUANTITIES[q]
            self.excursions.append({"t": float(t[r]), "vessel": self.names[i], "quantity": name, "unit": unit,
                                    "value": float(values[r, i, q]), "envelope": float(self.limits[i, q])})
        if self.max_speed is not None and (values[:, :, 0] > self.max_speed).any():
            r = int(np.argmax((values[:, :, 0] > self.max_speed).any(axis=1)))
            self._stop(float(t[r]), values[r])

    def _stop(self, t, values) -> None:
        if self.max_speed is not None and (values[:, 0] > self.max_speed).any():
            i = int(np.argmax(values[:, 0]))
            raise SimulationStopped(t, f"speed {values[i, 0]:.4g} m/s > [simulation] max_speed = {self.max_speed:g} m/s",
                                    self.names[i])
