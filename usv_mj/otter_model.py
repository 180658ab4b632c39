"""The Otter USV in 6 DOF (Fossen 2021; Fossen's PythonVehicleSimulator ``vehicles/otter.py``).

Pure numpy, never imports MuJoCo. Frames are Fossen's: ``eta = [x, y, z, phi, theta, psi]`` in
NED (z down), ZYX Euler angles; ``nu = [u, v, w, p, q, r]`` in the body frame FRD, about the
coordinate origin CO (midships, waterline). The model, as in ``otter.dynamics``:

    M nu_r' + C_RB(nu) nu_r + C_A(nu_r) nu_r + D nu_r + d_N(r_r) + G eta = tau + tau_cf + g_0(eta)
    nu' = nu_c' + nu_r',   nu_r = nu - nu_c,   nu_c = [V_c cos(beta_c - psi), V_c sin(beta_c - psi), 0, ...]
    nu_c' = [r v_c, -r u_c, 0, 0, 0, 0]

with M = M_RB + M_A about the CO (Fossen 2021, eq. 3.44 with H(r_g), M_A diagonal "best
practice" fractions), C_RB from the CG form moved to the CO with H(r_g) (Ch. 6), C_A = m2c(M_A,
nu_r) (eq. 6.43), D = -diag(X_u, Y_v, Z_w, K_p, M_q, N_r) and the nonlinear yaw term
d_N = -10 N_r |r_r| r_r, tau_cf the cross-flow drag of a strip integral with Hoerner's 2-D
coefficient (Ch. 6.7), G = H(LCF)^T diag(0, 0, G33, G44, G55, 0) H(LCF) of the two pontoons
(Ch. 4), g_0 the payload's weight in BODY (R^T [0, 0, m_p g] at r_p), and two propellers
T_i = k |n_i| n_i (k_pos forward, k_neg astern) at y = -+y_pont with first-order shaft
dynamics n_i' = (n_cmd_i - n_i) / T_n and the thrust computed from sat(n_i, n_min, n_max).

:func:`acceleration` and :func:`rigid_body_wrench` work on the packed array of
:meth:`OtterModel.packed` with scalar code only, so the engine compiles the same functions with
numba (``usv_mj/coupling6.py``); :func:`dynamics` is ``f(t, x, u, model)`` for scipy.
"""
from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np

from usv_mj.specs import SpecError, field, spec

__all__ = ["OtterParams", "OtterModel", "build", "hoerner", "acceleration", "rigid_body_wrench",
           "dynamics", "rzyx", "tzyx", "P"]

# Hoerner's 2-D cross-flow drag coefficient against B / (2 T), digitised (Fossen's gnc.Hoerner).
_HOERNER_X = np.array([0.0109, 0.1766, 0.3530, 0.4519, 0.4728, 0.4929, 0.4933, 0.5585, 0.6464, 0.8336,
                       0.9880, 1.3081, 1.6392, 1.8600, 2.3129, 2.6000, 3.0088, 3.4508, 3.7379, 4.0031])
_HOERNER_CD = np.array([1.9661, 1.9657, 1.8976, 1.7872, 1.5837, 1.2786, 1.2108, 1.0836, 0.9986, 0.8796,
                        0.8284, 0.7599, 0.6914, 0.6571, 0.6307, 0.5962, 0.5868, 0.5859, 0.5599, 0.5593])


@spec
class OtterParams:
    """The Otter's primary data (``vessel.toml`` [hull]); every derived quantity is :func:`build`'s."""

    L: float = field(unit="m", gt=0, doc="length")
    B: float = field(unit="m", gt=0, doc="beam")
    m: float = field(unit="kg", gt=0, doc="hull mass")
    m_p: float = field(unit="kg", ge=0, doc="payload mass")
    r_p: tuple[float, float, float] = field(unit="m", doc="payload position in BODY (FRD) from the CO")
    r_g_hull: tuple[float, float, float] = field(unit="m", doc="CG of the hull alone in BODY (FRD)")
    R44: float = field(unit="-", gt=0, doc="roll radius of gyration / B")
    R55: float = field(unit="-", gt=0, doc="pitch radius of gyration / L")
    R66: float = field(unit="-", gt=0, doc="yaw radius of gyration / L")
    added_mass: tuple[float, float, float, float, float, float] = field(
        unit="-", ge=0, doc="-X_udot/m, -Y_vdot/m, -Z_wdot/m, -K_pdot/I_x, -M_qdot/I_y, -N_rdot/I_z")
    B_pont: float = field(unit="m", gt=0, doc="beam of one pontoon")
    y_pont: float = field(unit="m", gt=0, doc="centreline to a pontoon's waterline centroid")
    Cw_pont: float = field(unit="-", gt=0, le=1, doc="waterplane area coefficient of a pontoon")
    Cb_pont: float = field(unit="-", gt=0, le=1, doc="block coefficient of a pontoon")
    LCF: float = field(unit="m", doc="longitudinal centre of flotation from the CO")
    I_L_factor: float = field(unit="-", gt=0, doc="longitudinal waterplane inertia / that of two rectangles")
    U_max: float = field(unit="m/s", gt=0, doc="top speed; X_u = -F_max / U_max")
    F_max: float = field(unit="N", gt=0, doc="bollard pull of both propellers forward")
    F_min: float = field(unit="N", gt=0, doc="bollard pull of both propellers astern")
    T_sway: float = field(unit="s", gt=0, doc="sway time constant; Y_v = -M_22 / T_sway")
    T_yaw: float = field(unit="s", gt=0, doc="yaw time constant; N_r = -M_66 / T_yaw")
    zeta: tuple[float, float, float] = field(unit="-", ge=0, doc="relative damping in heave, roll, pitch")
    N_rr_factor: float = field(unit="s/rad", ge=0, doc="nonlinear yaw damping d_N = -factor N_r |r| r")
    k_pos: float = field(unit="N s^2/rad^2", gt=0, doc="thrust coefficient of one propeller forward")
    k_neg: float = field(unit="N s^2/rad^2", gt=0, doc="thrust coefficient of one propeller astern")
    T_n: float = field(unit="s", gt=0, doc="propeller shaft time constant")
    n_strips: int = field(unit="-", gt=0, doc="strips of the cross-flow integral (n + 1 points)")
    rho: float = field(unit="kg/m^3", gt=0, doc="water density (mass, hydrostatics)")
    rho_crossflow: float = field(unit="kg/m^3", gt=0, doc="water density of the cross-flow drag")
    g: float = field(unit="m/s^2", gt=0, doc="acceleration of gravity")
    source: str = ""


def smtrx(a) -> np.ndarray:
    """S(a) with S(a) b = a x b (Fossen 2021, eq. 2.10)."""
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def hmtrx(r) -> np.ndarray:
    """H(r) = [[I, S(r)^T], [0, I]]: moves a model from the point r to the CO (Fossen 2021, eq. 3.42)."""
    H = np.eye(6)
    H[0:3, 3:6] = smtrx(r).T
    return H


def hoerner(B: float, T: float) -> float:
    """Hoerner's 2-D cross-flow drag coefficient at B / (2 T) (linear interpolation of the table)."""
    return float(np.interp(B / (2.0 * T), _HOERNER_X, _HOERNER_CD))


class P(enum.IntEnum):
    """Offsets into the packed parameter array (:meth:`OtterModel.packed`); an IntEnum so numba reads it."""

    M_RB, MINV, G, IG, RG, RP, MA, D = 0, 36, 72, 108, 117, 120, 123, 129
    M_TOT, MP, GRAV, L, T, CD, RHO_CF, NSTRIP, KPOS, KNEG, NMAX, NMIN, L1, L2, NRR, TN = range(135, 151)
    WIDTH = 151


@dataclass(frozen=True)
class OtterModel:
    """The Otter's matrices and constants (SI), derived from :class:`OtterParams` by :func:`build`."""

    params: OtterParams
    m_total: float
    r_g: np.ndarray      # (3,) CG of hull + payload, FRD [m]
    I_g: np.ndarray      # (3, 3) inertia dyadic as Fossen forms it [kg m^2]
    M_RB: np.ndarray     # (6, 6) about the CO
    M_A: np.ndarray      # (6, 6) diagonal
    M: np.ndarray
    D: np.ndarray        # (6, 6) diagonal, positive
    G: np.ndarray        # (6, 6) about the CO
    draft: float         # T [m]
    nabla: float         # displaced volume [m^3]
    GM_T: float
    GM_L: float
    Cd_2D: float
    n_max: float         # rad/s
    n_min: float         # rad/s (negative)
    l1: float            # lever arm of the left (port) propeller, y [m]
    l2: float

    def packed(self) -> np.ndarray:
        """Every number :func:`acceleration` reads, in one float64 array of width ``P.WIDTH``."""
        p, out = self.params, np.zeros(P.WIDTH)
        out[P.M_RB:P.M_RB + 36] = self.M_RB.ravel()
        out[P.MINV:P.MINV + 36] = np.linalg.inv(self.M).ravel()
        out[P.G:P.G + 36] = self.G.ravel()
        out[P.IG:P.IG + 9] = self.I_g.ravel()
        out[P.RG:P.RG + 3], out[P.RP:P.RP + 3] = self.r_g, p.r_p
        out[P.MA:P.MA + 6], out[P.D:P.D + 6] = np.diag(self.M_A), np.diag(self.D)
        out[P.M_TOT:P.WIDTH] = (self.m_total, p.m_p, p.g, p.L, self.draft, self.Cd_2D, p.rho_crossflow,
                                p.n_strips, p.k_pos, p.k_neg, self.n_max, self.n_min, self.l1, self.l2,
                                p.N_rr_factor, p.T_n)
        return out


def _mass(p: OtterParams):
    m_total = p.m + p.m_p
    r_p = np.array(p.r_p)
    r_g = (p.m * np.array(p.r_g_hull) + p.m_p * r_p) / m_total
    I_cg = p.m * np.diag([(p.R44 * p.B) ** 2, (p.R55 * p.L) ** 2, (p.R66 * p.L) ** 2])
    S_g, S_p = smtrx(r_g), smtrx(r_p)
    I_g = I_cg - p.m * S_g @ S_g - p.m_p * S_p @ S_p
    M_cg = np.zeros((6, 6))
    M_cg[0:3, 0:3], M_cg[3:6, 3:6] = m_total * np.eye(3), I_g
    H = hmtrx(r_g)
    M_RB = H.T @ M_cg @ H
    k = p.added_mass
    M_A = np.diag([k[0] * p.m, k[1] * p.m, k[2] * p.m, k[3] * I_g[0, 0], k[4] * I_g[1, 1], k[5] * I_g[2, 2]])
    return m_total, r_g, I_g, M_RB, M_A


def _restoring(p: OtterParams, m_total: float, r_g: np.ndarray):
    """Pontoon hydrostatics (Fossen 2021, Ch. 4 and otter.py): G about the CO, diag G at the CF, draft, GM_T, GM_L."""
    nabla = m_total / p.rho
    T = nabla / (2.0 * p.Cb_pont * p.B_pont * p.L)
    Aw = p.Cw_pont * p.L * p.B_pont
    c = p.Cw_pont
    I_T = 2.0 / 12.0 * p.L * p.B_pont ** 3 * (6.0 * c ** 3 / ((1.0 + c) * (1.0 + 2.0 * c))) + 2.0 * Aw * p.y_pont ** 2
    I_L = p.I_L_factor * 2.0 / 12.0 * p.B_pont * p.L ** 3
    KB = (5.0 * T / 2.0 - 0.5 * nabla / (p.L * p.B_pont)) / 3.0
    KG = T - r_g[2]
    GM_T, GM_L = KB + I_T / nabla - KG, KB + I_L / nabla - KG
    w = p.rho * p.g
    G_cf = np.diag([0.0, 0.0, w * 2.0 * Aw, w * nabla * GM_T, w * nabla * GM_L, 0.0])
    H = hmtrx(np.array([p.LCF, 0.0, 0.0]))
    return H.T @ G_cf @ H, np.diag(G_cf), T, nabla, GM_T, GM_L


def build(p: OtterParams) -> OtterModel:
    """Every matrix of the model from the primary data (as ``otter.__init__``)."""
    m_total, r_g, I_g, M_RB, M_A = _mass(p)
    M = M_RB + M_A
    if not np.allclose(M, M.T, rtol=0, atol=1e-9) or np.linalg.eigvalsh(0.5 * (M + M.T)).min() <= 0:
        raise SpecError.missing("hull", f"M = M_RB + M_A is not symmetric positive definite (eigenvalues {np.linalg.eigvals(M)})")
    e = np.linalg.eigvalsh(I_g)
    if e.min() <= 0 or e[0] + e[1] < e[2]:  # a rigid body's principal inertias (MuJoCo checks the same)
        raise SpecError.missing("hull", f"I_g has principal inertias {e} kg m^2: expected positive, a + b >= c")
    G, G_cf, T, nabla, GM_T, GM_L = _restoring(p, m_total, r_g)
    if GM_T <= 0 or GM_L <= 0:
        raise SpecError.missing("hull", f"unstable hydrostatics: GM_T = {GM_T:.4g} m, GM_L = {GM_L:.4g} m (expected > 0)")
    w = np.sqrt(G_cf[2:5] / np.diag(M)[2:5])  # natural frequencies of otter.py: stiffness at the CF
    d = np.array([p.F_max / p.U_max, M[1, 1] / p.T_sway,
                  2 * p.zeta[0] * w[0] * M[2, 2], 2 * p.zeta[1] * w[1] * M[3, 3],
                  2 * p.zeta[2] * w[2] * M[4, 4], M[5, 5] / p.T_yaw])
    n_max = math.sqrt(0.5 * p.F_max / p.k_pos)
    n_min = -math.sqrt(0.5 * p.F_min / p.k_neg)
    return OtterModel(params=p, m_total=m_total, r_g=r_g, I_g=I_g, M_RB=M_RB, M_A=M_A, M=M, D=np.diag(d), G=G,
                      draft=T, nabla=nabla, GM_T=GM_T, GM_L=GM_L, Cd_2D=hoerner(p.B_pont, T),
                      n_max=n_max, n_min=n_min, l1=-p.y_pont, l2=p.y_pont)


def rzyx(phi, theta, psi) -> np.ndarray:
    """R(Theta) BODY -> NED, ZYX convention (Fossen 2021, eq. 2.18)."""
    cf, sf, ct, st, cp, sp = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta), math.cos(psi), math.sin(psi)
    return np.array([[cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * cf * st],
                     [sp * ct, cp * cf + sf * st * sp, -cp * sf + st * sp * cf],
                     [-st, ct * sf, ct * cf]])


def tzyx(phi, theta) -> np.ndarray:
    """T(Theta): Euler-angle rates from body rates (Fossen 2021, eq. 2.41)."""
    cf, sf, ct, st = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta)
    return np.array([[1.0, sf * st / ct, cf * st / ct], [0.0, cf, -sf], [0.0, sf / ct, cf / ct]])


def _cross(a0, a1, a2, b0, b1, b2):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


def _coriolis_rb(w, x, pk, out):
    """out = C_RB(w) x: Fossen's H(r_g)^T [[m S(w), 0], [0, -S(I_g w)]] H(r_g) x, written out.

    H x = [x1 + x2 x r_g, x2];  C_CG y = [m w x y1, -(I_g w) x y2];  H^T z = [z1, r_g x z1 + z2]."""
    g0, g1, g2 = pk[P.RG], pk[P.RG + 1], pk[P.RG + 2]
    c0, c1, c2 = _cross(x[3], x[4], x[5], g0, g1, g2)
    m = pk[P.M_TOT]
    f0, f1, f2 = _cross(w[0], w[1], w[2], x[0] + c0, x[1] + c1, x[2] + c2)
    f0, f1, f2 = m * f0, m * f1, m * f2
    i = P.IG
    h0 = pk[i] * w[0] + pk[i + 1] * w[1] + pk[i + 2] * w[2]
    h1 = pk[i + 3] * w[0] + pk[i + 4] * w[1] + pk[i + 5] * w[2]
    h2 = pk[i + 6] * w[0] + pk[i + 7] * w[1] + pk[i + 8] * w[2]
    t0, t1, t2 = _cross(h0, h1, h2, x[3], x[4], x[5])
    k0, k1, k2 = _cross(g0, g1, g2, f0, f1, f2)
    out[0], out[1], out[2] = f0, f1, f2
    out[3], out[4], out[5] = k0 - t0, k1 - t1, k2 - t2


def _coriolis_added(x, pk, out):
    """out += -C_A(x) x with C_A = m2c(M_A, x) = [[0, -S(a)], [-S(a), -S(b)]], a = M_A11 x1, b = M_A22 x2."""
    a0, a1, a2 = pk[P.MA] * x[0], pk[P.MA + 1] * x[1], pk[P.MA + 2] * x[2]
    b0, b1, b2 = pk[P.MA + 3] * x[3], pk[P.MA + 4] * x[4], pk[P.MA + 5] * x[5]
    s0, s1, s2 = _cross(a0, a1, a2, x[3], x[4], x[5])
    out[0] += s0
    out[1] += s1
    out[2] += s2
    s0, s1, s2 = _cross(a0, a1, a2, x[0], x[1], x[2])
    u0, u1, u2 = _cross(b0, b1, b2, x[3], x[4], x[5])
    out[3] += s0 + u0
    out[4] += s1 + u1
    out[5] += s2 + u2


def _cross_flow(v_r, r_r, pk):
    """(Y, N) of the cross-flow drag: n + 1 strips of width L / n from -L/2 (Fossen's crossFlowDrag)."""
    n = int(pk[P.NSTRIP])
    dx = pk[P.L] / n
    k = 0.5 * pk[P.RHO_CF] * pk[P.T] * pk[P.CD] * dx
    Y = N = 0.0
    for i in range(n + 1):
        x = -0.5 * pk[P.L] + i * dx
        vx = v_r + x * r_r
        f = k * abs(vx) * vx
        Y -= f
        N -= x * f
    return Y, N


def _thrust(n, pk):
    n = min(max(n, pk[P.NMIN]), pk[P.NMAX])
    return (pk[P.KPOS] if n > 0 else pk[P.KNEG]) * n * abs(n)


def acceleration(eta, nu, n, current, pk, out, work):
    """nu' (FRD, 6) of the Otter at NED pose ``eta`` (6), velocity ``nu`` (6), shaft speeds ``n`` (2)
    [rad/s] in a current ``current`` = [V_c, beta_c] (m/s, rad from north); ``work``: 12 floats."""
    psi, r = eta[5], nu[5]
    u_c, v_c = current[0] * math.cos(current[1] - psi), current[0] * math.sin(current[1] - psi)
    x = work[0:6]
    for i in range(6):
        x[i] = nu[i]
    x[0] -= u_c
    x[1] -= v_c
    f = work[6:12]
    _coriolis_rb(nu[3:6], x, pk, f)
    for i in range(6):
        f[i] = -f[i] - pk[P.D + i] * x[i]
    _coriolis_added(x, pk, f)
    f[5] -= pk[P.NRR] * pk[P.D + 5] * abs(x[5]) * x[5]
    Y, N = _cross_flow(x[1], x[5], pk)
    T1, T2 = _thrust(n[0], pk), _thrust(n[1], pk)
    f[0] += T1 + T2
    f[1] += Y
    f[5] += N - pk[P.L1] * T1 - pk[P.L2] * T2
    # payload weight in BODY, R^T [0, 0, m_p g] = m_p g [-sin(theta), cos(theta) sin(phi), cos(theta) cos(phi)]
    w = pk[P.MP] * pk[P.GRAV]
    st, ct, sf, cf = math.sin(eta[4]), math.cos(eta[4]), math.sin(eta[3]), math.cos(eta[3])
    w0, w1, w2 = -w * st, w * ct * sf, w * ct * cf
    m0, m1, m2 = _cross(pk[P.RP], pk[P.RP + 1], pk[P.RP + 2], w0, w1, w2)
    f[0] += w0
    f[1] += w1
    f[2] += w2
    f[3] += m0
    f[4] += m1
    f[5] += m2
    for i in range(6):
        g = 0.0
        for j in range(6):
            g += pk[P.G + 6 * i + j] * eta[j]
        f[i] -= g
    for i in range(6):
        a = 0.0
        for j in range(6):
            a += pk[P.MINV + 6 * i + j] * f[j]
        out[i] = a
    out[0] += r * v_c
    out[1] -= r * u_c


def rigid_body_wrench(nu, nu_dot, pk, out, work):
    """out = M_RB nu' + C_RB(nu) nu: the body wrench (FRD, about the CO) that makes a rigid body of
    mass m_total, CG r_g and inertia I_g accelerate by nu' (Newton-Euler); ``work``: 6 floats."""
    _coriolis_rb(nu[3:6], nu, pk, work)
    for i in range(6):
        a = work[i]
        for j in range(6):
            a += pk[P.M_RB + 6 * i + j] * nu_dot[j]
        out[i] = a


def dynamics(t, x, n_cmd, model: OtterModel, current=(0.0, 0.0)) -> np.ndarray:
    """x' for x = [eta (6, NED), nu (6, FRD), n (2)]: f(t, x, u, params) with u = n_cmd [rad/s]."""
    pk = model.packed() if isinstance(model, OtterModel) else model
    eta, nu, n = x[0:6], x[6:12], x[12:14]
    out = np.empty(14)
    out[0:3] = rzyx(eta[3], eta[4], eta[5]) @ nu[0:3]
    out[3:6] = tzyx(eta[3], eta[4]) @ nu[3:6]
    acceleration(eta, nu, n, np.asarray(current, float), pk, out[6:12], np.empty(12))
    n_cmd = np.clip(np.asarray(n_cmd, float), pk[P.NMIN], pk[P.NMAX])  # the MJCF ctrlrange
    out[12:14] = (n_cmd - n) / pk[P.TN]
    return out
