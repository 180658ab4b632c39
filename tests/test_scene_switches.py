"""MuJoCo stages a scene cannot use are switched off, and nothing else changes (issue 17)."""
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np

from kinds import scene_vessel
from physics_reference import THRUST_AND_TURN, mujoco_fleet, mujoco_trajectory
from usv_mj.scene import Obstacle, build_scene

CONSTRAINT = int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)


def test_a_lone_hull_has_no_constraint_pipeline_and_anything_that_can_touch_keeps_it():
    assert build_scene([scene_vessel("usv0")]).opt.disableflags & CONSTRAINT
    assert not build_scene([scene_vessel("usv0"), scene_vessel("usv1")]).opt.disableflags & CONSTRAINT
    buoy = Obstacle(name="buoy", kind="cylinder", pos=(20.0, 5.0), radius=1.5)
    assert not build_scene([scene_vessel("usv0")], [buoy]).opt.disableflags & CONSTRAINT


def test_the_switch_leaves_a_lone_hulls_trajectory_bit_identical():
    model, data, coupling = mujoco_fleet([scene_vessel("usv0").params])
    segments = [(5.0, tau) for _, tau in THRUST_AND_TURN]
    switched = mujoco_trajectory(model, data, coupling, np.zeros(6), segments)
    model.opt.disableflags &= ~CONSTRAINT
    full = mujoco_trajectory(model, data, coupling, np.zeros(6), segments)
    coupling.close()
    assert switched.tobytes() == full.tobytes()


def test_the_hydrodynamic_callback_is_loaded_from_numbas_cache_in_a_new_process():
    code = "import usv_mj.coupling as c; print(c._passive_callback.cache_hits)"
    root = str(Path(__file__).resolve().parents[1])
    runs = [subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                           cwd=root, env={"PYTHONPATH": root, "PATH": ""}).stdout.strip() for _ in range(2)]
    assert runs[1] == "1"  # the first run may have compiled it; the second loads it
