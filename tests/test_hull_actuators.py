"""usv_mj/hull_actuators.py: B measured from the actuators' sites, then no MuJoCo transmission;
the callback applies B ctrl. (That the physics is the vessel's model is what the independent
integrations check: tests/test_coupling.py, tests/physics_reference.py.)"""
from __future__ import annotations

import copy

import mujoco
import numpy as np
import pytest

from usv_mj.coupling import HydroCoupling
from usv_mj.scenario import load
from usv_mj.sim import Simulation


@pytest.fixture(scope="module")
def sim():
    return Simulation(load("paper_fig13_15_formation").with_simulation(duration=0.2))


def test_the_actuators_keep_their_force_but_move_nothing(sim):
    ids = sim.coupling.actuator_ids.ravel()
    m, d = sim.model, sim.data
    assert np.all(m.actuator_trntype[ids] == mujoco.mjtTrn.mjTRN_JOINT) and np.all(m.actuator_gear[ids] == 0)
    sim.reset()
    d.ctrl[ids] = np.linspace(-2.0, 3.0, ids.size)
    mujoco.mj_forward(m, d)
    assert np.all(d.qfrc_actuator == 0.0)
    lo, hi = m.actuator_ctrlrange[ids].T
    limited = m.actuator_ctrllimited[ids].astype(bool)
    assert np.array_equal(d.actuator_force[ids], np.where(limited, np.clip(d.ctrl[ids], lo, hi), d.ctrl[ids]))


def test_the_callback_applies_B_ctrl(sim):
    """At rest, two states differing only in ctrl: MuJoCo's qacc differs by R(psi) M^-1 B (ctrl_a - ctrl_b),
    the acceleration the actuators' wrench gives the full model (rigid body and added mass)."""
    m, d = sim.model, sim.data
    ids = sim.coupling.actuator_ids
    accelerations = []
    for ctrl in (np.zeros(ids.shape), np.array([[1.0, 0.5, 0.2], [-0.7, 0.1, 0.0], [0.3, -0.4, 0.05]])):
        sim.reset()
        d.qpos[sim.coupling.dof + 2] = [0.3, -1.2, 2.5]
        d.qvel[:] = 0.0
        d.ctrl[ids] = ctrl
        mujoco.mj_forward(m, d)
        accelerations.append(d.qacc.copy())
    change = accelerations[1] - accelerations[0]
    mass_inv = np.asarray(sim.plant.mass_inv, dtype=float)
    for i, j in enumerate(sim.coupling.dof):
        psi = d.qpos[j + 2]
        c, s = np.cos(psi), np.sin(psi)
        nu_dot = mass_inv[i] @ (sim.coupling.bmat[i] @ ctrl[i])
        expected = np.array([c * nu_dot[0] - s * nu_dot[1], s * nu_dot[0] + c * nu_dot[1], nu_dot[2]])
        np.testing.assert_allclose(change[j:j + 3], expected, rtol=0, atol=4e-15)  # measured <= 9e-16
    assert np.abs(change).max() > 0.01  # the comparison says something


def test_a_copy_of_a_coupled_model_needs_its_originals_B(sim):
    model = copy.copy(sim.model)
    vessels = sim.coupling.vessels
    actuators = [[model.actuator(a).name for a in row] for row in sim.coupling.actuator_ids]
    hulls = [v.definition.hull for v in sim.scenario.vessels]
    with pytest.raises(RuntimeError, match="no transmission left"):
        HydroCoupling(model, vessels, hulls, actuators)
    again = HydroCoupling(model, vessels, hulls, actuators, bmat=sim.coupling.bmat)
    assert np.array_equal(again.bmat, sim.coupling.bmat) and np.array_equal(again.hull, sim.coupling.hull)
    again.close()
