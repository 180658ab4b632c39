"""Drive one Otter (``coupling6.OtterPlant``) in a sea, and the linear response that predicts it.

``run``: every control period (20 ms) the wave wrench ``Waves6.force6`` at the current state is
written to ``Coupling6.external_force`` and held for the period's RK4 steps (as the engine does).
``expected_spectra``: the hull's linear transfer function (Jacobian of ``otter_model.dynamics`` at
the settled state, shafts at rest) times the wave wrench per unit amplitude of ``force6``, the
response spectra S_i(omega_e) = |x_i(omega)|^2 S(omega) |d omega / d omega_e| at encounter
omega_e = omega - k U cos(beta) for a long-crested sea.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.signal import welch

from usv_mj import coupling6, otter_model as om, vessels
from usv_mj.environment.waves import Waves, WaveSpectrum
from usv_mj.environment.waves6 import Waves6, force6

OTTER = vessels.get("otter")
PERIOD = 0.02   # s, control period (the wrench is held over it)
DT = 0.001      # s, RK4


def plant(settle: float = 40.0) -> coupling6.OtterPlant:
    """An Otter at rest, settled for ``settle`` s on flat water (heave, trim, the payload's creep)."""
    p = coupling6.OtterPlant(OTTER, timestep=DT)
    p.step((0.0, 0.0), int(round(settle / DT)))
    return p


def sea(hs: float, tp: float, world_direction: float, n_frequencies: int = 250, seed: int = 4,
        sampling: str = "equal_energy") -> Waves:
    """A long-crested JONSWAP sea (gamma 3.3) running towards ``world_direction`` [rad]."""
    return Waves(spectrum=WaveSpectrum(hs=hs, tp=tp), hull=_box(), direction=world_direction, spreading="none",
                 n_frequencies=n_frequencies, n_directions=1, drift=False, rng=np.random.default_rng(seed),
                 sampling=sampling)


def _box():
    from usv_mj.environment.waves import BoxHull
    h = OTTER.waves
    return BoxHull(L=h.x_fore - h.x_aft, B=1.08, T=h.T, rho=h.rho, g=h.g)


def run(p: coupling6.OtterPlant, waves: Waves | None, seconds: float) -> np.ndarray:
    """eta (N, 6) NED sampled every control period while the sea (or flat water) acts."""
    w6 = Waves6(waves, OTTER.waves) if waves is not None else None
    n, k = int(round(seconds / PERIOD)), int(round(PERIOD / DT))
    out = np.empty((n, 6))
    t0 = p.data.time
    for i in range(n):
        eta, nu = p.state()
        out[i] = eta
        if w6 is not None:
            p.coupling.external_force[0] = w6.force6(p.data.time - t0, eta, nu)[0]
        p.step((0.0, 0.0), k)
    return out


def peak_frequency(omega: np.ndarray, S: np.ndarray) -> np.ndarray:
    """Young's (1995) peak frequency int omega S^4 / int S^4 [rad/s] of each row of S: the spectral
    peak, robust to the scatter of a finite record's PSD (Young, Ocean Eng. 22(7), 669-686)."""
    top = S.max(axis=-1, keepdims=True)
    s4 = (S / np.where(top > 0, top, 1.0)) ** 4
    total = s4.sum(axis=-1)
    return np.where(total > 0, (omega * s4).sum(axis=-1) / np.where(total > 0, total, 1.0), np.nan)


def welch_peaks(eta: np.ndarray, seconds_per_segment: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(omega [rad/s], PSD (3, F) of heave, roll, pitch, each one's peak frequency [rad/s])."""
    f, s = welch(eta[:, [2, 3, 4]] - eta[:, [2, 3, 4]].mean(axis=0), fs=1.0 / PERIOD,
                 nperseg=int(round(seconds_per_segment / PERIOD)), axis=0)
    w = 2.0 * math.pi * f
    return w, s.T, peak_frequency(w, s.T)


def linearised(p_state: np.ndarray):
    """A (12, 12), B (12, 6) of the Otter at the state [eta, nu] (shafts at rest), central differences."""
    model = OTTER.hull
    x0 = np.r_[p_state, 0.0, 0.0]
    A = np.empty((12, 12))
    for j in range(12):
        h = 1e-6 * max(1.0, abs(x0[j]))
        xp, xm = x0.copy(), x0.copy()
        xp[j] += h
        xm[j] -= h
        A[:, j] = (om.dynamics(0, xp, (0.0, 0.0), model)[:12] - om.dynamics(0, xm, (0.0, 0.0), model)[:12]) / (2 * h)
    B = np.zeros((12, 6))
    B[6:] = np.linalg.inv(model.M)
    return A, B


def unit_wrench(omega: np.ndarray, world_direction: float, eta: np.ndarray) -> np.ndarray:
    """Complex wrench (F, 6) per unit amplitude: F(t) = Re(F_hat e^{i chi_0}), chi_0 the phase at the CO."""
    at = lambda phase: np.stack([force6(([w], [world_direction], [phase - 0.0], [1.0]), OTTER.waves, 0.0, eta)[0]
                                 for w in omega])
    shift = np.array([_phase_at(w, world_direction, eta) for w in omega])
    re, im = at(0.0), at(-math.pi / 2)
    return (re + 1j * im) * np.exp(-1j * shift)[:, None]


def _phase_at(w, theta, eta):
    k = w * w / OTTER.waves.g
    return -k * (eta[0] * math.cos(theta) - eta[1] * math.sin(theta))


def expected_spectra(spectrum: WaveSpectrum, world_direction: float, state: np.ndarray, omega: np.ndarray):
    """(omega_e (F,), S (3, F)): heave, roll, pitch response spectra at encounter, long-crested sea."""
    A, B = linearised(state)
    eta, nu = state[:6], state[6:]
    beta = -world_direction - eta[5]
    U = nu[0] * math.cos(beta) + nu[1] * math.sin(beta)   # speed along the wave's direction
    k = omega ** 2 / OTTER.waves.g
    we = omega - k * U
    F = unit_wrench(omega, world_direction, eta)
    S = np.empty((3, omega.size))
    for i, (w, f) in enumerate(zip(we, F)):
        x = np.linalg.solve(1j * w * np.eye(12) - A, B @ f)
        S[:, i] = np.abs(x[[2, 3, 4]]) ** 2
    jac = np.abs(1.0 - 2.0 * omega * U / OTTER.waves.g)
    return we, S * spectrum.density(omega)[None, :] / jac[None, :]


def _line_responses(waves: Waves, state: np.ndarray):
    """(omega_e (K,), x (3, K)): the linear heave, roll, pitch response to each of the sea's components."""
    A, B = linearised(state)
    eta, nu = state[:6], state[6:]
    beta = -waves.theta - eta[5]
    we = waves.omega - waves.k * (nu[0] * np.cos(beta) + nu[1] * np.sin(beta))
    x = np.empty((3, waves.omega.size), dtype=complex)
    for j, (w, th) in enumerate(zip(waves.omega, waves.theta)):
        x[:, j] = np.linalg.solve(1j * we[j] * np.eye(12) - A, B @ unit_wrench(np.array([w]), th, eta)[0])[[2, 3, 4]]
    return we, x


def line_variances(waves: Waves, state: np.ndarray) -> np.ndarray:
    """Heave, roll, pitch variances of the linear response to the sea's own components: sum a^2/2 |x_i|^2."""
    _, x = _line_responses(waves, state)
    return (0.5 * waves.amplitude ** 2 * np.abs(x) ** 2).sum(axis=1)


def linear_record(waves: Waves, state: np.ndarray, times: np.ndarray) -> np.ndarray:
    """(N, 3) heave, roll, pitch about the mean: the linear steady state to the sea's own components
    (phases at the starting pose), an independent prediction of the MuJoCo record."""
    we, x = _line_responses(waves, state)
    eta = state[:6]
    phase0 = waves.phase - waves.k * (eta[0] * np.cos(waves.theta) - eta[1] * np.sin(waves.theta))
    z = np.exp(1j * (np.multiply.outer(times, we) + phase0)) * waves.amplitude
    return (z @ x.T).real


def external_force_error(tau=(20.0, -15.0, 40.0, 25.0, -9.0, 4.0), n_cmd=(70.0, 40.0), seconds: float = 10.0):
    """A constant FRD wrench ``tau`` in ``Coupling6.external_force`` on the Otter under way
    (propellers ``n_cmd``): MuJoCo (RK4, 1 ms) against DOP853 of x' = f(x) + [0; M^-1 tau; 0].
    Returns (max position error [m], max angle error [rad], max |heave, roll, pitch| per axis of
    the reference (3,))."""
    from scipy.integrate import solve_ivp  # noqa: PLC0415
    tau = np.asarray(tau, dtype=float)
    model, minv = OTTER.hull, np.linalg.inv(OTTER.hull.M)

    def f(t, x):
        d = om.dynamics(t, x, n_cmd, model)
        d[6:12] += minv @ tau
        return d

    times = np.arange(0, int(round(seconds / 0.05)) + 1) * 0.05
    ref = solve_ivp(f, (0, times[-1]), np.zeros(14), method="DOP853", t_eval=times, rtol=1e-12, atol=1e-12).y.T
    p = coupling6.OtterPlant(OTTER)
    p.coupling.external_force[0] = tau
    got = []
    for _ in times:
        got.append(p.state()[0])
        p.step(n_cmd, 50)
    err = np.abs(np.array(got) - ref[:, :6])
    return err[:, :3].max(), err[:, 3:].max(), np.abs(ref[:, 2:5]).max(axis=0)
