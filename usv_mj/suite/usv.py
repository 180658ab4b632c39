"""The USV domains' Physics: the simulator's scene and hydrodynamic coupling, and the action map.

The physics is the simulator's: the scene is composed by :mod:`usv_mj.scene` from the same
MJCF (plus a chase camera), and the CyberShip II hydrodynamics are applied by the same
:class:`usv_mj.coupling.HydroCoupling`, registered on ``physics.model.ptr``. The coupling's
mjcb_passive callback runs at every RK4 stage of every physics sub-step, so the hull model is
exact inside dm_control's ``n_sub_steps``. Inputs that are held over a control step -- wind and
wave forces, the current -- are written once per control step by
:meth:`usv_mj.suite.common.VesselTask.before_step` through :meth:`Physics.set_held_inputs`.

Actions are normalized thrusts a in [-1, 1] per thruster, ctrl = a f_max for a >= 0 and
a |f_min| for a < 0 (f_min, f_max the actuator's ctrlrange [N]): a = 0 is zero thrust.
"""
from __future__ import annotations

import ctypes
import types
import weakref

import mujoco
import numpy as np
from absl import logging
from dm_control import mujoco as dm_mujoco
from dm_control.mujoco import engine, wrapper
from dm_control.rl import control

from usv_mj import hydrodynamics as hd
from usv_mj import scene, vessels
from usv_mj.actuation import ThrustAllocator
from usv_mj.coupling import HydroCoupling
from usv_mj.fastloop import read_state
import usv_mj.suite.kernels as kernels  # the submodule, not the package (which imports the domains)

_PHYSICS_TIMESTEP = 0.01  # s, RK4 (exact coupling per stage): < 2e-8 from a 0.001 s step over 40 s of random thrust
_CHASE_PITCH = np.deg2rad(25.0)  # rad, chase camera looks down by this much


# One coupling per compiled model (the callback dispatches on the model's address): Physics
# objects that share a model share it; it deregisters when the last of them is collected.
_COUPLINGS: "weakref.WeakValueDictionary[int, HydroCoupling]" = weakref.WeakValueDictionary()


def _vessel():
    """The suite's vessel (:data:`usv_mj.vessels.DEFAULT`) and the motors of its thrusters."""
    definition = vessels.get(vessels.DEFAULT)
    return definition, definition.actuator_names("thrusters")


def make_model(n_vessels: int, *, timestep: float | None = None, obstacles=()) -> mujoco.MjModel:
    """The scene of ``usv0 .. usv{n-1}`` with thrusters, static ``obstacles`` (:class:`usv_mj.scene.Obstacle`)
    and a ``chase`` camera behind ``usv0``."""
    definition, actuators = _vessel()
    fleet = [scene.SceneVessel(name=f"usv{i}", definition=definition, params=definition.hull, actuators=actuators)
             for i in range(n_vessels)]
    spec = _scene_spec(fleet, timestep or _PHYSICS_TIMESTEP, obstacles)
    c, s = np.cos(_CHASE_PITCH), np.sin(_CHASE_PITCH)
    frame = np.array([[0.0, s, -c], [-1.0, 0.0, 0.0], [0.0, c, s]])  # columns: camera x, y, z
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, frame.ravel())
    spec.body("usv0").add_camera(name="chase", pos=[-3.0, 0.0, 1.6], quat=quat, fovy=50.0)
    return scene.switch_off_unused(spec.compile())


def _scene_spec(vessels, timestep, obstacles=()) -> mujoco.MjSpec:
    return scene.build_spec(vessels, list(obstacles), timestep=timestep, integrator="RK4")


def vessel_names(model: mujoco.MjModel) -> list[str]:
    """Bodies that carry the planar joints ``<name>_x``, in model order."""
    return [model.body(b).name for b in range(model.nbody)
            if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"{model.body(b).name}_x") >= 0]


_RK4 = mujoco.mjtIntegrator.mjINT_RK4.value


def integrator_view(model: mujoco.MjModel) -> np.ndarray | None:
    """``model.opt.integrator`` as a one-element int32 view of the model's own memory (reading
    ``model.opt`` builds a wrapper, ~0.3 us), or None if the field is not where mjOption's layout
    puts it: the int after ``o_friction[5]``, the last float array. The address is checked by
    writing each integrator through the bindings and reading it back (then restored)."""
    opt = model.opt
    friction = opt.o_friction
    view = np.frombuffer((ctypes.c_int32 * 1).from_address(friction.ctypes.data + friction.nbytes), np.int32)
    kept = opt.integrator
    try:
        found = True
        for value in mujoco.mjtIntegrator.__members__.values():
            opt.integrator = value
            found &= int(view[0]) == int(value)
    finally:
        opt.integrator = kept
    return view if found and int(view[0]) == kept else None


class Physics(dm_mujoco.Physics):
    """dm_control Physics of a USV fleet with the hydrodynamic coupling attached.

    Copies (``copy()``, pickling) keep the hydrodynamics: a copy that shares the model shares its
    coupling (and so its held inputs); a copy with a new model gets a new coupling with the same
    hulls, disturbances and held inputs.
    """

    _hulls = None  # tuple of HullParams per vessel; None: CyberShip II for each

    @classmethod
    def for_fleet(cls, n_vessels: int, *, hulls=None, timestep: float | None = None, obstacles=()) -> "Physics":
        physics = cls.__new__(cls)
        physics._hulls = None if hulls is None else tuple(hulls)
        physics.__init__(wrapper.MjData(wrapper.MjModel(make_model(n_vessels, timestep=timestep, obstacles=obstacles))))
        return physics

    def _reload_from_data(self, data):
        super()._reload_from_data(data)
        model = self.model.ptr
        coupling = _COUPLINGS.get(model._address)
        if coupling is None or coupling.model is not model:
            names = vessel_names(model)
            definition, actuators = _vessel()
            hulls = list(self._hulls or [definition.hull] * len(names))
            coupling = HydroCoupling(model, names, hulls, [scene.vessel_actuators(model, v, actuators) for v in names],
                                     bmat=self.__dict__.pop("_bmat_of_original", None))  # a copy: its B
            coupling.harmonics = [None] * len(names)
            _COUPLINGS[model._address] = coupling
        self.coupling = coupling
        # Addresses resolved once from the element names (named indexing costs ~20 us a call).
        joint = lambda v, axis: model.joint(f"{v}_{axis}").id  # noqa: E731
        self._qpos = {v: model.jnt_qposadr[[joint(v, a) for a in ("x", "y", "yaw")]] for v in coupling.vessels}
        self._dof = {v: model.jnt_dofadr[[joint(v, a) for a in ("x", "y", "yaw")]] for v in coupling.vessels}
        self._actuators = {v: coupling.actuator_ids[i] for i, v in enumerate(coupling.vessels)}
        self._bmat = {v: coupling.bmat[i] for i, v in enumerate(coupling.vessels)}
        self._ctrl_range = {v: model.actuator_ctrlrange[ids] for v, ids in self._actuators.items()}
        self._allocators = {}
        self._fleet_dof = {}
        self._agent_arrays = {}
        self.addresses = (model._address, data.ptr._address)  # what step's compiled call steps
        self._mj_model = model  # step_path reads its integrator at each step (~0.3 us; physics.model.ptr: ~1 us)
        self._integrator = integrator_view(model)  # ... from its memory when it can (~0.1 us)
        self._mj_data = data.ptr  # time() reads it (~0.1 us; physics.data.time: ~0.3 us)
        # dm_control's warning counts (data.warning.number: int32, a stride apart), for kernels.physics_steps
        self.warnings_address = (self._warnings.ctypes.data, self._warnings.strides[0] // self._warnings.itemsize)

    def step(self, nstep: int = 1) -> None:
        """dm_control's ``Physics.step(nstep)`` in one compiled call without the GIL
        (:func:`usv_mj.suite.kernels.physics_step`): the same MuJoCo calls in the same order
        (``legacy_step``: mj_step1 after the steps, mj_step2 first unless RK4), the same
        invalid-state check and error, without dm_control's context manager and wrapper attribute
        chain (``bench/bench_suite.py``'s raw over step/physics columns: physics.step(10) against
        mj_step(10) alone). Threads stepping other physics run meanwhile."""
        if kernels.physics_step(*self.addresses, nstep, self.step_path(), self._warnings, self._warnings_before):
            self.invalid_state()

    def step_path(self) -> int:
        """The path of :func:`usv_mj.suite.kernels.physics_step` that :meth:`step` takes now (the
        integrator is read at every step, as dm_control reads it: it may be changed between steps)."""
        if not self.legacy_step:
            return kernels.PLAIN
        view = self._integrator
        integrator = self._mj_model.opt.integrator if view is None else view[0]
        return kernels.LEGACY_RK4 if integrator == _RK4 else kernels.LEGACY

    def time(self) -> float:
        """dm_control's ``Physics.time()``, the episode time [s], read from the MjData itself."""
        return self._mj_data.time

    def invalid_state(self) -> None:
        """dm_control's invalid-state error for the counts that rose over the last step: raised
        (``PhysicsError``), or logged inside ``suppress_physics_errors``."""
        np.greater(self._warnings, self._warnings_before, out=self._new_warnings)
        names = np.compress(self._new_warnings, list(mujoco.mjtWarning.__members__))
        message = engine._INVALID_PHYSICS_STATE.format(warning_names=", ".join(names))  # noqa: SLF001 - dm_control's text
        if self._warnings_cause_exception:
            raise control.PhysicsError(message)
        logging.warn(message)

    def copy(self, share_model=False):
        cls = type(self)
        new = cls.__new__(cls)
        new._warnings_cause_exception = True
        new._hulls = self._hulls
        new._bmat_of_original = self.coupling.bmat  # the copied model's actuators have no transmission
        new._reload_from_data(self.data._make_copy(share_model=share_model))  # noqa: SLF001
        new._take_inputs(self._held_inputs())
        return new

    def __getstate__(self):
        return {"data": self.data, "hulls": self._hulls, "inputs": self._held_inputs(), "bmat": self.coupling.bmat}

    def __setstate__(self, state):
        self._hulls = state["hulls"]
        self._bmat_of_original = state["bmat"]
        super().__setstate__(state["data"])
        self._take_inputs(state["inputs"])

    def _held_inputs(self):
        c = self.coupling
        return list(c.harmonics), c.external_force.copy(), c.current.copy()

    def _take_inputs(self, inputs):
        harmonics, external_force, current = inputs
        self.set_disturbance(harmonics)
        self.coupling.external_force[:] = external_force
        self.coupling.current[:] = current

    # --- named accessors (world frame eta = [x, y, psi], body frame nu = [u, v, r]) ----------
    @property
    def vessels(self) -> list[str]:
        return self.coupling.vessels

    def eta(self, vessel: str) -> np.ndarray:
        """qpos of ``<vessel>_x``, ``_y``, ``_yaw``: [x, y, psi] (m, m, rad), a copy."""
        return self.data.qpos[self._qpos[vessel]]

    def eta_dot(self, vessel: str) -> np.ndarray:
        return self.data.qvel[self._dof[vessel]]

    def heading(self, vessel: str) -> float:
        return self.named.data.qpos[f"{vessel}_yaw"][0]

    def nu(self, vessel: str) -> np.ndarray:
        eta, eta_dot = self.eta(vessel), self.eta_dot(vessel)
        return hd.rotation(eta[2]).T @ eta_dot

    def thrust(self, vessel: str) -> np.ndarray:
        """ctrl of ``<vessel>_thruster_port``, ``_stbd``, ``_bow`` [N], a copy."""
        return self.data.ctrl[self._actuators[vessel]]

    def tau(self, vessel: str) -> np.ndarray:
        """Body-frame generalized force of the thrusters now, B ctrl [N, N, N m]."""
        return self._bmat[vessel] @ self.thrust(vessel)

    def thruster_matrix(self, vessel: str) -> np.ndarray:
        """B (3, k): body-frame wrench per newton of each thruster (HydroCoupling.bmat)."""
        return self._bmat[vessel]

    def ctrl_range(self, vessel: str) -> np.ndarray:
        return self._ctrl_range[vessel]

    def allocator(self, vessel: str) -> ThrustAllocator:
        """Box-constrained least-squares allocation on B and the ctrlrange (built once)."""
        if vessel not in self._allocators:
            b, (lo, hi) = self._bmat[vessel], self._ctrl_range[vessel].T
            capacity = np.abs(b) @ np.maximum(np.abs(lo), np.abs(hi))
            bounds = types.SimpleNamespace(k=len(lo), f_min=lo, f_max=hi)  # the allocator reads k, f_min, f_max
            self._allocators[vessel] = ThrustAllocator(bounds, weights=1.0 / capacity, B=b)
        return self._allocators[vessel]

    def fleet_dof(self, vessels) -> np.ndarray:
        """The first dof (= qpos) address of each vessel's planar joints, built once."""
        key = tuple(vessels)
        dof = self._fleet_dof.get(key)
        if dof is None:
            dof = self._fleet_dof[key] = np.array([self._dof[v][0] for v in key], dtype=np.int64)
        return dof

    def fleet_state(self, vessels) -> tuple[np.ndarray, np.ndarray]:
        """(eta, nu), each (len(vessels), 3), by the simulation's own state reader."""
        dof = self.fleet_dof(vessels)
        eta, nu = np.empty((len(dof), 3)), np.empty((len(dof), 3))
        read_state(self.data.qpos, self.data.qvel, dof, eta, nu)
        return eta, nu

    def agent_arrays(self, vessels) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(qpos index (3n,) of eta, ctrl index, ctrl lower bound, ctrl upper bound (each over the
        vessels' thrusters in order)) of ``vessels``, built once: one fancy index per step."""
        key = tuple(vessels)
        arrays = self._agent_arrays.get(key)
        if arrays is None:
            ranges = np.concatenate([self._ctrl_range[v] for v in key])
            arrays = self._agent_arrays[key] = (np.concatenate([self._qpos[v] for v in key]),
                                                np.concatenate([self._actuators[v] for v in key]),
                                                ranges[:, 0].copy(), ranges[:, 1].copy())
        return arrays

    def applied_taus(self, vessels) -> np.ndarray:
        """np.stack of :meth:`tau` over ``vessels`` (n, 3), compiled when numpy's BLAS is known."""
        if not kernels.BLAS_OK:
            return np.stack([self.tau(v) for v in vessels])
        key = ("tau", *vessels)
        arrays = self._agent_arrays.get(key)
        if arrays is None:
            bmat = np.ascontiguousarray(np.stack([self._bmat[v] for v in vessels]), dtype=float)
            arrays = self._agent_arrays[key] = (bmat, self.agent_arrays(vessels)[1], np.empty(bmat.shape[2]))
        return kernels.applied_tau(arrays[0], self.data.ctrl, arrays[1], arrays[2])

    # --- writers ---------------------------------------------------------------------------
    def set_pose(self, vessel: str, eta, nu) -> None:
        self.data.qpos[self._qpos[vessel]] = eta
        self.data.qvel[self._dof[vessel]] = hd.rotation(eta[2]) @ nu

    def set_normalized_thrust(self, vessel: str, action) -> None:
        lo, hi = self._ctrl_range[vessel].T
        a = np.clip(action, -1.0, 1.0)
        self.data.ctrl[self._actuators[vessel]] = np.where(a >= 0, a * hi, -a * lo)

    def set_normalized_thrusts(self, vessels, action) -> None:
        """:meth:`set_normalized_thrust` of each vessel at once, ``action`` its rows in order."""
        _, ctrl_index, lo, hi = self.agent_arrays(vessels)
        kernels.set_thrust(np.asarray(action, dtype=float).reshape(len(ctrl_index)), self.data.ctrl, ctrl_index, lo, hi)

    def set_allocated_thrust(self, vessel: str, tau) -> None:
        """``set_normalized_thrust(vessel, normalized_thrust(self, vessel, tau))``, compiled when
        numpy's BLAS is known (:func:`usv_mj.suite.kernels.allocated_thrust`)."""
        if not kernels.BLAS_OK:
            return self.set_normalized_thrust(vessel, normalized_thrust(self, vessel, tau))
        weights, gain, offset, gain_flat, amat, tol, wt, cand, f, ctrl_index, lo, hi = self.allocation_arrays(vessel)
        kernels.allocated_thrust(np.asarray(tau, dtype=float), weights, gain, offset, gain_flat, amat, tol, wt, cand, f,
                                 self.data.ctrl, ctrl_index, lo, hi)
        return None

    def allocation_arrays(self, vessel: str) -> tuple:
        """The arguments of :func:`usv_mj.suite.kernels.allocated_thrust` after ``tau`` but for
        ``ctrl``: the allocator's arrays, its scratch, the ctrl index and bounds (built once)."""
        key = ("allocation", vessel)
        arrays = self._agent_arrays.get(key)
        if arrays is None:
            al, (_, ctrl_index, lo, hi) = self.allocator(vessel), self.agent_arrays([vessel])
            c = np.ascontiguousarray
            arrays = self._agent_arrays[key] = (
                c(al.weights), c(al._gain[0]), c(al._offset), c(al._gain_flat), c(al._A), float(al._tol), np.empty(3),
                np.empty(al._gain_flat.shape[1]), np.empty(len(lo)), ctrl_index, lo, hi)
        return arrays

    def set_disturbance(self, harmonics) -> None:
        """Analytic disturbances d(t) per vessel (HarmonicDisturbance or None), exact per stage."""
        harmonics = list(harmonics)
        held = self.coupling.harmonics
        if len(held) == len(harmonics) and all(h is None for h in held) and all(h is None for h in harmonics):
            return  # none, as already packed and registered (a task's every episode: ~0.3 ms)
        self.coupling.set_disturbance(harmonics)
        self.coupling.harmonics = list(harmonics)

    def set_held_inputs(self, external_force, current) -> None:
        """Body-frame force (n, 3) [N, N, N m] and world current (n, 2) [m/s], held until reset."""
        self.coupling.external_force[:] = external_force
        self.coupling.current[:] = current


def normalized_thrust(physics: Physics, vessel: str, tau) -> np.ndarray:
    """The action that best gives the body force ``tau`` (3,) [N, N, N m].

    f* = argmin ||W (B f - tau)|| subject to the ctrlrange, B = ``HydroCoupling.bmat`` (the
    wrench per newton of each thruster), solved exactly by :class:`usv_mj.actuation.ThrustAllocator`
    (least squares over the 27 active sets, then clipped); W = diag(1 / capacity) weighs each axis
    by the largest |X|, |Y|, |N| the thrusters can give. Plain clipping of B^+ tau would turn the
    wrench when the weak bow thruster saturates. Returned normalized as the action.
    """
    lo, hi = physics.ctrl_range(vessel).T
    f = physics.allocator(vessel).allocate(np.asarray(tau, dtype=float)[None])[0]
    return np.where(f >= 0, f / hi, -f / lo)
