"""The MuJoCo trajectory is the CyberShip II model's: checked against an independent integration."""
import mujoco
import numpy as np
import pytest

from physics_reference import THRUST_AND_TURN, ZIGZAG, mujoco_fleet, mujoco_trajectory, reference_trajectory
from usv_mj import hydrodynamics as hd
from usv_mj.environment.analytic import HarmonicDisturbance
from kinds import CS2

# RK4 at the default 1 ms step over 60 s: the acceptance bounds.
_ATOL_POS = 1e-3      # m
_ATOL_HEADING = 1e-4  # rad
X0 = np.zeros(6)


@pytest.mark.parametrize("segments", [THRUST_AND_TURN, ZIGZAG], ids=["thrust_and_turn", "zigzag"])
def test_mujoco_matches_independent_integration(segments):
    params = CS2.hull
    ref = reference_trajectory(params, X0, segments)
    got = mujoco_trajectory(*mujoco_fleet([params]), X0, segments)[:, 0]
    assert ref[-1, 2] > 1.0, "the manoeuvre must actually turn"
    np.testing.assert_allclose(got[:, :2], ref[:, :2], rtol=0, atol=_ATOL_POS)
    np.testing.assert_allclose(got[:, 2], ref[:, 2], rtol=0, atol=_ATOL_HEADING)
    # In fact it is far tighter: RK4 at 1 ms is limited by the reference's own tolerance.
    assert np.abs(got[-1, :3] - ref[-1, :3]).max() < 1e-5


def _errors(x0, segments, steps, integrator="RK4"):
    params = CS2.hull
    ref = reference_trajectory(params, x0, segments)[-1]
    return np.array([np.abs(mujoco_trajectory(*mujoco_fleet([params], timestep=dt, integrator=integrator),
                                              x0, segments)[-1, 0, :3] - ref[:3]).max() for dt in steps])


def test_rk4_convergence_is_fourth_order():
    """Halving the step divides the error by ~16: the forces are recomputed at every RK4 stage.

    A surge run keeps u > 0 and v = r = 0, where the model is smooth. (Where v or r crosses zero
    the |v|, |r| damping terms have a kink, and any fixed-step integrator drops to ~1.5th order
    near it: the next test.)
    """
    errors = _errors(np.array([0, 0, 0, 0.5, 0, 0]), [(20.0, [2.0, 0.0, 0.0])], (0.2, 0.1, 0.05))
    orders = np.log2(errors[:-1] / errors[1:])
    assert np.all(orders > 3.8), (errors, orders)


def test_convergence_through_damping_kinks():
    """Thrust-and-turn from rest crosses v = 0 and r = 0: still convergent, errors far below 1 mm."""
    errors = _errors(X0, [(20.0, [2.0, 0.5, 0.3])], (0.2, 0.1, 0.05))
    orders = np.log2(errors[:-1] / errors[1:])
    assert np.all(orders > 1.2) and errors[-1] < 1e-6, (errors, orders)


def test_euler_is_first_order():
    """MuJoCo's semi-implicit Euler with the same exact forces converges at first order."""
    errors = _errors(np.array([0, 0, 0, 0.5, 0, 0]), [(20.0, [2.0, 0.0, 0.0])], (0.004, 0.002), "Euler")
    order = np.log2(errors[0] / errors[1])
    assert 0.8 < order < 1.3, errors


def test_fleet_of_different_hulls_each_follows_its_own_model():
    hulls = [CS2.hull, CS2.hull.replace(Y_vv=-20.0, N_r=-1.0),
             CS2.hull.replace(m=30.0, I_z=2.2, X_udot=-3.0)]
    # 40 m apart, so the hulls never touch (contacts are real MuJoCo contacts).
    x0 = np.zeros((3, 6))
    x0[:, 1] = [0.0, 40.0, 80.0]
    got = mujoco_trajectory(*mujoco_fleet(hulls), x0, ZIGZAG)
    for i, params in enumerate(hulls):
        ref = reference_trajectory(params, x0[i], ZIGZAG)
        np.testing.assert_allclose(got[:, i, :3], ref[:, :3], rtol=0, atol=1e-5)
    assert np.abs(got[-1, 0, :2] - got[-1, 2, :2] + x0[2, :2]).max() > 0.1, "different hulls must differ"


def test_time_varying_disturbance_is_exact_at_every_stage():
    """A harmonic disturbance d(t) evaluated inside the callback keeps RK4's accuracy."""
    params = CS2.hull
    dist = HarmonicDisturbance(offset=[0.05, 0.0, 0.0], ramp=[0.0, 0.002, 0.0],
                               amplitude=[[0.1], [0.05], [0.02]], omega=[[1.3], [0.7], [2.0]],
                               phase=[[0.1], [0.2], [0.3]])
    mass = hd.mass_matrix(params)
    segments = [(30.0, [1.0, 0.0, 0.1])]
    ref = reference_trajectory(params, X0, segments, delta=lambda t, x: dist.force(t, x[2], mass))[-1]
    model, data, coupling = mujoco_fleet([params])
    coupling.set_disturbance([dist])
    got = mujoco_trajectory(model, data, coupling, X0, segments)[-1, 0]
    np.testing.assert_allclose(got[:3], ref[:3], rtol=0, atol=1e-6)
    no_dist = reference_trajectory(params, X0, segments)[-1]
    assert np.abs(no_dist[:2] - ref[:2]).max() > 0.5, "the disturbance must matter"


def test_unpowered_hull_drifts_with_the_current():
    params = CS2.hull
    model, data, coupling = mujoco_fleet([params])
    current = np.array([0.12, -0.05])
    coupling.current[:] = current
    got = mujoco_trajectory(model, data, coupling, X0, [(200.0, [0, 0, 0])])[-1, 0]
    world_velocity = hd.rotation(got[2]) @ got[3:]
    np.testing.assert_allclose(world_velocity[:2], current, atol=2e-3)


def test_energy_decays_monotonically_without_input():
    params = CS2.hull
    model, data, coupling = mujoco_fleet([params])
    x0 = np.array([0, 0, 0.3, 0.8, -0.3, 0.5])
    traj = mujoco_trajectory(model, data, coupling, x0, [(0.1, [0, 0, 0])] * 300)[:, 0]
    energy = hd.kinetic_energy(params, traj[:, 3:])
    assert np.all(np.diff(energy) < 0)
    assert energy[-1] < 0.01 * hd.kinetic_energy(params, x0[3:])


def test_callback_ignores_other_models_and_copies_keep_physics():
    params = CS2.hull
    model, data, coupling = mujoco_fleet([params])
    # Compiling and stepping an unrelated model while the callback is installed works, untouched.
    other = mujoco.MjModel.from_xml_string(
        "<mujoco><worldbody><body><joint name='x' type='slide' axis='1 0 0'/><geom size='.1' mass='1'/>"
        "</body></worldbody></mujoco>")
    other_data = mujoco.MjData(other)
    other_data.qvel[0] = 1.0
    mujoco.mj_step(other, other_data, nstep=100)
    assert other_data.qvel[0] == pytest.approx(1.0, abs=1e-12)  # no damping was added
    # A copy of the data of a registered model still gets the hydrodynamics.
    data.qvel[0] = 0.5
    clone = mujoco.MjData(model)
    clone.qvel[0] = 0.5
    for d in (data, clone):
        mujoco.mj_step(model, d, nstep=1000)
    assert 0 < clone.qvel[0] < 0.5
    assert clone.qvel[0] == data.qvel[0]


def test_deregistered_model_loses_hydrodynamics():
    model, data, coupling = mujoco_fleet([CS2.hull])
    coupling.close()
    data.qvel[0] = 0.5
    mujoco.mj_step(model, data, nstep=100)
    assert data.qvel[0] == pytest.approx(0.5, abs=1e-12)


def test_saturated_thrusters_are_clamped_like_mujoco():
    """Beyond ctrlrange MuJoCo applies the clamped thrust; the added-mass correction must agree."""
    from usv_mj.scene import build_scene
    from kinds import actuators_of, scene_vessel
    from usv_mj.coupling import HydroCoupling
    params = CS2.hull
    vessel = scene_vessel("usv0", actuators="thrusters")
    model = build_scene([vessel])
    data = mujoco.MjData(model)
    coupling = HydroCoupling(model, ["usv0"], [params], [actuators_of(model, vessel)])
    data.ctrl[:] = [50.0, -50.0, 9.0]  # far beyond every range
    mujoco.mj_step(model, data, nstep=20000)
    lo, hi = model.actuator_ctrlrange.T
    tau = coupling.bmat[0] @ np.clip(data.ctrl, lo, hi)
    ref = reference_trajectory(params, X0, [(20.0, tau)])[-1]
    np.testing.assert_allclose(data.qpos[:3], ref[:3], atol=1e-6)
