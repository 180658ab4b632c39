"""Exact coupling of 6-DOF hulls (the Otter, ``usv_mj.otter_model``) to MuJoCo's free body.

MuJoCo integrates the rigid body (mass m_total, CG r_g, inertia I_g about the CG, written from
``vessel.toml`` by :func:`set_mass_properties`); its free joint's qpos is the body origin (the CO)
in the world frame and the quaternion, its qvel the origin's world velocity and the body angular
velocity. At every RK4 stage (``mjcb_passive``) the kernel

1. reads the state and the shaft speeds (the propeller actuators' filter states, ``act``), and
   maps MuJoCo's world (z up) and body (FLU) frames to Fossen's NED and FRD: both are rotated by
   pi about x, so ``(x, y, z)_NED = (x, -y, -z)``, ``(u, v, w) = (u, -v, -w)_FLU``,
   ``(p, q, r) = (p, -q, -r)_FLU`` and the ZYX angles of R_NED = diag(1,-1,-1) R diag(1,-1,-1);
2. computes Fossen's nu'* (:func:`usv_mj.otter_model.acceleration`, compiled here by numba);
3. applies f = M_RB nu'* + C_RB(nu) nu (the Newton-Euler wrench of that rigid body) in the free
   joint's coordinates, plus -m_total * gravity at the CG, so MuJoCo's acceleration is nu'* exactly.

One process-global callback serves both couplings: this module's compiled callback applies the
6-DOF hulls registered here, then calls :mod:`usv_mj.coupling`'s callback for the planar hulls (of
the same model in a mixed fleet, or of any other model).
"""
from __future__ import annotations

import ctypes
import threading
import types as pytypes
import weakref

import mujoco
import numba
import numpy as np
from numba import types

from usv_mj import coupling as c3
from usv_mj import otter_model as om

# Registry row (int64): model address, n vessels, then addresses of qpos adr (n), dof adr (n),
# act adr (n, 2), packed params (n, P.WIDTH), current (n, 2), gravity (3), external wrench (n, 6).
_F_MODEL, _F_N, _F_QADR, _F_DADR, _F_AADR, _F_PK, _F_CUR, _F_GRAV, _F_EXT = range(9)
_WIDTH, _MAX_SLOTS = 9, 256
_REGISTRY = np.zeros((_MAX_SLOTS, _WIDTH), dtype=np.int64)
_REGISTRY_ADDR = _REGISTRY.ctypes.data
_LOCK = threading.Lock()


def _discover_act() -> int:
    """Offset of the pointer ``mjData.act``, found as coupling.py finds the others (two models),
    reading the struct no further than needed: from the known pointers' end (``act`` lies between
    ``qvel`` and ``ctrl``), then in 8 kB steps, as coupling.py's search does (a read of 1 MB past
    the struct's address could reach an unmapped page)."""
    models = [mujoco.MjModel.from_xml_string(
        "<mujoco><worldbody><body><joint name='j'/><geom size='.1'/></body></worldbody><actuator>"
        + "<general joint='j' dyntype='filter' dynprm='1'/>" * n + "</actuator></mujoco>") for n in (1, 3)]
    datas = [mujoco.MjData(m) for m in models for _ in range(2)]
    start = max(c3._OFFSETS.values()) + 8
    for limit in [start] + list(range(start + 8192, 1 << 22, 8192)):
        found = None
        for data in datas:
            hits = c3._candidates(data._address, np.array(data.act.ctypes.data, np.int64).tobytes(), limit)
            found = hits if found is None else found & hits
        if found:
            return max(found)
    raise RuntimeError("cannot locate mjData.act on this MuJoCo build")


_OFF_ACT = _discover_act()


def _compiled(module, names):
    """numba-compiled copies of ``module``'s functions ``names``, calling each other compiled."""
    scope = dict(vars(module))
    for name in names:
        f = getattr(module, name)
        scope[name] = numba.njit(pytypes.FunctionType(f.__code__, scope, name, f.__defaults__, f.__closure__))
    return scope


_JIT = _compiled(om, ("_cross", "_coriolis_rb", "_coriolis_added", "_cross_flow", "_thrust",
                      "acceleration", "rigid_body_wrench"))
_acceleration, _rigid_body_wrench = _JIT["acceleration"], _JIT["rigid_body_wrench"]


@numba.njit(cache=False)
def _rotation(qw, qx, qy, qz, R):
    R[0, 0], R[0, 1], R[0, 2] = 1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qw * qz), 2 * (qx * qz + qw * qy)
    R[1, 0], R[1, 1], R[1, 2] = 2 * (qx * qy + qw * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qw * qx)
    R[2, 0], R[2, 1], R[2, 2] = 2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx * qx + qy * qy)


@numba.njit(cache=False)
def fossen_state(qpos, qvel, R, eta, nu):
    """eta (NED) and nu (FRD) from a free joint's qpos (7) and qvel (6); R: the body-to-world rotation."""
    _rotation(qpos[3], qpos[4], qpos[5], qpos[6], R)
    eta[0], eta[1], eta[2] = qpos[0], -qpos[1], -qpos[2]
    # R_NED = diag(1,-1,-1) R diag(1,-1,-1): R_NED[2,0] = -R[2,0], [2,1] = R[2,1], [2,2] = R[2,2], [1,0] = -R[1,0]
    eta[3] = np.arctan2(R[2, 1], R[2, 2])
    eta[4] = -np.arcsin(min(max(-R[2, 0], -1.0), 1.0))
    eta[5] = np.arctan2(-R[1, 0], R[0, 0])
    for i in range(3):
        v = R[0, i] * qvel[0] + R[1, i] * qvel[1] + R[2, i] * qvel[2]
        s = 1.0 if i == 0 else -1.0
        nu[i] = s * v
        nu[3 + i] = s * qvel[3 + i]


@numba.njit(cache=False)
def world_states(qpos, qvel, qadr, dadr, eta, nu):
    """The state of n free-jointed hulls in MuJoCo's frames, in place: eta (n, 6) = [x, y, z, phi,
    theta, psi] (world z up; ZYX angles of the body-to-world rotation) and nu (n, 6) = [u, v, w, p, q,
    r] (body FLU). Fossen's NED/FRD state is (x, -y, -z, phi, -theta, -psi), (u, -v, -w, p, -q, -r)."""
    R = np.empty((3, 3))
    for i in range(qadr.shape[0]):
        j, d = qadr[i], dadr[i]
        _rotation(qpos[j + 3], qpos[j + 4], qpos[j + 5], qpos[j + 6], R)
        eta[i, 0], eta[i, 1], eta[i, 2] = qpos[j], qpos[j + 1], qpos[j + 2]
        eta[i, 3] = np.arctan2(R[2, 1], R[2, 2])
        eta[i, 4] = -np.arcsin(min(max(R[2, 0], -1.0), 1.0))
        eta[i, 5] = np.arctan2(R[1, 0], R[0, 0])
        for k in range(3):
            nu[i, k] = R[0, k] * qvel[d] + R[1, k] * qvel[d + 1] + R[2, k] * qvel[d + 2]
            nu[i, 3 + k] = qvel[d + 3 + k]


@numba.njit(cache=False)
def hull6_forces(qpos, qvel, act, qfrc, n, qadr, dadr, aadr, pk, cur, grav, ext):
    """Add the passive force of n 6-DOF hulls to qfrc (the kernel of the callback); ``ext`` (n * 6):
    each hull's external wrench tau_ext (FRD, about the CO), nu' += M^-1 tau_ext (skipped when zero)."""
    R = np.empty((3, 3))
    eta, nu, acc, f, work, nn = np.empty(6), np.empty(6), np.empty(6), np.empty(6), np.empty(12), np.empty(2)
    w = om.P.WIDTH
    for i in range(n):
        j, d = qadr[i], dadr[i]
        p = pk[i * w:(i + 1) * w]
        fossen_state(qpos[j:j + 7], qvel[d:d + 6], R, eta, nu)
        nn[0], nn[1] = act[aadr[2 * i]], act[aadr[2 * i + 1]]
        _acceleration(eta, nu, nn, cur[2 * i:2 * i + 2], p, acc, work)
        _add_external(ext[6 * i:6 * i + 6], p, acc)
        _rigid_body_wrench(nu, acc, p, f, work)
        m = p[om.P.M_TOT]
        g0, g1, g2 = -m * grav[0], -m * grav[1], -m * grav[2]   # cancels MuJoCo's gravity at the CG
        b0 = R[0, 0] * g0 + R[1, 0] * g1 + R[2, 0] * g2
        b1 = R[0, 1] * g0 + R[1, 1] * g1 + R[2, 1] * g2
        b2 = R[0, 2] * g0 + R[1, 2] * g1 + R[2, 2] * g2
        r0, r1, r2 = p[om.P.RG], -p[om.P.RG + 1], -p[om.P.RG + 2]   # r_g in FLU
        F0, F1, F2 = f[0], -f[1], -f[2]
        for k in range(3):
            qfrc[d + k] += R[k, 0] * F0 + R[k, 1] * F1 + R[k, 2] * F2
        qfrc[d] += g0
        qfrc[d + 1] += g1
        qfrc[d + 2] += g2
        qfrc[d + 3] += f[3] + r1 * b2 - r2 * b1
        qfrc[d + 4] += -f[4] + r2 * b0 - r0 * b2
        qfrc[d + 5] += -f[5] + r0 * b1 - r1 * b0


@numba.njit(cache=False)
def _add_external(tau, pk, acc):
    """acc += M^-1 tau (Fossen's M nu' = ... + tau); nothing at all when tau is zero (bit-identical)."""
    if tau[0] == 0.0 and tau[1] == 0.0 and tau[2] == 0.0 and tau[3] == 0.0 and tau[4] == 0.0 and tau[5] == 0.0:
        return
    for r in range(6):
        a = 0.0
        for c in range(6):
            a += pk[om.P.MINV + 6 * r + c] * tau[c]
        acc[r] += a


_three_dof = ctypes.CFUNCTYPE(None, ctypes.c_ssize_t, ctypes.c_ssize_t)(c3._passive_callback.address)


@numba.cfunc(types.void(types.intp, types.intp))
def _passive_callback(model_addr, data_addr):
    registry = c3._i64(_REGISTRY_ADDR, _MAX_SLOTS * _WIDTH)
    for slot in range(_MAX_SLOTS):
        row = registry[slot * _WIDTH:(slot + 1) * _WIDTH]
        if row[_F_MODEL] != model_addr:
            continue
        n = row[_F_N]
        ptrs = c3._i64(data_addr, 1 << 20)
        big = 1 << 30
        hull6_forces(c3._f64(ptrs[c3._OFF_QPOS // 8], big), c3._f64(ptrs[c3._OFF_QVEL // 8], big),
                     c3._f64(ptrs[_OFF_ACT // 8], big), c3._f64(ptrs[c3._OFF_QFRC // 8], big), n,
                     c3._i64(row[_F_QADR], n), c3._i64(row[_F_DADR], n), c3._i64(row[_F_AADR], 2 * n),
                     c3._f64(row[_F_PK], n * om.P.WIDTH), c3._f64(row[_F_CUR], 2 * n), c3._f64(row[_F_GRAV], 3),
                     c3._f64(row[_F_EXT], 6 * n))
        break
    _three_dof(model_addr, data_addr)  # planar hulls of the same model (a mixed fleet), or of others


_installed = False


def _install() -> None:
    """Install the shared callback (coupling.py's first, so its own check passes, then this one)."""
    global _installed
    if _installed and mujoco.get_mjcb_passive() is not None:
        return
    c3._install()
    mujoco.set_mjcb_passive(_passive_callback.ctypes)
    _installed = True


def set_mass_properties(body, model: om.OtterModel) -> None:
    """Write the rigid body of ``model`` (FRD) into an MjSpec body (FLU): mass, CG, full inertia."""
    D = np.diag([1.0, -1.0, -1.0])
    I = D @ model.I_g @ D
    body.mass = model.m_total
    body.ipos = D @ model.r_g
    body.fullinertia = [I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]]
    body.explicitinertial = True


def set_propellers(spec, prefix: str, model: om.OtterModel) -> None:
    """The propeller actuators' shaft time constant and command range from the model."""
    for side in ("port", "stbd"):
        a = spec.actuator(f"{prefix}thruster_{side}")
        a.dynprm[0] = model.params.T_n
        a.ctrlrange = [model.n_min, model.n_max]


class Coupling6:
    """The 6-DOF hulls of one compiled model, registered with the shared callback.

    ``vessels``: MJCF prefixes whose body ``<prefix>`` has the free joint ``<prefix>free`` and the
    actuators ``<prefix>thruster_port``, ``<prefix>thruster_stbd``. ``current`` (n, 2): [V_c [m/s],
    beta_c [rad]] in NED (writable; read at every stage). ``external_force`` (n, 6) float64: a wrench
    [X, Y, Z, K, M, N] [N, N, N, N m, N m, N m] in BODY (FRD) about the CO added to Fossen's forces
    (as tau) at every RK4 stage; write it in place (e.g. the wave wrench once per control period);
    zeros by default. Deregisters when collected or closed.
    """

    def __init__(self, model: mujoco.MjModel, vessels: list[str], models: list[om.OtterModel]):
        n = len(vessels)
        self.model, self.vessels, self.n = model, list(vessels), n
        joints = [model.joint(f"{v}free") for v in vessels]
        if any(int(model.jnt_type[j.id]) != int(mujoco.mjtJoint.mjJNT_FREE) for j in joints):
            raise ValueError("expected a free joint <vessel>free on every 6-DOF vessel")
        self.qadr = np.array([model.jnt_qposadr[j.id] for j in joints], dtype=np.int64)
        self.dadr = np.array([model.jnt_dofadr[j.id] for j in joints], dtype=np.int64)
        self.aadr = np.array([[model.actuator_actadr[model.actuator(f"{v}thruster_{s}").id] for s in ("port", "stbd")]
                              for v in vessels], dtype=np.int64)
        if (self.aadr < 0).any():
            raise ValueError("the propeller actuators need a filter state (dyntype='filter')")
        self.packed = np.ascontiguousarray(np.stack([m.packed() for m in models]))
        self.current = np.zeros((n, 2))
        self.external_force = np.zeros((n, 6))
        self.gravity = np.array(model.opt.gravity, dtype=float)
        c3.check_layout(model)
        row = np.array([model._address, n, self.qadr.ctypes.data, self.dadr.ctypes.data, self.aadr.ctypes.data,
                        self.packed.ctypes.data, self.current.ctypes.data, self.gravity.ctypes.data,
                        self.external_force.ctypes.data], dtype=np.int64)
        with _LOCK:
            slots = np.flatnonzero(_REGISTRY[:, _F_MODEL] == model._address)
            if slots.size == 0:
                slots = np.flatnonzero(_REGISTRY[:, _F_MODEL] == 0)
                if slots.size == 0:
                    raise RuntimeError(f"more than {_MAX_SLOTS} simulated 6-DOF models alive at once")
            _REGISTRY[slots[0]] = row
        self._finalizer = weakref.finalize(self, _deregister, model._address)
        _install()

    def close(self) -> None:
        self._finalizer()


def _deregister(model_addr: int) -> None:
    with _LOCK:
        _REGISTRY[_REGISTRY[:, _F_MODEL] == model_addr] = 0


class OtterPlant:
    """One 6-DOF vessel alone in its own ``scene.xml`` (no fleet composition yet): the compiled
    model with the exact mass properties, its data and coupling, and Fossen-frame state access."""

    def __init__(self, definition, *, timestep: float = 0.001, integrator: str = "RK4"):
        spec = mujoco.MjSpec.from_file(str(definition.scene))
        body = spec.body("vessel")
        set_mass_properties(body, definition.hull)
        set_propellers(spec, "", definition.hull)
        body.name = ""  # no prefix: joint "free", actuators "thruster_port", "thruster_stbd"
        spec.option.timestep = timestep
        spec.option.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{integrator.upper()}")
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        self.coupling = Coupling6(self.model, [""], [definition.hull])
        self._R, self._eta, self._nu = np.empty((3, 3)), np.empty(6), np.empty(6)

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """(eta (6,) NED, nu (6,) FRD) now."""
        fossen_state(self.data.qpos, self.data.qvel, self._R, self._eta, self._nu)
        return self._eta.copy(), self._nu.copy()

    def step(self, n_cmd, nstep: int) -> None:
        """Hold the shaft-speed commands ``n_cmd`` [rad/s] for ``nstep`` physics steps."""
        self.data.ctrl[:] = n_cmd
        mujoco.mj_step(self.model, self.data, nstep=nstep)
