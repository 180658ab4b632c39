"""Formation slots as references: the followers' desired poses from the leader's (see
:mod:`usv_mj.formation` for the maths), and the measured leader a ``source = "measured"``
formation follows."""
from __future__ import annotations

import numpy as np

from usv_mj import hydrodynamics as hd
from usv_mj.formation.shapes import rotate

__all__ = ["FRAMES", "FormationReference", "MeasuredLeader", "Slot", "MeasuredSlot"]

FRAMES = ("world", "leader")
DEFAULT_FILTER_TIME = 0.05  # s; low-pass time constant of the measured leader's eta'' estimate
_MAX_EXTRAPOLATION = 1.0    # s; a measured leader not observed for this long is an error


class FormationReference:
    """The slots of k followers as one vectorized reference: ``sample(t)`` has shape
    ``np.shape(t) + (k, 3, 3)`` (per follower rows eta_d, eta_d', eta_d''; columns x, y, psi).

    ``leader``: anything with ``sample(t) -> np.shape(t) + (3, 3)`` (a guidance reference or a
    :class:`MeasuredLeader`); ``offsets`` (k, 2) [m] world vectors (``frame = "world"``) or
    leader-frame [ahead, port] (``frame = "leader"``). See the module docstring for the maths.
    """

    def __init__(self, leader, offsets, frame: str = "world"):
        if frame not in FRAMES:
            raise ValueError(f"formation.frame = {frame!r}: expected one of {', '.join(FRAMES)}")
        self.leader, self.frame = leader, frame
        self.offsets = np.asarray(offsets, dtype=float).reshape(-1, 2)
        # sim.py samples precomputable references in blocks ahead of time; a measured leader is not
        self.precomputable = not isinstance(leader, MeasuredLeader)
        self._cache_t, self._cache = None, None

    def __len__(self) -> int:
        return len(self.offsets)

    def observe(self, *args, **kwargs) -> None:
        """Pass the fleet's measured state on to a measured leader (no-op otherwise)."""
        if isinstance(self.leader, MeasuredLeader):
            self.leader.observe(*args, **kwargs)
            self._cache_t = None

    def reset(self) -> None:
        if isinstance(self.leader, MeasuredLeader):
            self.leader.reset()
        self._cache_t = None

    def sample_cached(self, t) -> np.ndarray:
        """:meth:`sample`, reusing the last result when ``t`` is the same (for :class:`Slot`)."""
        t = np.asarray(t, dtype=float)
        last = self._cache_t
        if last is None or last.shape != t.shape or not np.array_equal(last, t):
            self._cache, self._cache_t = self.sample(t), t.copy()
        return self._cache

    def sample(self, t) -> np.ndarray:
        lead = np.asarray(self.leader.sample(t), dtype=float)   # (..., 3, 3)
        out = np.repeat(lead[..., None, :, :], len(self.offsets), axis=-3)  # (..., k, 3, 3)
        if self.frame == "world":
            out[..., 0, :2] += self.offsets
            return out
        psi, r, r_dot = lead[..., 0, 2], lead[..., 1, 2], lead[..., 2, 2]
        ro = rotate(psi[..., None], self.offsets)               # R c, (..., k, 2)
        sro = np.stack([-ro[..., 1], ro[..., 0]], -1)           # S R c
        out[..., 0, :2] += ro
        out[..., 1, :2] += r[..., None, None] * sro
        out[..., 2, :2] += r_dot[..., None, None] * sro - (r * r)[..., None, None] * ro
        return out


class MeasuredLeader:
    """The leader's measured pose as a reference (``source = "measured"``).

    :meth:`observe` is called once per control period with the fleet's measured state; it keeps
    eta_L, eta_L' = R(psi_L) nu_L and an estimate a_L of eta_L'', low-pass filtered with time
    constant ``filter_time`` T_f [s] (a' = (a_raw - a)/T_f, discretised exactly). a_raw is the
    model-based R M^-1 tau + Delta_hat when the caller passes ``tau`` and ``delta_hat`` (the
    observer's plant, observers.py), else the backward difference of eta_L'.
    :meth:`sample` extrapolates at constant a_L from the last observation t_k:

        eta(t) = eta_k + eta_k' (t - t_k) + a_L (t - t_k)^2 / 2,  eta'(t) = eta_k' + a_L (t - t_k)

    so the slot is continuous within a period. Sampling more than 1 s past the last observation
    (or past t = 1 s before any) raises: the simulation is not feeding the leader's state (see
    docs/formation.md, hooks).
    """

    def __init__(self, index: int, eta0, nu0, *, mass=None, filter_time: float = DEFAULT_FILTER_TIME):
        if not (np.isfinite(filter_time) and filter_time > 0):
            raise ValueError(f"formation.filter_time = {filter_time!r}: expected a positive time constant [s]")
        self.index, self.filter_time = int(index), float(filter_time)
        self.mass_inv = None if mass is None else np.linalg.inv(np.asarray(mass, dtype=float))
        self._eta0 = np.asarray(eta0, dtype=float).copy()
        self._nu0 = np.asarray(nu0, dtype=float).copy()
        self.reset()

    def reset(self) -> None:
        self.t = 0.0
        self.eta = self._eta0.copy()
        self.eta_dot = hd.rotation(self.eta[2]) @ self._nu0
        self.eta_ddot = np.zeros(3)
        self._observed = False

    def observe(self, t: float, eta: np.ndarray, nu: np.ndarray, tau: np.ndarray | None = None,
                delta_hat: np.ndarray | None = None) -> None:
        """Take the leader's row of the fleet's measured ``eta``, ``nu`` (n, 3) at time t [s];
        ``tau`` (n, 3) [N, N, N m] applied and ``delta_hat`` (n, 3) observer estimates, optional."""
        i = self.index
        eta_i = np.array(eta[i], dtype=float)
        eta_dot = hd.rotation(eta_i[2]) @ np.asarray(nu[i], dtype=float)
        dt = float(t) - self.t
        if tau is not None and delta_hat is not None and self.mass_inv is not None:
            raw = hd.rotation(eta_i[2]) @ (self.mass_inv @ np.asarray(tau[i], dtype=float)) + delta_hat[i]
        elif self._observed and dt > 0:
            raw = (eta_dot - self.eta_dot) / dt
        else:
            raw = self.eta_ddot
        if self._observed and dt > 0:
            self.eta_ddot = raw + (self.eta_ddot - raw) * np.exp(-dt / self.filter_time)
        self.t, self.eta, self.eta_dot, self._observed = float(t), eta_i, eta_dot, True

    def sample(self, t) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        if np.any(t - self.t > _MAX_EXTRAPOLATION):
            raise RuntimeError(
                f"formation.source = 'measured': the leader was last observed at t = {self.t:.3f} s and is "
                f"sampled at t = {float(np.max(t)):.3f} s; the simulation must call observe() every control "
                f"period (docs/formation.md)")
        h = (t - self.t)[..., None]
        eta = self.eta + self.eta_dot * h + 0.5 * self.eta_ddot * h * h
        eta_dot = self.eta_dot + self.eta_ddot * h
        eta_ddot = np.broadcast_to(self.eta_ddot, eta.shape)
        return np.stack([eta, eta_dot, eta_ddot], -2)



class Slot:
    """Follower j of a :class:`FormationReference` as a one-vessel reference (``sample(t)`` is
    ``np.shape(t) + (3, 3)``). The slots of a formation share one vectorized evaluation per t."""

    def __init__(self, formation: FormationReference, j: int):
        self.formation, self.j = formation, int(j)
        self.precomputable = formation.precomputable

    def sample(self, t) -> np.ndarray:
        return self.formation.sample_cached(t)[..., self.j, :, :]


class MeasuredSlot(Slot):
    """The first slot of a measured-leader formation: the one that forwards :meth:`observe`."""

    def observe(self, t, eta, nu, tau=None, delta_hat=None) -> None:
        """Called by the simulation once per control period, before the references are sampled,
        with the fleet's measured ``eta``, ``nu`` (n, 3) and optionally the applied ``tau`` and the
        observers' ``delta_hat`` (n, 3)."""
        self.formation.observe(t, eta, nu, tau, delta_hat)

    def reset(self) -> None:
        self.formation.reset()

