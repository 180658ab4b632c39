"""An independent implementation of the Otter (Fossen's matrix form), for tests only.

Provenance: written from Fossen's PythonVehicleSimulator ``vehicles/otter.py`` (``__init__`` and
``dynamics``) and ``lib/gnc.py`` (``Smtrx``, ``Hmtrx``, ``m2c``, ``Hoerner``, ``crossFlowDrag``,
``Rzyx``, ``Tzyx``), in their matrix form: 6x6 matrices built as in the source, products with
``@``, the strip loop as written there, Euler-angle kinematics J(eta). It shares no code with
``usv_mj.otter_model`` (which writes every product out as scalar cross products for numba), and its
numbers are typed in here, not read from ``models/otter/vessel.toml``. Integrated with scipy's
DOP853 (rtol = atol = 1e-12) piecewise over constant-input segments.
"""
import math

import numpy as np
from scipy.integrate import solve_ivp

RTOL = ATOL = 1e-12
G_ACC, RHO = 9.81, 1025.0


def S(a):
    return np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]], float)


def H(r):
    out = np.identity(6)
    out[0:3, 3:6] = S(r).T
    return out


def m2c(M, nu):
    M = 0.5 * (M + M.T)
    a = M[0:3, 0:3] @ nu[0:3] + M[0:3, 3:6] @ nu[3:6]
    b = M[3:6, 0:3] @ nu[0:3] + M[3:6, 3:6] @ nu[3:6]
    C = np.zeros((6, 6))
    C[0:3, 3:6] = -S(a)
    C[3:6, 0:3] = -S(a)
    C[3:6, 3:6] = -S(b)
    return C


def Rzyx(phi, theta, psi):
    Rz = np.array([[math.cos(psi), -math.sin(psi), 0], [math.sin(psi), math.cos(psi), 0], [0, 0, 1]])
    Ry = np.array([[math.cos(theta), 0, math.sin(theta)], [0, 1, 0], [-math.sin(theta), 0, math.cos(theta)]])
    Rx = np.array([[1, 0, 0], [0, math.cos(phi), -math.sin(phi)], [0, math.sin(phi), math.cos(phi)]])
    return Rz @ Ry @ Rx


def Tzyx(phi, theta):
    return np.array([[1, math.sin(phi) * math.tan(theta), math.cos(phi) * math.tan(theta)],
                     [0, math.cos(phi), -math.sin(phi)],
                     [0, math.sin(phi) / math.cos(theta), math.cos(phi) / math.cos(theta)]])


def hoerner(B, T):
    x = [0.0109, 0.1766, 0.3530, 0.4519, 0.4728, 0.4929, 0.4933, 0.5585, 0.6464, 0.8336,
         0.9880, 1.3081, 1.6392, 1.8600, 2.3129, 2.6000, 3.0088, 3.4508, 3.7379, 4.0031]
    y = [1.9661, 1.9657, 1.8976, 1.7872, 1.5837, 1.2786, 1.2108, 1.0836, 0.9986, 0.8796,
         0.8284, 0.7599, 0.6914, 0.6571, 0.6307, 0.5962, 0.5868, 0.5859, 0.5599, 0.5593]
    return np.interp(B / (2 * T), x, y)


def cross_flow(L, B, T, nu_r):
    dx, Cd, Yh, Nh, xL = L / 20, hoerner(B, T), 0.0, 0.0, -L / 2
    for _ in range(21):
        Ucf = abs(nu_r[1] + xL * nu_r[5]) * (nu_r[1] + xL * nu_r[5])
        Yh -= 0.5 * 1026 * T * Cd * Ucf * dx
        Nh -= 0.5 * 1026 * T * Cd * xL * Ucf * dx
        xL += dx
    return np.array([0, Yh, 0, 0, 0, Nh])


class Otter:
    """The matrices of otter.__init__, with the numbers of otter.py typed in."""

    def __init__(self, m_p=25.0, zeta=(0.3, 0.2, 0.4)):
        L, B, m = 2.0, 1.08, 55.0
        self.L, self.mp = L, m_p
        self.rp = np.array([0.05, 0, -0.35])
        rg = (m * np.array([0.2, 0, -0.2]) + m_p * self.rp) / (m + m_p)
        self.m_total, self.rg = m + m_p, rg
        Ig_CG = m * np.diag([(0.4 * B) ** 2, (0.25 * L) ** 2, (0.25 * L) ** 2])
        self.Ig = Ig_CG - m * S(rg) @ S(rg) - m_p * S(self.rp) @ S(self.rp)
        MRB_CG = np.zeros((6, 6))
        MRB_CG[0:3, 0:3] = self.m_total * np.identity(3)
        MRB_CG[3:6, 3:6] = self.Ig
        self.MRB = H(rg).T @ MRB_CG @ H(rg)
        self.MA = -np.diag([-0.1 * m, -1.5 * m, -1.0 * m, -0.2 * self.Ig[0, 0], -0.8 * self.Ig[1, 1], -1.7 * self.Ig[2, 2]])
        self.M = self.MRB + self.MA
        self.Minv = np.linalg.inv(self.M)
        B_pont, y_pont, Cw, Cb = 0.25, 0.395, 0.75, 0.4
        nabla = self.m_total / RHO
        self.T = nabla / (2 * Cb * B_pont * L)
        self.B_pont = B_pont
        Aw = Cw * L * B_pont
        I_T = 2 * (1 / 12) * L * B_pont ** 3 * (6 * Cw ** 3 / ((1 + Cw) * (1 + 2 * Cw))) + 2 * Aw * y_pont ** 2
        I_L = 0.8 * 2 * (1 / 12) * B_pont * L ** 3
        KB = (1 / 3) * (5 * self.T / 2 - 0.5 * nabla / (L * B_pont))
        KG = self.T - rg[2]
        GM_T, GM_L = KB + I_T / nabla - KG, KB + I_L / nabla - KG
        G_CF = np.diag([0, 0, RHO * G_ACC * 2 * Aw, RHO * G_ACC * nabla * GM_T, RHO * G_ACC * nabla * GM_L, 0])
        self.G = H(np.array([-0.2, 0, 0])).T @ G_CF @ H(np.array([-0.2, 0, 0]))
        w = np.sqrt(np.diag(G_CF)[2:5] / np.diag(self.M)[2:5])
        self.D = -np.diag([-24.4 * G_ACC / (6 * 0.5144), -self.M[1, 1] / 1.0, -2 * zeta[0] * w[0] * self.M[2, 2],
                           -2 * zeta[1] * w[1] * self.M[3, 3], -2 * zeta[2] * w[2] * self.M[4, 4], -self.M[5, 5] / 1.0])
        self.l1, self.l2 = -y_pont, y_pont
        self.k_pos, self.k_neg = 0.02216 / 2, 0.01289 / 2
        self.n_max = math.sqrt((0.5 * 24.4 * G_ACC) / self.k_pos)
        self.n_min = -math.sqrt((0.5 * 13.6 * G_ACC) / self.k_neg)

    def nu_dot(self, eta, nu, n, V_c=0.0, beta_c=0.0):
        u_c, v_c = V_c * math.cos(beta_c - eta[5]), V_c * math.sin(beta_c - eta[5])
        nu_r = nu - np.array([u_c, v_c, 0, 0, 0, 0])
        CRB_CG = np.zeros((6, 6))
        CRB_CG[0:3, 0:3] = self.m_total * S(nu[3:6])
        CRB_CG[3:6, 3:6] = -S(self.Ig @ nu[3:6])
        C = H(self.rg).T @ CRB_CG @ H(self.rg) + m2c(self.MA, nu_r)
        f = np.array([0, 0, self.mp * G_ACC]) @ Rzyx(eta[3], eta[4], eta[5])  # R^T f
        g_0 = np.concatenate([f, S(self.rp) @ f])
        n = np.clip(n, self.n_min, self.n_max)
        thrust = np.where(n > 0, self.k_pos, self.k_neg) * n * np.abs(n)
        tau = np.array([thrust[0] + thrust[1], 0, 0, 0, 0, -self.l1 * thrust[0] - self.l2 * thrust[1]])
        tau_damp = -self.D @ nu_r
        tau_damp[5] -= 10 * self.D[5, 5] * abs(nu_r[5]) * nu_r[5]
        total = tau + tau_damp + cross_flow(self.L, self.B_pont, self.T, nu_r) - C @ nu_r - self.G @ eta + g_0
        return np.array([nu[5] * v_c, -nu[5] * u_c, 0, 0, 0, 0]) + self.Minv @ total

    def f(self, t, x, n_cmd, current=(0.0, 0.0)):
        eta, nu, n = x[0:6], x[6:12], x[12:14]
        J = np.zeros((6, 6))
        J[0:3, 0:3], J[3:6, 3:6] = Rzyx(*eta[3:6]), Tzyx(eta[3], eta[4])
        n_cmd = np.clip(n_cmd, self.n_min, self.n_max)
        return np.concatenate([J @ nu, self.nu_dot(eta, nu, n, *current), (n_cmd - n) / 0.1])


def trajectory(f, x0, segments, samples_per_segment=1):
    """x at the end of each (duration, n_cmd) segment, DOP853 at RTOL/ATOL, piecewise."""
    x, t, out = np.asarray(x0, float), 0.0, []
    for duration, n_cmd in segments:
        n_cmd = np.asarray(n_cmd, float)
        sol = solve_ivp(lambda s, y: f(s, y, n_cmd), (t, t + duration), x, method="DOP853", rtol=RTOL, atol=ATOL)
        x, t = sol.y[:, -1], t + duration
        out.append(x)
    return np.array(out)


# 80 s: straight running, a turn to starboard, a turn to port, slowing down (rad/s, within n_max)
SCHEDULE = [(20.0, (80.0, 80.0)), (20.0, (95.0, 40.0)), (20.0, (40.0, 95.0)), (20.0, (60.0, 50.0))]
