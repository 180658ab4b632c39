"""``[hull]`` of a planar vessel, parsed (:func:`parse_hull`), and which key makes it unphysical
(:func:`check`): the checks of :func:`usv_mj.hydrodynamics.validate`, each refusal naming the
parameter to change.

    M = M_RB + M_A = [[m - X_udot, 0, 0], [0, m - Y_vdot, m x_g - Y_rdot], [0, m x_g - N_vdot, I_z - N_rdot]]
    D(0) = -[[X_u, 0, 0], [0, Y_v, Y_r], [0, N_v, N_r]]        (Fossen 2021, eqs. 6.7, 6.60; Table 1)

M must be symmetric (Y_rdot = N_vdot) and positive definite, the yaw inertia about the CG
I_z - m x_g^2 positive, the linear damping dissipative (D(0) + D(0)^T positive definite) and the
whole damping passive, nu^T D(nu) nu > 0 over :data:`usv_mj.hydrodynamics.PASSIVITY_ENVELOPE`.
A refusal is one line ``hull.<key> = <value>: <what fails>; expected ...``: the key is the one
entry of the failing condition that is most to blame (the diagonal entry of a non-positive pivot,
else the larger of the two coupling terms; for nonlinear passivity the term that removes most
power at the worst speed).
"""
from __future__ import annotations

import math

import numpy as np

from usv_mj import hydrodynamics as hd
from usv_mj.specs import SpecError, join

__all__ = ["parse_hull", "check", "NONLINEAR"]

_MIN_INERTIA = 1e-9  # [kg m^2] hydrodynamics.validate's floor on the yaw inertia about the CG


def _fail(where: str, key: str, values: dict, message: str) -> SpecError:
    return SpecError(join(where, key), values[key], message)


def _mass(v: dict) -> np.ndarray:
    return np.array([[v["m"] - v["X_udot"], 0.0, 0.0],
                     [0.0, v["m"] - v["Y_vdot"], v["m"] * v["x_g"] - v["Y_rdot"]],
                     [0.0, v["m"] * v["x_g"] - v["N_vdot"], v["I_z"] - v["N_rdot"]]])


def check(values: dict[str, float], where: str = "hull") -> None:
    """Raise :class:`SpecError` at ``where.<key>`` for the first failing condition (module doc)."""
    v = values
    if not v["m"] >= hd._MIN_MASS:
        raise _fail(where, "m", v, f"expected a mass >= {hd._MIN_MASS:g} kg")
    if abs(v["Y_rdot"] - v["N_vdot"]) > 1e-12:  # hydrodynamics.validate's tolerance
        key, other = ("Y_rdot", "N_vdot") if abs(v["Y_rdot"]) > abs(v["N_vdot"]) else ("N_vdot", "Y_rdot")
        raise _fail(where, key, v, f"M = M_RB + M_A not symmetric; expected {key} = {other} = {v[other]!r}")
    mass = _mass(v)
    eig = np.linalg.eigvalsh(mass).min()
    if not eig > 0:
        key = _pivot(mass, ("X_udot", "Y_vdot", "N_rdot"),
                     "x_g" if abs(v["m"] * v["x_g"]) >= abs(v["Y_rdot"]) else "Y_rdot")
        raise _fail(where, key, v, f"M = M_RB + M_A not positive definite (eigenvalue {eig:.4g}); expected "
                    "m - X_udot > 0, m - Y_vdot > 0, I_z - N_rdot > 0 and (m x_g - Y_rdot)^2 < (m - Y_vdot)(I_z - N_rdot)")
    if not v["I_z"] - v["m"] * v["x_g"] ** 2 >= _MIN_INERTIA:
        raise _fail(where, "I_z", v, f"expected a yaw inertia about the body origin above m x_g^2 = "
                    f"{v['m'] * v['x_g'] ** 2:.6g} kg m^2 (I_z is about the origin, not the CG)")
    linear = -np.array([[v["X_u"], 0.0, 0.0], [0.0, v["Y_v"], v["Y_r"]], [0.0, v["N_v"], v["N_r"]]])
    sym = 0.5 * (linear + linear.T)
    eig = np.linalg.eigvalsh(sym).min()
    if not eig > 0:
        key = _pivot(sym, ("X_u", "Y_v", "N_r"), "Y_r" if abs(v["Y_r"]) >= abs(v["N_v"]) else "N_v")
        raise _fail(where, key, v, f"linear damping not dissipative ((D + D^T)/2 has eigenvalue {eig:.4g}); expected "
                    "X_u < 0, Y_v < 0, N_r < 0 and (Y_r + N_v)^2 < 4 Y_v N_r")
    _check_passive(v, where)


def _pivot(matrix: np.ndarray, diagonal: tuple[str, str, str], coupling: str) -> str:
    for i, key in enumerate(diagonal):
        if not matrix[i, i] > 0:
            return key
    return coupling


def _check_passive(v: dict, where: str) -> None:
    """nu^T D(nu) nu > 0 on hydrodynamics.validate's grid; blame the nonlinear term that removes most power."""
    nu = hd.passivity_grid()
    u, w, r = nu[:, 0], nu[:, 1], nu[:, 2]
    # power removed by each nonlinear term: -coefficient * (its entry of D's factor) * (its pair of nu)
    terms = {"X_uu": np.abs(u) * u * u, "X_uuu": u ** 4, "Y_vv": np.abs(w) * w * w, "Y_rv": np.abs(r) * w * w,
             "Y_vr": np.abs(w) * w * r, "Y_rr": np.abs(r) * w * r, "N_vv": np.abs(w) * r * w,
             "N_rv": np.abs(r) * r * w, "N_vr": np.abs(w) * r * r, "N_rr": np.abs(r) * r * r}
    linear = -(v["X_u"] * u * u + v["Y_v"] * w * w + (v["Y_r"] + v["N_v"]) * w * r + v["N_r"] * r * r)
    power = linear - sum(v[k] * t for k, t in terms.items())
    worst = int(np.argmin(power))
    if power[worst] > 0:
        return
    key = min(terms, key=lambda k: -v[k] * terms[k][worst])
    raise _fail(where, key, v, f"damping not passive: nu^T D(nu) nu = {power[worst]:.4g} <= 0 at nu = "
                f"{nu[worst].tolist()}; expected dissipation for |u|, |v| <= {hd.PASSIVITY_ENVELOPE[0]:g} m/s, "
                f"|r| <= {hd.PASSIVITY_ENVELOPE[2]:g} rad/s")


# [hull] of a planar_3dof vessel is HullParams in Fossen's notation, name for name: m, I_z (about the
# body origin), x_g, the added mass X_udot, Y_vdot, Y_rdot, N_vdot, N_rdot and the linear damping
# X_u, Y_v, Y_r, N_v, N_r are required; the nonlinear damping terms may be left out (0).
NONLINEAR = ("X_uu", "X_uuu", "Y_vv", "Y_rv", "Y_vr", "Y_rr", "N_vv", "N_rv", "N_vr", "N_rr")


def parse_hull(table: dict, where: str = "hull") -> hd.HullParams:
    """``[hull]`` of a planar_3dof vessel: checked key by key, then by :func:`check`, as HullParams."""
    for key, value in table.items():
        if key == "source":
            if not isinstance(value, str):
                raise SpecError(join(where, key), value, "expected a string")
            continue
        if key not in hd.PARAM_NAMES:
            raise SpecError.missing(join(where, key), f"unknown hull parameter; expected one of {', '.join(hd.PARAM_NAMES)}")
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise SpecError(join(where, key), value, "expected a finite number")
    missing = [k for k in hd.PARAM_NAMES if k not in table and k not in NONLINEAR]
    if missing:
        raise SpecError.missing(join(where, missing[0]), "missing; m, I_z, x_g, the added mass and the linear damping must be given")
    values = {k: float(table.get(k, 0.0)) for k in hd.PARAM_NAMES}
    check(values, where)
    try:
        return hd.HullParams(**values, source=table.get("source", ""))
    except hd.ParameterError as exc:
        raise SpecError.missing(where, str(exc)) from None
