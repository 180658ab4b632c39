"""Shared pieces of the tracking laws: sig(), the tracking errors and the input map.

Every law here is written for the paper's second-order form (Li et al. 2023, eq. 15)

    x1' = x2,   x2' = R(psi) M^-1 tau + Delta,        x1 = eta, x2 = eta' = R(psi) nu,

so a law that wants eta'' = v asks for tau = M R(psi)^T (v - Delta_hat): the inverse of the
input map ``M~^-1 R = R M^-1`` (the paper prints ``tau = M~ R (...)``, which is not that inverse;
see docs/paper.md, eq. 30).
"""
from __future__ import annotations

import numba
import numpy as np
from numba.core.errors import NumbaError

from usv_mj.hydrodynamics import mass_matrix
from usv_mj.specs import field, spec

__all__ = ["sig", "wrap_angle", "rotate", "tracking_errors", "InputMap", "SaturationSpec", "TrackingSpec",
           "Controller", "saturate", "as_fleet_arrays"]


def sig(x, p):
    """sig^p(x) = |x|^p sign(x), elementwise (what the paper writes ``sign(x)^p``)."""
    x = np.asarray(x, dtype=float)
    return np.sign(x) * np.abs(x) ** p


def wrap_angle(a):
    """Angle(s) wrapped to [-pi, pi)."""
    return (np.asarray(a, dtype=float) + np.pi) % (2.0 * np.pi) - np.pi


def rotate(cos, sin, v, *, transpose=False):
    """R(psi) v (or R^T v) for (n, 3) vectors, given cos psi and sin psi of shape (n,)."""
    s = -sin if transpose else sin
    out = np.empty_like(v)
    out[:, 0] = cos * v[:, 0] - s * v[:, 1]
    out[:, 1] = s * v[:, 0] + cos * v[:, 1]
    out[:, 2] = v[:, 2]
    return out


def tracking_errors(eta, nu, ref, *, wrap_heading=True):
    """x_e1 = eta - eta_d, x_e2 = R(psi) nu - eta_d' (paper eq. 26), each ``(n, 3)``, and
    (cos psi, sin psi).

    ``ref`` is ``(n, 3, 3)``: rows eta_d, eta_d', eta_d''. With ``wrap_heading`` the yaw error
    is wrapped to [-pi, pi) so an unwrapped heading ramp (T_D1: psi_d = 0.2 t + 2) is tracked
    modulo 2 pi.
    """
    eta = np.asarray(eta, dtype=float)
    cs = (np.cos(eta[:, 2]), np.sin(eta[:, 2]))
    e1 = eta - ref[:, 0]
    if wrap_heading:
        e1[:, 2] = wrap_angle(e1[:, 2])
    return e1, rotate(*cs, np.asarray(nu, dtype=float)) - ref[:, 1], cs


class InputMap:
    """tau = M R(psi)^T a: the body force that makes the input part of eta'' equal a (n, 3)."""

    def __init__(self, params):
        self.mass = np.broadcast_to(mass_matrix(params), (len(params), 3, 3)).copy()
        self.mass_inv = np.linalg.inv(self.mass)

    def force(self, cs, a):
        """M R^T a; ``cs`` = (cos psi, sin psi) from :func:`tracking_errors`."""
        return np.matmul(self.mass, rotate(*cs, a, transpose=True)[:, :, None])[:, :, 0]

    def acceleration(self, cs, tau):
        """R M^-1 tau, the input part of eta'' (the paper's M~^-1 R tau)."""
        return rotate(*cs, np.matmul(self.mass_inv, np.asarray(tau, float)[:, :, None])[:, :, 0])


def saturate(tau, tau_max):
    """Clip each axis to +-tau_max (``None``: ideal actuators)."""
    if tau_max is None:
        return tau
    return np.clip(tau, -tau_max, tau_max, out=tau)


@spec
class SaturationSpec:
    """What every controller spec carries: the per-axis actuator limit."""

    tau_max: tuple[float, float, float] | None = field(
        None, unit="N, N, N m", gt=0, doc="per-axis limit |tau_i| <= tau_max_i on X, Y, N (none: ideal actuators)")


@spec
class TrackingSpec(SaturationSpec):
    """What every tracking law's spec carries: the limit and the heading-error convention."""

    wrap_heading: bool = field(True, doc="wrap the yaw error to [-pi, pi) (track an unwrapped psi_d modulo 2 pi)")


class Controller:
    """Base of the tracking laws: ``reset`` then ``compute`` once per control period ``dt``.

    ``compute(t, eta, nu, ref, delta_hat)`` takes the measured state ``(n, 3)``, the stacked
    reference samples ``(n, 3, 3)`` and the observer's estimate of Delta ``(n, 3)`` [units of
    eta''] and returns the body force tau ``(n, 3)`` [N, N, N m], saturated per axis at
    ``tau_max`` when given. Laws with memory (integrals) advance it by ``dt`` in ``compute``.
    The returned array is the law's own output buffer, overwritten by the next ``compute``:
    copy it to keep it.

    Compiled-loop protocol (laws that have one define ``kernel_spec``; the base class does
    not, so ``hasattr(law, "kernel_spec")`` tells): ``kernel, state = law.kernel_spec()``
    gives a ``numba.njit`` function and a tuple of the law's arrays such that, inside or
    outside compiled code,

        kernel(eta, nu, ref, delta_hat, dt, tau_out, *state)

    is one ``compute``: it reads ``eta, nu (n, 3)``, ``ref (n, 3, 3)``, ``delta_hat (n, 3)``
    (C-contiguous float64), writes the saturated tau into ``tau_out (n, 3)`` and advances the
    law's memory by ``dt`` in the ``state`` arrays, in place. Pass ``dt = law.dt`` for the
    same numbers as ``compute`` (bit for bit). ``state`` aliases the law's attributes
    (``integral``, ``internals``, ...), so compiled and Python calls may be interleaved;
    ``reset`` writes into the same arrays, so a spec taken once stays valid. The state tuple
    holds arrays only (gains, tau_max and flags are packed in a float64 vector), hence a
    compiled caller types it once per law. Shapes are checked (``ValueError``), dtypes are not.

    A law is built from its kind's spec, ``Law(spec, *, dt, params, n)`` (the registry's
    builder convention); the spec (a :class:`SaturationSpec`) has checked every gain.
    """

    name = "controller"

    def __init__(self, *, dt: float, params, n: int, tau_max=None):
        if not dt > 0:
            raise ValueError(f"controller dt = {dt!r}: expected a positive period [s]")
        if len(params) != n:
            raise ValueError(f"controller: params describe {len(params)} vessels, n = {n}")
        self.dt, self.n = float(dt), int(n)
        self.input_map = InputMap(params)
        self.tau_max = None if tau_max is None else np.array(tau_max, dtype=float)  # checked by the spec
        self.internals: dict[str, np.ndarray] = {}
        self._tau = np.zeros((n, 3))

    def reset(self, t, eta, nu, ref) -> None:
        pass

    def compute(self, t, eta, nu, ref, delta_hat) -> np.ndarray:
        raise NotImplementedError

    def _packed(self, *values) -> np.ndarray:
        """[tau_max (inf: none) x3, *values] as one float64 vector (one kernel argument)."""
        limit = np.full(3, np.inf) if self.tau_max is None else self.tau_max
        return np.array([*limit, *values], dtype=float)

    _convert = False  # set once a call needed converted inputs (numba retries failed typing per call)

    def _run(self, kernel, eta, nu, ref, delta_hat):
        """``kernel`` into the output buffer. Inputs that are not (n, 3)/(n, 3, 3) arrays (lists,
        (3,) rows to broadcast) are converted and the call retried; from then on this law
        converts first (a failed numba typing costs ~2 ms, the conversion a few us)."""
        if not self._convert:
            try:
                kernel(eta, nu, ref, delta_hat, self.dt, self._tau, *self._state)
                return self._tau
            except (NumbaError, ValueError):
                self._convert = True
        eta, nu, delta_hat = as_fleet_arrays((self.n, 3), eta, nu, delta_hat)
        ref, = as_fleet_arrays((self.n, 3, 3), ref)
        kernel(eta, nu, ref, delta_hat, self.dt, self._tau, *self._state)
        return self._tau


def as_fleet_arrays(shape, *arrays):
    """Each array as a C-contiguous float64 array broadcast to ``shape`` (numpy's error if it cannot)."""
    return tuple(np.ascontiguousarray(np.broadcast_to(np.asarray(a, dtype=float), shape)) for a in arrays)


# --- compiled building blocks (scalar forms of the numpy helpers above) ----------------------

@numba.njit(cache=True)
def spow(x, p):
    """sig^p(x) for a scalar, as :func:`sig`."""
    a = abs(x)
    if a == 0.0:
        return 0.0
    v = a ** p
    return v if x > 0 else -v


@numba.njit(cache=True, inline="always")
def check_controller_shapes(eta, nu, ref, delta_hat, tau_out):
    n = tau_out.shape[0]
    if (eta.shape[0] != n or nu.shape[0] != n or ref.shape[0] != n or delta_hat.shape[0] != n
            or eta.shape[1] != 3 or nu.shape[1] != 3 or delta_hat.shape[1] != 3 or tau_out.shape[1] != 3
            or ref.shape[1] != 3 or ref.shape[2] != 3):
        raise ValueError("controller kernel: expected eta, nu, delta_hat, tau_out (n, 3) and ref (n, 3, 3)")


@numba.njit(cache=True)
def errors_row(eta, nu, ref, i, wrap):
    """Vessel i of :func:`tracking_errors`: (cos psi, sin psi, x_e1 (3 floats), x_e2 (3 floats))."""
    c, s = np.cos(eta[i, 2]), np.sin(eta[i, 2])
    e10 = eta[i, 0] - ref[i, 0, 0]
    e11 = eta[i, 1] - ref[i, 0, 1]
    e12 = eta[i, 2] - ref[i, 0, 2]
    if wrap:
        e12 = (e12 + np.pi) % (2.0 * np.pi) - np.pi
    e20 = (c * nu[i, 0] - s * nu[i, 1]) - ref[i, 1, 0]
    e21 = (s * nu[i, 0] + c * nu[i, 1]) - ref[i, 1, 1]
    e22 = nu[i, 2] - ref[i, 1, 2]
    return c, s, e10, e11, e12, e20, e21, e22


@numba.njit(cache=True)
def force_row(mass, i, c, s, a0, a1, a2, limit, tau_out):
    """tau_out[i] = M R^T a (:meth:`InputMap.force`), clipped to +-limit[0:3] (:func:`saturate`)."""
    b0 = c * a0 + s * a1
    b1 = -s * a0 + c * a1
    for j in range(3):
        v = mass[i, j, 0] * b0 + mass[i, j, 1] * b1 + mass[i, j, 2] * a2
        m = limit[j]
        if v > m:
            v = m
        elif v < -m:
            v = -m
        tau_out[i, j] = v
