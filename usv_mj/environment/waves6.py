"""First-order wave loads on a 6-DOF hull: Froude-Krylov pressure over its waterplane, strip-wise.

The sea is the one :class:`usv_mj.environment.waves.Waves` samples and renders: components
(omega_j, theta_j, phi_j, a_j) in the project's world frame (z up, theta from x towards y, the
frame of ``Waves.elevation``), deep water k = omega^2 / g. The undisturbed linear pressure below
the mean free surface, at depth d >= 0 and world point r, is

    p = rho g a_j e^{-k_j d} cos(chi_j),   chi_j = omega_j t - k_j (x cos theta_j + y sin theta_j) + phi_j.

A 6-DOF hull (:class:`StripHull`) is a set of strip series (the Otter: its two pontoons at
y = -+y_pont), each strip a wall-sided rectangular box of length dx, beam b_e and draught T,
centred at (x_e, y_e) in BODY (FRD) about the CO (midships, on the waterline). Each strip's
wetted surface (bottom and sides; the waterplane lid is dry) is integrated exactly, by the
divergence theorem, for the pressure above: with beta_j = theta_j^NED - psi the component's
direction in BODY (theta^NED = -theta, since y_NED = -y_world), k_x = k cos(beta), k_y = k sin(beta),

    Z = sum_e int_e e^{i chi} dA = sum_e e^{i chi_e} A_e s_x s_ye,   s_x = sinc(k_x dx/2), s_ye = sinc(k_y b_e/2)
    X = sum_e int_e x e^{i chi} dA = sum_e e^{i chi_e} b_e s_ye (x_e dx s_x - 2i (dx/2)^2 j(k_x dx/2))
    Y = sum_e int_e y e^{i chi} dA = sum_e e^{i chi_e} dx s_x (y_e b_e s_ye - 2i (b_e/2)^2 j(k_y b_e/2))

(chi_e the phase at the strip's centre, j(u) = (sin u - u cos u)/u^2), and, with E_0 = e^{-kT},
E_1 = 1 - e^{-kT}, E_2 = (1 - e^{-kT} (1 + kT)) / k (the depth moment of the side pressure),
each component adds rho g a_j times

    X_w = -E_1 cos(beta) Im Z            K_w = -E_0 Re Y + E_2 sin(beta) Im Z
    Y_w = -E_1 sin(beta) Im Z            M_w =  E_0 Re X - E_2 cos(beta) Im Z
    Z_w = -E_0 Re Z                      N_w =  E_1 (cos(beta) Im Y - sin(beta) Im X)

to the wrench [X, Y, Z, K, M, N] in BODY (FRD) about the CO [N, N, N, N m, N m, N m]. The
pressure decays as e^{-kT} at the keel of the box (exact for a wall-sided box; no Smith correction:
the box's draught T is the one that keeps the hull's displacement over its strip waterplane).

Assumptions (linear theory): the pressure is evaluated on the hull at its mean draught and level
attitude, at its current horizontal position and heading (encounter through position: forward
speed enters only through x, y); no diffraction or radiation (the hull's added mass and damping
are its own model's), no mean drift. Per strip the integral is exact, so a uniform rectangular
pontoon gives the rectangle's closed form with any number of strips; the strips carry a beam
that may vary along the length.
"""
from __future__ import annotations

import enum
import math

import numpy as np

from usv_mj.specs import SpecError, field, spec

__all__ = ["StripHull", "Waves6", "force6", "wrench_kernel", "compiled_kernel", "C", "E"]

G = 9.81  # [m/s^2], the sea's (usv_mj.environment.wave_spectrum.G)


@spec
class StripHull:
    """A 6-DOF hull's waterplane for wave loads: parallel strip series (pontoons) along x, FRD."""

    y: tuple[float, ...] = field(unit="m", min_len=1, max_len=16, doc="BODY (FRD) y of each strip series' centreline")
    x_aft: float = field(unit="m", doc="aft end of every strip series, BODY (FRD) x from the CO")
    x_fore: float = field(unit="m", doc="fore end of every strip series")
    beams: tuple[float, ...] = field(unit="m", gt=0, min_len=1, max_len=1000,
                                     doc="beam of each strip, aft to fore (one value: every strip)")
    n_strips: int = field(unit="-", ge=1, le=1000, doc="strips per series (equal lengths)")
    T: float = field(unit="m", gt=0, doc="draught of the wall-sided strip boxes (pressure depth)")
    rho: float = field(1025.0, unit="kg/m^3", gt=0, doc="water density")
    g: float = field(G, unit="m/s^2", gt=0, doc="gravity")
    source: str = field("", doc="where the numbers come from")

    def check(self) -> None:
        if not self.x_fore > self.x_aft:
            raise SpecError("x_fore", self.x_fore, f"expected > x_aft = {self.x_aft}")
        if len(self.beams) not in (1, self.n_strips):
            raise SpecError("beams", self.beams, f"expected 1 or n_strips = {self.n_strips} values")

    @property
    def dx(self) -> float:
        return (self.x_fore - self.x_aft) / self.n_strips

    def strips(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(x_e, y_e, b_e), each (E,): every strip's centre [m] and beam [m], series after series."""
        xs = self.x_aft + (np.arange(self.n_strips) + 0.5) * self.dx
        b = np.broadcast_to(np.asarray(self.beams, dtype=float), xs.shape)
        ny = len(self.y)
        return np.tile(xs, ny), np.repeat(np.asarray(self.y, dtype=float), xs.size), np.tile(b, ny)

    def elements(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(x_c, y_c, half-length, beam), each (R,): every run of consecutive strips of one beam merged
        into one rectangle (the integral over the union is the same; the Otter's pontoons: R = 2)."""
        b = np.broadcast_to(np.asarray(self.beams, dtype=float), (self.n_strips,))
        starts = np.r_[0, np.flatnonzero(np.diff(b) != 0) + 1]
        ends = np.r_[starts[1:], self.n_strips]
        x0, x1 = self.x_aft + starts * self.dx, self.x_aft + ends * self.dx
        ny = len(self.y)
        return (np.tile(0.5 * (x0 + x1), ny), np.repeat(np.asarray(self.y, dtype=float), starts.size),
                np.tile(0.5 * (x1 - x0), ny), np.tile(b[starts], ny))

    def box(self, box_type):
        """The ``box_type`` (``waves.BoxHull``) around these strips: their length, overall beam, draught and
        water, no diffraction factors and no planar loads of its own (``Waves.force`` gives zeros for it:
        its wrench is :func:`force6`'s); lets one ``Waves`` sample a sea for planar and 6-DOF hulls alike."""
        b = np.broadcast_to(np.asarray(self.beams, dtype=float), (self.n_strips,)).max()
        return box_type(L=self.x_fore - self.x_aft, B=float(max(self.y) - min(self.y) + b), T=self.T, rho=self.rho,
                        g=self.g, planar_loads=False, source=f"box around the strips of {self.source or 'a 6-DOF hull'}")

    def packed(self) -> np.ndarray:
        """The merged rectangles of :meth:`elements` as one (E.ROWS, R) array for the kernel."""
        return np.ascontiguousarray(np.stack(self.elements()))

    @property
    def waterplane_area(self) -> float:
        return float(self.strips()[2].sum() * self.dx)


def _sinc_j(u):
    """sin(u)/u and j(u) = (sin u - u cos u)/u^2, with their series for |u| < 1e-2."""
    sin, cos = np.sin(u), np.cos(u)
    small = np.abs(u) < 1e-2
    us = np.where(small, 1.0, u)
    u2 = u * u
    sinc = np.where(small, 1.0 - u2 * (1.0 / 6.0 - u2 / 120.0), sin / us)
    j = np.where(small, u * (1.0 / 3.0 - u2 * (1.0 / 30.0 - u2 / 840.0)), (sin - us * cos) / (us * us))
    return sinc, j


def _depth_factors(k, T):
    """E_0 = e^{-kT}, E_1 = 1 - e^{-kT}, E_2 = (1 - e^{-kT}(1 + kT)) / k (series for kT < 1e-4)."""
    kT = k * T
    E0 = np.exp(-kT)
    E1 = -np.expm1(-kT)
    small = kT < 1e-4
    ks = np.where(small, 1.0, k)
    E2 = np.where(small, T * kT * (0.5 - kT / 3.0), (E1 - E0 * kT) / ks)
    return E0, E1, E2


def force6(components, hull: StripHull, t: float, eta6, nu6=None) -> np.ndarray:
    """The first-order wave wrench (n, 6) in BODY (FRD) about the CO on ``hull`` at NED poses
    ``eta6`` (n, 6) = [x, y, z, phi, theta, psi]; ``components``: (omega, theta, phase, amplitude),
    each (K,) [rad/s, rad (world, from x towards y), rad, m]. ``nu6`` is not used (linear loads)."""
    omega, theta, phase, amp = (np.asarray(c, dtype=float) for c in components)
    eta6 = np.atleast_2d(np.asarray(eta6, dtype=float))
    out = np.zeros((eta6.shape[0], 6))
    if omega.size == 0:
        return out
    k = omega * omega / hull.g
    # world position (x, y_world = -y_NED), world heading -psi; the component in BODY: beta = -theta - psi
    chi0 = omega * t - np.multiply.outer(eta6[:, 0], k * np.cos(theta)) \
        + np.multiply.outer(eta6[:, 1], k * np.sin(theta)) + phase                     # (n, K)
    beta = -theta[None, :] - eta6[:, 5:6]
    cb, sb = np.cos(beta), np.sin(beta)
    kx, ky = k * cb, k * sb                                                             # (n, K)
    xe, ye, be = hull.strips()
    h = 0.5 * hull.dx
    sx, jx = _sinc_j(kx * h)                                                            # (n, K)
    sy, jy = _sinc_j(ky[:, None, :] * (0.5 * be)[None, :, None])                        # (n, E, K)
    e = np.exp(1j * (chi0[:, None, :] - kx[:, None, :] * xe[None, :, None] - ky[:, None, :] * ye[None, :, None]))
    bsy = be[None, :, None] * sy
    area = (2.0 * h) * sx[:, None, :] * bsy                                             # A_e s_x s_ye
    Z = np.einsum("nek,nek->nk", e, area)
    X = np.einsum("nek,nek->nk", e, xe[None, :, None] * area - 2j * h * h * jx[:, None, :] * bsy)
    Y = np.einsum("nek,nek->nk", e, ye[None, :, None] * area
                  - 2j * (2.0 * h) * sx[:, None, :] * (0.25 * be * be)[None, :, None] * jy)
    E0, E1, E2 = _depth_factors(k, hull.T)
    c = hull.rho * hull.g * amp
    iz = Z.imag
    out[:, 0] = (-(E1 * c) * cb * iz).sum(axis=1)
    out[:, 1] = (-(E1 * c) * sb * iz).sum(axis=1)
    out[:, 2] = (-(E0 * c) * Z.real).sum(axis=1)
    out[:, 3] = (c * (-E0 * Y.real + E2 * sb * iz)).sum(axis=1)
    out[:, 4] = (c * (E0 * X.real - E2 * cb * iz)).sum(axis=1)
    out[:, 5] = ((E1 * c) * (cb * Y.imag - sb * X.imag)).sum(axis=1)
    return out


def _sinc_j1(u):
    """Scalar sin(u)/u and j(u) (as :func:`_sinc_j`)."""
    if abs(u) < 1e-2:
        u2 = u * u
        return 1.0 - u2 * (1.0 / 6.0 - u2 / 120.0), u * (1.0 / 3.0 - u2 * (1.0 / 30.0 - u2 / 840.0))
    s = math.sin(u)
    return s / u, (s - u * math.cos(u)) / (u * u)


class C(enum.IntEnum):
    """Rows of the packed components (:meth:`Waves6.packed`): per component j."""

    OMEGA, K, COS_THETA, SIN_THETA, PHASE, RHO_G_A, E0, E1, E2 = range(9)
    ROWS = 9


class E(enum.IntEnum):
    """Rows of the packed elements (:meth:`StripHull.packed`): per merged strip rectangle."""

    X, Y, HALF_LENGTH, BEAM = range(4)
    ROWS = 4


def wrench_kernel(t, x, y, psi, comp, elem, out):
    """The wrench of :func:`force6` for one pose (NED x, y, psi) in scalar loops (numba compiles this
    same function: :class:`Waves6`). ``comp`` (C.ROWS, K) the packed components, ``elem`` (E.ROWS, R)
    the packed rectangles of :meth:`StripHull.packed`; ``out`` (6,) is overwritten."""
    cp, sp = math.cos(psi), math.sin(psi)
    for i in range(6):
        out[i] = 0.0
    for j in range(comp.shape[1]):
        ct, st, k = comp[C.COS_THETA, j], comp[C.SIN_THETA, j], comp[C.K, j]
        cb, sb = ct * cp - st * sp, -(st * cp + ct * sp)     # beta = -theta - psi
        kx, ky = k * cb, k * sb
        chi0 = comp[C.OMEGA, j] * t - k * (x * ct - y * st) + comp[C.PHASE, j]
        zr = zi = xr = xi = yr = yi = 0.0
        for e in range(elem.shape[1]):
            xe, ye, h, b = elem[E.X, e], elem[E.Y, e], elem[E.HALF_LENGTH, e], elem[E.BEAM, e]
            sx, jx = _sinc_j1(kx * h)
            sy, jy = _sinc_j1(ky * 0.5 * b)
            chi = chi0 - kx * xe - ky * ye
            ce, se = math.cos(chi), math.sin(chi)
            area = 2.0 * h * b * sx * sy
            qx = 2.0 * h * h * jx * b * sy          # X += e^{i chi_e} (x_e area - i qx)
            qy = 2.0 * h * sx * 0.5 * b * b * jy    # Y += e^{i chi_e} (y_e area - i qy)
            zr += ce * area
            zi += se * area
            xr += ce * xe * area + se * qx
            xi += se * xe * area - ce * qx
            yr += ce * ye * area + se * qy
            yi += se * ye * area - ce * qy
        c, e0, e1, e2 = comp[C.RHO_G_A, j], comp[C.E0, j], comp[C.E1, j], comp[C.E2, j]
        out[0] -= e1 * c * cb * zi
        out[1] -= e1 * c * sb * zi
        out[2] -= e0 * c * zr
        out[3] += c * (-e0 * yr + e2 * sb * zi)
        out[4] += c * (e0 * xr - e2 * cb * zi)
        out[5] += e1 * c * (cb * yi - sb * xi)


_COMPILED = []


def compiled_kernel():
    """:func:`wrench_kernel` compiled by numba (on first use)."""
    if not _COMPILED:
        import numba
        scope = dict(globals())
        scope["_sinc_j1"] = numba.njit(cache=False)(_sinc_j1)
        kernel = type(wrench_kernel)(wrench_kernel.__code__, scope, "wrench_kernel")
        _COMPILED.append(numba.njit(cache=False)(kernel))
    return _COMPILED[0]


class Waves6:
    """A sea (``usv_mj.environment.waves.Waves``: its components, shared with the planar hulls and
    the rendered surface) acting on n 6-DOF hulls: :meth:`force6` gives their (n, 6) wrenches.

    ``hull``: one :class:`StripHull` for every vessel, or a sequence (one per row of ``eta6``).
    """

    effect = "force"

    def __init__(self, waves, hull):
        self.waves = waves
        self.hulls = (hull,) if isinstance(hull, StripHull) else tuple(hull)
        if not self.hulls or not all(isinstance(h, StripHull) for h in self.hulls):
            raise TypeError(f"expected a StripHull or a sequence of them, got {hull!r}")
        self._key, self._packed, self._kernel = None, None, compiled_kernel()
        self.elements = [h.packed() for h in self.hulls]

    def components(self):
        w = self.waves
        return w.omega, w.theta, w.phase, w.amplitude

    def packed(self) -> list[np.ndarray]:
        """Per hull, the sea's components packed for the kernel (rows :class:`C`), rebuilt when the
        sea's arrays change (``Waves.reset`` / ``set_components``)."""
        comps = self.components()
        key = tuple(id(c) for c in comps)
        if key != self._key:
            omega, theta, phase, amp = (np.asarray(c, dtype=float) for c in comps)
            rows = []
            for h in self.hulls:
                k = omega * omega / h.g
                rows.append(np.ascontiguousarray(np.stack([omega, k, np.cos(theta), np.sin(theta), phase,
                                                           h.rho * h.g * amp, *_depth_factors(k, h.T)])))
            self._key, self._packed = key, rows
        return self._packed

    def force6(self, t: float, eta6, nu6=None) -> np.ndarray:
        """(n, 6) FRD wrench about each CO [N, N, N, N m, N m, N m] at NED poses ``eta6`` (n, 6)
        (the compiled :func:`wrench_kernel`; :func:`force6` is its numpy twin)."""
        eta6 = np.atleast_2d(np.asarray(eta6, dtype=float))
        n = eta6.shape[0]
        if len(self.hulls) not in (1, n):
            raise ValueError(f"waves6: {len(self.hulls)} hulls for {n} poses")
        packed, out = self.packed(), np.empty((n, 6))
        for i in range(n):
            h = 0 if len(self.hulls) == 1 else i
            self._kernel(float(t), eta6[i, 0], eta6[i, 1], eta6[i, 5], packed[h], self.elements[h], out[i])
        return out

    def elevation(self, t, xy):
        """The sea's elevation (``Waves.elevation``: world frame, z up)."""
        return self.waves.elevation(t, xy)
