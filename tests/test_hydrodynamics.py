"""Physics properties of the numpy model (hypothesis over random velocities), and closed forms."""
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from usv_mj import hydrodynamics as hd
from kinds import CS2

PRESETS = [CS2.hull, CS2.hull.replace(m=30.0, I_z=2.4, Y_vv=-20.0)]
speed = st.floats(-2.0, 2.0, allow_nan=False)
rate = st.floats(-2.0, 2.0, allow_nan=False)
nus = st.tuples(speed, speed, rate).map(np.array)


@pytest.mark.parametrize("params", PRESETS, ids=["paper", "heavier"])
def test_mass_matrix_is_symmetric_positive_definite(params):
    mass = hd.mass_matrix(params)
    np.testing.assert_array_equal(mass, mass.T)
    assert np.linalg.eigvalsh(mass).min() > 0
    assert mass[0, 0] == pytest.approx(params.m - params.X_udot)          # m11, Table 1
    assert mass[1, 2] == pytest.approx(params.m * params.x_g - params.Y_rdot)  # m23


@given(nu=nus)
@settings(max_examples=300, deadline=None)
def test_coriolis_is_skew_symmetric_and_does_no_work(nu):
    for params in PRESETS:
        for c in (hd.coriolis(params, nu), hd.coriolis_rigid_body(params, nu), hd.coriolis_added_mass(params, nu)):
            np.testing.assert_allclose(c, -c.T, atol=1e-12)
            assert abs(nu @ c @ nu) < 1e-10


@given(nu=nus)
@settings(max_examples=300, deadline=None)
def test_damping_is_passive(nu):
    if np.linalg.norm(nu) < 1e-9:
        return
    for params in PRESETS:
        assert nu @ hd.damping(params, nu) @ nu > 0


@given(nu=nus)
@settings(max_examples=100, deadline=None)
def test_table1_coriolis_entries(nu):
    p = PRESETS[0]
    m = hd.mass_matrix(p)
    c = hd.coriolis(p, nu)
    u, v, r = nu
    assert c[0, 2] == pytest.approx(-m[1, 1] * v - m[1, 2] * r, abs=1e-12)
    assert c[1, 2] == pytest.approx(m[0, 0] * u, abs=1e-12)


def test_fleet_arrays_match_single_hulls():
    fleet = hd.FleetParams(tuple(PRESETS))
    nu = np.array([[0.3, -0.1, 0.2], [-0.5, 0.4, -0.3]])
    tau = np.array([[1.0, 0.2, 0.1], [0.0, -1.0, 0.5]])
    got = hd.acceleration(fleet, nu, tau)
    for i, p in enumerate(PRESETS):
        np.testing.assert_allclose(got[i], hd.acceleration(p, nu[i], tau[i]), rtol=1e-14)


def test_kinetic_energy_decays_monotonically_without_input():
    p = PRESETS[0]
    sol = solve_ivp(lambda t, x: hd.dynamics(t, x, np.zeros(3), p), (0, 60), [0, 0, 0, 1.0, -0.4, 0.6],
                    method="DOP853", rtol=1e-10, atol=1e-12, dense_output=True)
    energy = hd.kinetic_energy(p, sol.sol(np.linspace(0, 60, 600))[3:].T)
    assert np.all(np.diff(energy) < 0)


def test_steady_surge_speed_is_the_root_of_the_damping_polynomial():
    p = PRESETS[0]
    thrust = 2.0
    # X = (-X_u - X_|u|u u - X_uuu u^2) u at steady state, u > 0.
    u_ss = brentq(lambda u: (-p.X_u - p.X_uu * u - p.X_uuu * u * u) * u - thrust, 0.0, 5.0)
    sol = solve_ivp(lambda t, x: hd.dynamics(t, x, np.array([thrust, 0, 0]), p), (0, 200), np.zeros(6),
                    method="DOP853", rtol=1e-10, atol=1e-12)
    assert sol.y[3, -1] == pytest.approx(u_ss, rel=1e-8)
    assert sol.y[4, -1] == pytest.approx(0.0, abs=1e-12)


def test_table3_misprinted_cg_offset_is_refused_with_the_reason():
    with pytest.raises(hd.ParameterError, match=r"x_g = 0.46 m.*not positive definite|not positive definite.*x_g = 0.46"):
        PRESETS[0].replace(x_g=0.46)


def test_non_passive_damping_is_refused():
    with pytest.raises(hd.ParameterError, match="damping not passive"):
        PRESETS[0].replace(X_u=0.5, X_uu=0.0, X_uuu=0.0)


def test_asymmetric_added_mass_is_refused():
    with pytest.raises(hd.ParameterError, match="Y_rdot == N_vdot"):
        PRESETS[0].replace(Y_rdot=-0.5)


def test_unknown_and_non_numeric_parameters_are_refused():
    with pytest.raises(hd.ParameterError, match="unknown hull parameter 'X_vv'"):
        PRESETS[0].replace(X_vv=1.0)
    with pytest.raises(hd.ParameterError, match="m = 'heavy'"):
        PRESETS[0].replace(m="heavy")


def test_published_skjetne2004_set_is_refused_as_not_passive():
    """A finding, not a tuning: the full identified set dissipates negative power at low speed."""
    # Skjetne, Smogeli & Fossen 2004, Tables 1, 2 and 4 (the full identified set of CyberShip II).
    skjetne2004 = dict(m=23.800, I_z=1.760, x_g=0.046, X_udot=-2.0, Y_vdot=-10.0, Y_rdot=0.0, N_vdot=0.0, N_rdot=-1.0,
                       X_u=-0.72253, X_uu=-1.32742, X_uuu=-5.86643, Y_v=-0.88965, Y_vv=-36.47287, Y_rv=-0.805,
                       Y_r=-7.250, Y_vr=-0.845, Y_rr=-3.450, N_v=0.03130, N_vv=3.95645, N_rv=0.130, N_r=-1.900,
                       N_vr=0.080, N_rr=-0.750)
    with pytest.raises(hd.ParameterError, match="damping not passive"):
        hd.HullParams(**skjetne2004)
    nu = np.array([0.0, -0.125, 0.25])
    fields = {f: getattr(CS2.hull, f) for f in hd.PARAM_NAMES}
    fields.update(Y_v=-0.88965, Y_vv=-36.47287, Y_r=-7.250, N_v=0.03130, N_vv=3.95645)
    # the raw matrices, bypassing validation:
    power = nu @ hd.damping(_Raw(**fields), nu) @ nu
    assert power < 0


class _Raw:
    def __init__(self, **fields):
        self.__dict__.update(fields)
