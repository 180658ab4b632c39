"""A 6-DOF hull from Fossen-style matrices (``dynamics = "fossen_6dof"`` in a ``vessel.toml``),
mapped onto :class:`usv_mj.otter_model.OtterModel` so the Otter's compiled kernel runs it.

Pure numpy, never imports MuJoCo. Frames are Fossen's (NED, BODY = FRD about the CO). The model is
the Otter's (``usv_mj/otter_model.py``) with its matrices given rather than derived:

    M nu_r' + C_RB(nu) nu_r + C_A(nu_r) nu_r + D nu_r + d_N(r_r) + G eta = tau + tau_cf + g_0(eta)

- rigid body: mass ``m``, CG ``r_g`` (FRD), inertia about the CG ``I_g`` (3x3) or
  ``m diag(radii_of_gyration)^2``; M_RB = H(r_g)^T diag(m I, I_g) H(r_g) (Fossen 2021, eq. 3.44);
- ``M_A``: the diagonal of the added mass, [-X_udot, -Y_vdot, -Z_wdot, -K_pdot, -M_qdot, -N_rdot]
  (>= 0), C_A = m2c(M_A, nu_r) (eq. 6.43);
- ``D``: the diagonal linear damping, [-X_u, -Y_v, -Z_w, -K_p, -M_q, -N_r] (>= 0: dissipative by
  construction), and d_N = -N_rr_factor N_r |r| r;
- restoring ``G`` (6x6, symmetric positive semi-definite) or, from the waterplane (Fossen 2021,
  Ch. 4), G = H(LCF)^T diag(0, 0, rho g A_wp, rho g nabla GM_T, rho g nabla GM_L, 0) H(LCF) with
  nabla = m / rho;
- optional: the cross-flow drag (2-D coefficient ``Cd_2D``, draft ``draft``, strips over the
  length) and a payload weight ``m_p`` at ``r_p`` (Fossen's g_0, as otter.py; the payload's
  mass is part of ``m``);
- ``[propellers]``: two propellers at BODY y = ``y`` (port first, FRD: port is y < 0),
  T = k_pos |n| n ahead, k_neg |n| n astern, shaft speed n' = (n_cmd - n) / T_n, n in [n_min, n_max].

Written from the Otter's derived matrices, this reproduces the bundled Otter bit for bit
(tests/test_toml_hull.py).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from usv_mj import otter_model as om
from usv_mj.specs import SpecError, field, spec

__all__ = ["Fossen6Hull", "TwinPropellers", "ModelParams", "build"]

_Row3 = tuple[float, float, float]
_Row6 = tuple[float, float, float, float, float, float]


@spec
class Fossen6Hull:
    """``[hull]`` of a ``fossen_6dof`` vessel (see the module doc; SI units, FRD)."""

    m: float = field(unit="kg", gt=0, doc="rigid-body mass (payload included)")
    r_g: _Row3 = field(unit="m", doc="CG from the CO, BODY FRD")
    radii_of_gyration: _Row3 | None = field(None, unit="m", gt=0, doc="r_44, r_55, r_66 about the CG; or I_g")
    I_g: tuple[_Row3, _Row3, _Row3] | None = field(None, unit="kg m^2", doc="inertia about the CG (3x3)")
    M_A: _Row6 = field(unit="kg, kg m^2", ge=0, doc="added mass diagonal -X_udot, -Y_vdot, -Z_wdot, -K_pdot, -M_qdot, -N_rdot")
    D: _Row6 = field(unit="kg/s, kg m^2/s", ge=0, doc="linear damping diagonal -X_u, -Y_v, -Z_w, -K_p, -M_q, -N_r")
    N_rr_factor: float = field(0.0, unit="s/rad", ge=0, doc="nonlinear yaw damping d_N = -factor N_r |r| r")
    G: tuple[_Row6, _Row6, _Row6, _Row6, _Row6, _Row6] | None = field(None, doc="restoring matrix about the CO; or A_wp, GM_T, GM_L")
    A_wp: float | None = field(None, unit="m^2", gt=0, doc="waterplane area")
    GM_T: float | None = field(None, unit="m", gt=0, doc="transverse metacentric height")
    GM_L: float | None = field(None, unit="m", gt=0, doc="longitudinal metacentric height")
    LCF: float = field(0.0, unit="m", doc="centre of flotation ahead of the CO")
    Cd_2D: float = field(0.0, unit="-", ge=0, doc="cross-flow drag coefficient; 0: no cross-flow drag")
    draft: float | None = field(None, unit="m", gt=0, doc="draft of the cross-flow strips; none: nabla / (L B)")
    n_strips: int = field(20, ge=1, le=1000, doc="cross-flow strips (n + 1 points)")
    m_p: float = field(0.0, unit="kg", ge=0, doc="payload weight m_p g applied at r_p (Fossen's g_0)")
    r_p: _Row3 = field((0.0, 0.0, 0.0), unit="m", doc="payload position, BODY FRD")
    rho: float = field(1025.0, unit="kg/m^3", gt=0, doc="water density")
    rho_crossflow: float | None = field(None, unit="kg/m^3", gt=0, doc="density of the cross-flow drag; none: rho")
    g: float = field(9.81, unit="m/s^2", gt=0)
    source: str = ""

    def check(self) -> None:
        if (self.radii_of_gyration is None) == (self.I_g is None):
            raise SpecError.missing("radii_of_gyration", "give either radii_of_gyration or I_g (not both)")
        waterplane = [self.A_wp, self.GM_T, self.GM_L]
        if self.G is None and None in waterplane:
            name = ("A_wp", "GM_T", "GM_L")[waterplane.index(None)]
            raise SpecError.missing(name, "missing; give the restoring matrix G, or A_wp, GM_T and GM_L")
        if self.G is not None and any(v is not None for v in waterplane):
            raise SpecError.missing("G", "give either G or A_wp, GM_T and GM_L (not both)")


@spec
class TwinPropellers:
    """``[propellers]`` of a ``fossen_6dof`` vessel: two fixed propellers thrusting along BODY x."""

    x: float = field(unit="m", doc="BODY x of both propellers (drawn only: thrust acts along x)")
    y: tuple[float, float] = field(unit="m", doc="BODY FRD y of the port and the starboard propeller")
    k_pos: float = field(unit="N s^2/rad^2", gt=0, doc="thrust coefficient ahead, one propeller")
    k_neg: float = field(unit="N s^2/rad^2", gt=0, doc="thrust coefficient astern, one propeller")
    T_n: float = field(unit="s", gt=0, doc="shaft time constant")
    n_max: float = field(unit="rad/s", gt=0, doc="top shaft speed ahead")
    n_min: float = field(unit="rad/s", lt=0, doc="top shaft speed astern (negative)")
    source: str = ""

    def check(self) -> None:
        if not self.y[0] < 0 < self.y[1]:
            raise SpecError("y", list(self.y), "expected [port y < 0, starboard y > 0] (BODY FRD: y to starboard)")


@dataclass(frozen=True)
class ModelParams:
    """What :class:`usv_mj.otter_model.OtterModel` keeps of its primary data: the fields of
    :class:`usv_mj.otter_model.OtterParams` that the packed array, the coupling and the wave
    loads read (same names, units and meaning)."""

    L: float
    B: float
    r_p: tuple[float, float, float]
    m_p: float
    g: float
    rho: float
    rho_crossflow: float
    n_strips: int
    k_pos: float
    k_neg: float
    N_rr_factor: float
    T_n: float
    source: str = ""


def _inertia(h: Fossen6Hull) -> np.ndarray:
    if h.I_g is not None:
        I_g = np.array(h.I_g, dtype=float)
        if not np.array_equal(I_g, I_g.T):
            raise SpecError("I_g", [list(r) for r in h.I_g], "expected a symmetric matrix")
    else:
        I_g = h.m * np.diag(np.square(h.radii_of_gyration))
    e = np.linalg.eigvalsh(I_g)
    if e.min() <= 0 or e[0] + e[1] < e[2]:  # a rigid body's principal inertias (MuJoCo checks the same)
        key = "I_g" if h.I_g is not None else "radii_of_gyration"
        raise SpecError(key, np.round(e, 6).tolist(), "principal inertias: expected positive, a + b >= c")
    return I_g


def _restoring(h: Fossen6Hull, nabla: float) -> np.ndarray:
    if h.G is not None:
        G = np.array(h.G, dtype=float)
        if not np.array_equal(G, G.T) or np.linalg.eigvalsh(G).min() < -1e-9 * max(1.0, np.abs(G).max()):
            raise SpecError.missing("G", f"expected a symmetric positive semi-definite matrix (eigenvalues "
                                    f"{np.round(np.linalg.eigvals(G).real, 4).tolist()})")
        return G
    w = h.rho * h.g
    G_cf = np.diag([0.0, 0.0, w * h.A_wp, w * nabla * h.GM_T, w * nabla * h.GM_L, 0.0])
    H = om.hmtrx(np.array([h.LCF, 0.0, 0.0]))
    return H.T @ G_cf @ H


def build(h: Fossen6Hull, p: TwinPropellers, length: float, beam: float) -> om.OtterModel:
    """The :class:`usv_mj.otter_model.OtterModel` of ``h`` and ``p`` (``length``, ``beam``: [geometry])."""
    r_g = np.array(h.r_g, dtype=float)
    I_g = _inertia(h)
    M_cg = np.zeros((6, 6))
    M_cg[0:3, 0:3], M_cg[3:6, 3:6] = h.m * np.eye(3), I_g
    H = om.hmtrx(r_g)
    M_RB = H.T @ M_cg @ H
    M_A = np.diag(np.array(h.M_A, dtype=float))
    nabla = h.m / h.rho
    G = _restoring(h, nabla)
    w = h.rho * h.g * nabla
    draft = nabla / (length * beam) if h.draft is None else h.draft
    params = ModelParams(L=length, B=beam, r_p=h.r_p, m_p=h.m_p, g=h.g, rho=h.rho,
                         rho_crossflow=h.rho if h.rho_crossflow is None else h.rho_crossflow,
                         n_strips=h.n_strips, k_pos=p.k_pos, k_neg=p.k_neg, N_rr_factor=h.N_rr_factor, T_n=p.T_n,
                         source=h.source)
    return om.OtterModel(params=params, m_total=h.m, r_g=r_g, I_g=I_g, M_RB=M_RB, M_A=M_A, M=M_RB + M_A,
                         D=np.diag(np.array(h.D, dtype=float)), G=G, draft=draft, nabla=nabla,
                         GM_T=G[3, 3] / w, GM_L=G[4, 4] / w, Cd_2D=h.Cd_2D, n_max=p.n_max, n_min=p.n_min,
                         l1=p.y[0], l2=p.y[1])
