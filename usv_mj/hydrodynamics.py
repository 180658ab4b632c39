"""The 3-DOF manoeuvring model of a surface vessel, in pure numpy (never imports MuJoCo).

    eta' = R(psi) nu
    M nu' + C(nu) nu + D(nu) nu = tau + delta                 (paper eq. 6; Fossen 2021, eq. 6.117)

with M = M_RB + M_A, C = C_RB + C_A and D(nu) of Table 1's structure (Skjetne, Smogeli & Fossen
2004, eqs. 9-12). A fleet is arrays: every function takes ``nu`` of shape ``(3,)`` or ``(n, 3)``
and a :class:`HullParams` (one hull) or :class:`FleetParams` (fields of shape ``(n,)``).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, fields

import numpy as np

__all__ = [
    "HullParams", "FleetParams", "ParameterError", "PARAM_NAMES",
    "rotation", "mass_matrix", "rigid_body_mass_matrix", "added_mass_matrix",
    "coriolis", "coriolis_rigid_body", "coriolis_added_mass", "damping",
    "acceleration", "dynamics", "kinetic_energy",
]


class ParameterError(ValueError):
    """A hull parameter set that is not physical (M not SPD, damping not passive)."""


# Speed envelope in which damping must be passive (nu^T D(nu) nu > 0). CyberShip II is a 1:70
# model (1.255 m); it was identified below 1 m/s. Beyond ~15 m/s sway the fitted polynomial of
# Skjetne et al. (2004) stops being passive, which is outside any physical operating point.
PASSIVITY_ENVELOPE = (5.0, 5.0, 5.0)  # |u| [m/s], |v| [m/s], |r| [rad/s]


_VALIDATED: set[tuple] = set()  # hulls validate() accepted, by value


@dataclass(frozen=True, kw_only=True)
class HullParams:
    """Rigid-body, added-mass and damping parameters of one hull (Fossen's textbook names).

    Units: ``m`` [kg]; ``I_z`` [kg m^2], yaw inertia about the body origin (Fossen's convention);
    ``x_g`` [m], CG ahead of the origin; added mass ``X_udot``, ``Y_vdot`` [kg], ``Y_rdot``,
    ``N_vdot`` [kg m], ``N_rdot`` [kg m^2]; damping derivatives ``X_u`` [kg/s], ``X_uu`` (X_|u|u)
    [kg/m], ``X_uuu`` [kg s/m^2], ``Y_v``, ``Y_vv``, ``Y_rv`` (Y_|r|v), ``Y_r``, ``Y_vr``, ``Y_rr``,
    ``N_v``, ``N_vv``, ``N_rv``, ``N_r``, ``N_vr``, ``N_rr`` in the matching SI units.

    ``__post_init__`` refuses a set whose M is not symmetric positive definite or whose damping is
    not passive inside :data:`PASSIVITY_ENVELOPE`.
    """

    m: float
    I_z: float
    x_g: float
    X_udot: float
    Y_vdot: float
    Y_rdot: float
    N_vdot: float
    N_rdot: float
    X_u: float
    X_uu: float
    X_uuu: float
    Y_v: float
    Y_vv: float
    Y_rv: float
    Y_r: float
    Y_vr: float
    Y_rr: float
    N_v: float
    N_vv: float
    N_rv: float
    N_r: float
    N_vr: float
    N_rr: float
    source: str = ""

    def __post_init__(self):
        for f in fields(self):
            if f.name == "source":
                continue
            value = getattr(self, f.name)
            if not isinstance(value, (int, float)) or isinstance(value, bool) or not np.isfinite(value):
                raise ParameterError(f"hull parameter {f.name} = {value!r}: expected a finite number")
        # validate() costs ~30 ms (a 35^3 passivity grid); a fleet repeats one hull many times.
        key = tuple(getattr(self, f.name) for f in fields(self) if f.name != "source")
        if key not in _VALIDATED:
            validate(self)
            if len(_VALIDATED) >= 4096:
                _VALIDATED.clear()
            _VALIDATED.add(key)

    def replace(self, **overrides) -> "HullParams":
        """A copy with some parameters changed (re-validated)."""
        unknown = sorted(set(overrides) - set(PARAM_NAMES))
        if unknown:
            raise ParameterError(f"unknown hull parameter {unknown[0]!r}: expected one of {', '.join(PARAM_NAMES)}")
        return dataclasses.replace(self, **overrides)

    def as_dict(self) -> dict[str, float]:
        return {name: getattr(self, name) for name in PARAM_NAMES}


PARAM_NAMES: tuple[str, ...] = tuple(f.name for f in fields(HullParams) if f.name != "source")



@dataclass(frozen=True)
class FleetParams:
    """The parameters of n hulls as arrays of shape ``(n,)`` (same names as :class:`HullParams`)."""

    hulls: tuple[HullParams, ...]

    def __getattr__(self, name):
        if name in PARAM_NAMES:
            return np.array([getattr(h, name) for h in self.hulls], dtype=float)
        raise AttributeError(name)

    def __len__(self):
        return len(self.hulls)


def _p(params, name):
    return np.asarray(getattr(params, name), dtype=float)


def rotation(psi) -> np.ndarray:
    """R(psi), body to world, shape ``psi.shape + (3, 3)`` (paper eq. 8)."""
    psi = np.asarray(psi, dtype=float)
    c, s = np.cos(psi), np.sin(psi)
    out = np.zeros(psi.shape + (3, 3))
    out[..., 0, 0], out[..., 0, 1] = c, -s
    out[..., 1, 0], out[..., 1, 1] = s, c
    out[..., 2, 2] = 1.0
    return out


def _matrix(rows) -> np.ndarray:
    """Stack a 3x3 nested list of equal-shape arrays into shape ``(..., 3, 3)``."""
    rows = [np.broadcast_arrays(*row) for row in rows]
    return np.stack([np.stack(row, axis=-1) for row in rows], axis=-2)


def rigid_body_mass_matrix(params) -> np.ndarray:
    """M_RB about the body origin (Fossen 2021, eq. 6.7), shape ``(..., 3, 3)``."""
    m, x_g, I_z = _p(params, "m"), _p(params, "x_g"), _p(params, "I_z")
    z = np.zeros_like(m)
    return _matrix([[m, z, z], [z, m, m * x_g], [z, m * x_g, I_z]])


def added_mass_matrix(params) -> np.ndarray:
    """M_A = -[[X_udot, 0, 0], [0, Y_vdot, Y_rdot], [0, N_vdot, N_rdot]] (Table 1)."""
    g = lambda n: -_p(params, n)  # noqa: E731
    z = np.zeros_like(g("X_udot"))
    return _matrix([[g("X_udot"), z, z], [z, g("Y_vdot"), g("Y_rdot")], [z, g("N_vdot"), g("N_rdot")]])


def mass_matrix(params) -> np.ndarray:
    """M = M_RB + M_A: m11 = m - X_udot, m22 = m - Y_vdot, m23 = m x_g - Y_rdot, ... (Table 1)."""
    return rigid_body_mass_matrix(params) + added_mass_matrix(params)


def _skew_c(a13, a23):
    z = np.zeros_like(a13)
    return _matrix([[z, z, a13], [z, z, a23], [-a13, -a23, z]])


def coriolis_rigid_body(params, nu) -> np.ndarray:
    """C_RB(nu), skew-symmetric (Fossen 2021, eq. 6.99 with the origin at the waterline)."""
    nu = np.asarray(nu, dtype=float)
    u, v, r = nu[..., 0], nu[..., 1], nu[..., 2]
    m, x_g = _p(params, "m"), _p(params, "x_g")
    return _skew_c(-m * (x_g * r + v), m * u)


def coriolis_added_mass(params, nu) -> np.ndarray:
    """C_A(nu), skew-symmetric; uses the symmetric part (Y_rdot + N_vdot)/2 of M_A."""
    nu = np.asarray(nu, dtype=float)
    u, v, r = nu[..., 0], nu[..., 1], nu[..., 2]
    y_rdot = 0.5 * (_p(params, "Y_rdot") + _p(params, "N_vdot"))
    return _skew_c(_p(params, "Y_vdot") * v + y_rdot * r, -_p(params, "X_udot") * u)


def coriolis(params, nu) -> np.ndarray:
    """C(nu) = C_RB + C_A: c13 = -m22 v - m23 r, c23 = m11 u (Table 1)."""
    return coriolis_rigid_body(params, nu) + coriolis_added_mass(params, nu)


def damping(params, nu) -> np.ndarray:
    """D(nu) of Table 1 / Skjetne et al. (2004) eq. 12, shape ``(..., 3, 3)``.

    d11 = -X_u - X_|u|u |u| - X_uuu u^2
    d22 = -Y_v - Y_|v|v |v| - Y_|r|v |r|     d23 = -Y_r - Y_|v|r |v| - Y_|r|r |r|
    d32 = -N_v - N_|v|v |v| - N_|r|v |r|     d33 = -N_r - N_|v|r |v| - N_|r|r |r|
    """
    nu = np.asarray(nu, dtype=float)
    u, v, r = nu[..., 0], nu[..., 1], nu[..., 2]
    au, av, ar = np.abs(u), np.abs(v), np.abs(r)
    p = lambda n: _p(params, n)  # noqa: E731
    d11 = -p("X_u") - p("X_uu") * au - p("X_uuu") * u * u
    d22 = -p("Y_v") - p("Y_vv") * av - p("Y_rv") * ar
    d23 = -p("Y_r") - p("Y_vr") * av - p("Y_rr") * ar
    d32 = -p("N_v") - p("N_vv") * av - p("N_rv") * ar
    d33 = -p("N_r") - p("N_vr") * av - p("N_rr") * ar
    z = np.zeros_like(d11)
    return _matrix([[d11, z, z], [z, d22, d23], [z, d32, d33]])


def _matvec(a, x):
    return np.einsum("...ij,...j->...i", a, x)


def acceleration(params, nu, tau, delta=0.0) -> np.ndarray:
    """nu' = M^-1 (tau + delta - C(nu) nu - D(nu) nu), shape like ``nu``."""
    nu = np.asarray(nu, dtype=float)
    rhs = np.asarray(tau, dtype=float) + delta - _matvec(coriolis(params, nu) + damping(params, nu), nu)
    return np.linalg.solve(mass_matrix(params), rhs[..., None])[..., 0]


def dynamics(t, x, tau, params, delta=0.0) -> np.ndarray:
    """x' = f(t, x, tau, params) with x = [eta, nu] of shape ``(6,)`` or ``(n, 6)``.

    ``tau`` and ``delta`` are body-frame generalized forces [N, N, N m] (arrays or callables of
    ``(t, x)``), applied at the body origin.
    """
    x = np.asarray(x, dtype=float)
    tau = tau(t, x) if callable(tau) else tau
    delta = delta(t, x) if callable(delta) else delta
    eta, nu = x[..., :3], x[..., 3:]
    eta_dot = _matvec(rotation(eta[..., 2]), nu)
    return np.concatenate([eta_dot, acceleration(params, nu, tau, delta)], axis=-1)


def kinetic_energy(params, nu) -> np.ndarray:
    """T = 1/2 nu^T M nu [J] (rigid body plus added mass)."""
    nu = np.asarray(nu, dtype=float)
    return 0.5 * np.einsum("...i,...ij,...j->...", nu, mass_matrix(params), nu)


_MIN_MASS = 1e-6     # [kg] MuJoCo refuses bodies lighter than its mjMINVAL; no hull is lighter than a milligram
_MIN_INERTIA = 1e-9  # [kg m^2] the same floor for the yaw inertia about the CG


# Dense near zero (linear damping dominates there) and out to the envelope.
_LEVELS = np.array([0.0, 0.01, 0.03, 0.06, 0.1, 0.15, 0.2, 0.3, 0.4, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0, 4.0, 5.0])


def passivity_grid() -> np.ndarray:
    """The velocities (m, 3) the passivity check tries: on each axis the levels and their negatives
    scaled to PASSIVITY_ENVELOPE (sorted, one zero: what ``np.unique`` of both gives, zero's sign
    included), every combination but nu = 0; hull_check's blame of a term uses the same grid."""
    axis = np.concatenate([-_LEVELS[:0:-1], _LEVELS])
    grid = [axis * lim / _LEVELS[-1] for lim in PASSIVITY_ENVELOPE]
    nu = np.stack(np.meshgrid(*grid, indexing="ij"), axis=-1).reshape(-1, 3)
    return nu[np.linalg.norm(nu, axis=-1) > 0]


def validate(params: HullParams) -> None:
    """Refuse a hull without a physical rigid body, whose M is not SPD, or whose damping is not
    passive in the envelope."""
    if not params.m >= _MIN_MASS:
        raise ParameterError(f"hull parameter m = {params.m!r}: expected a mass >= {_MIN_MASS:g} kg")
    mass = mass_matrix(params)
    if not np.allclose(mass, mass.T, rtol=0, atol=1e-12):
        raise ParameterError(
            f"mass matrix not symmetric: m23 = m x_g - Y_rdot = {mass[1, 2]:.6g} but "
            f"m32 = m x_g - N_vdot = {mass[2, 1]:.6g}; expected Y_rdot == N_vdot")
    eig = np.linalg.eigvalsh(mass)
    if eig.min() <= 0:
        raise ParameterError(
            f"mass matrix not positive definite (eigenvalues {np.round(eig, 4).tolist()}): with "
            f"x_g = {params.x_g} m, m23^2 = {mass[1, 2] ** 2:.4g} > m22 m33 = {mass[1, 1] * mass[2, 2]:.4g}; "
            f"expected a CG offset near 0.046 m (Table 3's 0.460 m is a misprint)")
    if not params.I_z - params.m * params.x_g ** 2 >= _MIN_INERTIA:
        raise ParameterError(f"hull parameter I_z = {params.I_z!r}: expected a yaw inertia about the origin above "
                             f"m x_g^2 = {params.m * params.x_g ** 2:.6g} kg m^2 (the inertia about the CG must be "
                             f">= {_MIN_INERTIA:g} kg m^2)")
    nu = passivity_grid()
    power = np.einsum("ni,nij,nj->n", nu, damping(params, nu), nu)
    if power.min() <= 0:
        worst = nu[np.argmin(power)]
        raise ParameterError(
            f"damping not passive: nu^T D(nu) nu = {power.min():.4g} <= 0 at nu = {worst.tolist()}; "
            f"expected dissipation for all |u|,|v| <= {PASSIVITY_ENVELOPE[0]} m/s, |r| <= {PASSIVITY_ENVELOPE[2]} rad/s")
