"""The Otter USV in 6 DOF: Fossen's model, its structure, its hydrostatics and the exact MuJoCo run.

References: ``otter_reference`` (an independent implementation in Fossen's matrix form, numbers
typed in from otter.py) integrated by scipy's DOP853 at rtol = atol = 1e-12.
"""
import dataclasses
import math

import mujoco
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import fsolve

import otter_reference as ref
from usv_mj import coupling6, otter_model as om, vessels
from usv_mj.specs import SpecError

OTTER = vessels.get("otter").hull
PK = OTTER.packed()
_RNG = np.random.default_rng(20210415)
_SCALE = np.r_[5, 5, 0.1, 0.2, 0.2, 3, 1.5, 0.5, 0.2, 0.3, 0.3, 0.5]

# Measured: derivatives agree to 7e-15 (values up to 1.6e3); 80 s trajectories of two DOP853 runs
# at 1e-12 to 3.0e-9; MuJoCo RK4 at 1 ms to 8.2e-9 m and 7.7e-10 rad (in a current: 6.5e-9 m,
# 4.1e-10 rad; scripts/measure_otter.py).
_ATOL_DERIV = 1e-12
_ATOL_TRAJ = 3e-8
_RTOL_PERIOD = 4e-8   # free decay vs the closed form (measured 4.0e-9; the issue asks 2e-2)
_ATOL_MJ_POS, _ATOL_MJ_ANG = 1e-6, 1e-6   # the bounds (measured 8.2e-9 m, 7.7e-10 rad)


def _random_states(k):
    for _ in range(k):
        x = np.r_[_RNG.normal(size=12) * _SCALE, _RNG.uniform(-90, 100, size=2)]
        yield x


def _operator(apply, *args):
    """The 6x6 matrix of a linear map given as ``apply(x, *args, out)``."""
    out = np.zeros((6, 6))
    for j in range(6):
        e, col = np.eye(6)[j], np.zeros(6)
        apply(e, *args, col)
        out[:, j] = col
    return out


def test_mass_matrix_symmetric_positive_definite_and_as_fossen_forms_it():
    np.testing.assert_allclose(OTTER.M, OTTER.M.T, rtol=0, atol=1e-12)
    assert np.linalg.eigvalsh(OTTER.M).min() > 10.0         # measured 21.4 kg (kg m^2)
    assert OTTER.m_total == 80.0 and OTTER.M[0, 0] == 80.0 + 5.5   # m + m_p + 0.1 m
    np.testing.assert_allclose(OTTER.r_g, [(55 * 0.2 + 25 * 0.05) / 80, 0, (55 * -0.2 + 25 * -0.35) / 80])
    np.testing.assert_array_equal(OTTER.M, ref.Otter().M)
    np.testing.assert_array_equal(OTTER.G, ref.Otter().G)


@pytest.mark.parametrize("trial", range(5))
def test_coriolis_skew_symmetric_and_damping_dissipative(trial):
    x = next(_random_states(1))
    eta, nu = x[0:6], x[6:12]
    c_rb = _operator(lambda e, out: om._coriolis_rb(nu[3:6], e, PK, out))
    np.testing.assert_allclose(c_rb, -c_rb.T, rtol=0, atol=1e-12)
    c_a = np.zeros(6)
    om._coriolis_added(nu, PK, c_a)                          # -C_A(nu) nu
    assert abs(nu @ c_a) < 1e-10 * (1 + np.abs(c_a).max())
    # Power of damping, the nonlinear yaw term and the cross-flow drag: never positive.
    Y, N = om._cross_flow(nu[1], nu[5], PK)
    d_n = PK[om.P.NRR] * PK[om.P.D + 5] * abs(nu[5]) * nu[5]
    power = -nu @ (np.diag(OTTER.D) * nu) - nu[5] * d_n + nu[1] * Y + nu[5] * N
    assert power <= 0.0 and (np.diag(OTTER.D) > 0).all()


def test_model_equals_the_independent_fossen_form():
    other = ref.Otter()
    for x in _random_states(20):
        for current in ((0.0, 0.0), (0.4, 1.0)):
            np.testing.assert_allclose(om.dynamics(0.0, x, (70.0, 20.0), PK, current),
                                       other.f(0.0, x, np.array([70.0, 20.0]), current), rtol=0, atol=_ATOL_DERIV)


def test_80s_schedule_integrates_to_the_reference():
    want = ref.trajectory(ref.Otter().f, np.zeros(14), ref.SCHEDULE)
    got = ref.trajectory(lambda t, x, u: om.dynamics(t, x, u, PK), np.zeros(14), ref.SCHEDULE)
    np.testing.assert_allclose(got, want, rtol=0, atol=_ATOL_TRAJ)


def _mujoco_otter():
    spec = mujoco.MjSpec.from_file(str(vessels.get("otter").scene))
    body = spec.body("vessel")
    coupling6.set_mass_properties(body, OTTER)
    coupling6.set_propellers(spec, "", OTTER)
    body.name = ""                      # prefix "": joint "free", actuators "thruster_port/stbd"
    model = spec.compile()
    return model, mujoco.MjData(model), coupling6.Coupling6(model, [""], [OTTER])


@pytest.mark.parametrize("current", [(0.0, 0.0), (0.5, math.radians(30.0))], ids=["still", "current"])
def test_mujoco_run_matches_the_dop853_reference(current):
    model, data, coupling = _mujoco_otter()
    coupling.current[0] = current          # [V_c, beta_c] in NED, read at every RK4 stage
    assert tuple(model.opt.gravity) == (0.0, 0.0, -9.81)   # cancelled by the coupling, not switched off
    steps, got = 0, []
    eta, nu, R = np.empty(6), np.empty(6), np.empty((3, 3))
    for duration, n_cmd in ref.SCHEDULE:
        data.ctrl[:] = n_cmd
        k = int(round(duration / model.opt.timestep))
        mujoco.mj_step(model, data, nstep=k)
        coupling6.fossen_state(data.qpos.copy(), data.qvel.copy(), R, eta, nu)
        got.append(np.r_[eta, nu, data.act])
    other = ref.Otter()
    got, want = np.array(got), ref.trajectory(lambda t, x, u: other.f(t, x, u, current), np.zeros(14), ref.SCHEDULE)
    want[:, 5] = (want[:, 5] + math.pi) % (2 * math.pi) - math.pi
    assert np.ptp(want[:, 5]) > 2.0 and np.abs(want[:, 3]).max() > 5e-3 and want[0, 2] > 0.03  # turns, rolls, heaves
    np.testing.assert_allclose(got[:, 0:3], want[:, 0:3], rtol=0, atol=_ATOL_MJ_POS)
    np.testing.assert_allclose(got[:, 3:6], want[:, 3:6], rtol=0, atol=_ATOL_MJ_ANG)


def _steady_state(pk):
    """Heave z, roll, pitch, surge u and heave velocity w with nu' = 0 and z' = 0, no input."""
    def residual(y):
        x = np.zeros(14)
        x[2], x[3], x[4], x[6], x[8] = y
        f = om.dynamics(0.0, x, (0.0, 0.0), pk)
        return [f[6], f[8], f[9], f[10], f[2]]
    return fsolve(residual, [0.03, 0.0, -0.02, 0.05, 0.0], xtol=1e-13)


def test_at_rest_the_hull_settles_to_its_payload_trim():
    """No input: the payload (25 kg, 0.05 m ahead) sinks and trims the hull bow down; Fossen's
    linear G leaves its weight's surge component -m_p g sin(theta) unbalanced, so the steady
    state drifts ahead at u = m_p g sin(-theta) / |X_u| (measured 0.083 m/s)."""
    z, phi, theta, u, w = _steady_state(PK)
    sol = solve_ivp(lambda t, x: om.dynamics(t, x, (0.0, 0.0), PK), (0.0, 120.0), np.zeros(14),
                    method="DOP853", rtol=1e-11, atol=1e-12)
    x = sol.y[:, -1]
    np.testing.assert_allclose([x[2], x[3], x[4], x[6], x[8]], [z, phi, theta, u, w], rtol=0, atol=1e-8)
    assert 0.03 < z < 0.05 and -0.03 < theta < -0.02 and abs(phi) < 1e-12   # measured 0.0379 m, -0.0261 rad
    assert u == pytest.approx(25 * 9.81 * math.sin(-theta) / OTTER.D[0, 0], rel=1e-6)
    # Without the payload the hull stays at eta = 0.
    empty = om.build(dataclasses.replace(OTTER.params, m_p=0.0)).packed()
    assert np.abs(om.dynamics(0.0, np.zeros(14), (0.0, 0.0), empty)).max() == 0.0


def _period(pk, index, amplitude, t_end=12.0):
    x0 = np.zeros(14)
    x0[index] = amplitude
    t = np.linspace(0.0, t_end, 120_001)
    y = solve_ivp(lambda s, x: om.dynamics(s, x, (0.0, 0.0), pk), (0.0, t_end), x0, method="DOP853",
                  rtol=1e-12, atol=1e-15, t_eval=t).y[index]
    down = np.flatnonzero((y[:-1] > 0) & (y[1:] <= 0))
    crossings = t[down] - y[down] * (t[down + 1] - t[down]) / (y[down + 1] - y[down])
    return np.diff(crossings[:3]).mean()


@pytest.mark.parametrize("zeta", [(0.0, 0.0, 0.0), (0.3, 0.2, 0.4)], ids=["undamped", "otter_damping"])
@pytest.mark.parametrize("index", [2, 3, 4], ids=["heave", "roll", "pitch"])
def test_natural_periods_of_a_decoupled_hull_are_sqrt_G_over_M(index, zeta):
    """With the CG, payload and centre of flotation at the CO, M and G are diagonal and each of heave,
    roll, pitch is a damped oscillator: T = 2 pi / (sqrt(G_ii / M_ii) sqrt(1 - zeta^2)), measured
    from the nonlinear model's free decay: the issue asks 2 %, measured within 4e-9 (0.01 m / rad)."""
    p = dataclasses.replace(OTTER.params, m_p=0.0, r_g_hull=(0.0, 0.0, 0.0), LCF=0.0, zeta=zeta)
    hull = om.build(p)
    assert np.count_nonzero(hull.M - np.diag(np.diag(hull.M))) == 0
    w_n = math.sqrt(hull.G[index, index] / hull.M[index, index])
    expected = 2 * math.pi / (w_n * math.sqrt(1 - zeta[index - 2] ** 2))
    assert _period(hull.packed(), index, 0.01) == pytest.approx(expected, rel=_RTOL_PERIOD)


def test_bad_otter_vessel_is_refused_naming_the_key(tmp_path):
    folder = tmp_path / "tippy"
    folder.mkdir()
    src = vessels.get("otter").folder
    for name in ("otter.xml", "scene.xml"):
        (folder / name).write_text((src / name).read_text())
    text = (src / "vessel.toml").read_text().replace('name = "otter"', 'name = "tippy"')
    (folder / "vessel.toml").write_text(text.replace("r_g_hull = [0.2, 0.0, -0.2]", "r_g_hull = [0.2, 0.0, -2.0]"))
    with pytest.raises(SpecError, match=r"vessel.toml: hull: unstable hydrostatics: GM_T = -"):
        vessels.load(folder)
    (folder / "vessel.toml").write_text(text.replace("k_pos = 0.01108", "k_pos = -0.01108"))
    with pytest.raises(SpecError, match=r"vessel.toml: hull.k_pos = -0.01108: expected a number > 0"):
        vessels.load(folder)


def test_a_scenario_naming_the_otter_loads_with_its_propellers_and_refuses_analytic_loads_in_one_line(tmp_path):
    from usv_mj import scenario
    path = tmp_path / "otter.toml"
    path.write_text('[simulation]\nduration = 1.0\n\n[[vessels]]\nname = "usv0"\nmodel = "otter"\n')
    assert scenario.load(path).vessels[0].actuators.kind == "propellers"
    path.write_text(path.read_text() + 'disturbance = { kind = "paper_leader" }\n')
    with pytest.raises(scenario.ScenarioError, match=r"vessels\[0\]\.disturbance\.kind = 'paper_leader': expected "
                                                     r"one of none, current, waves, wind on a otter_6dof vessel"):
        scenario.load(path)
