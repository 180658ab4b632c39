"""Exact coupling of the CyberShip II model to MuJoCo's rigid body, as a compiled mjcb_passive.

MuJoCo integrates the rigid body, M_RB nu' + C_RB(nu) nu = tau + f, exactly (the planar joints
x, y, yaw at the body origin with the CG at x_g give Fossen's M_RB and C_RB). The full model is

    (M_RB + M_A) nu' + C_RB(nu) nu + C_A(nu_r) nu_r + D(nu_r) nu_r + M_A S(r) nu_c = tau + delta

(Fossen 2021, eq. 10.138, with an irrotational current nu_c = R^T V_c). Its acceleration nu'* is
solved here, and the passive force f = M_RB nu'* + C_RB nu is applied, which makes MuJoCo's
rigid body follow nu'* exactly; no acceleration is lagged. tau = B ctrl is part of it: the hulls'
actuators push through no MuJoCo transmission (usv_mj/hull_actuators.py), so that MuJoCo does not
build two dense site Jacobians per actuator and stage. The force is recomputed inside
mjcb_passive, i.e. at every Runge-Kutta stage, so RK4 stays fourth order (forces written to
qfrc_applied once per step would be held across stages: first order).

The callback is process-global: it dispatches on the model's address (a registry of slots) and
does nothing for any other model, so other models (dm_control's, the user's) are unaffected. The
mjData buffers are reached through field offsets found once per process, so every mjData of a
registered model (copies included) gets the hydrodynamics. Contact forces act on the rigid-body
inertia only (no added mass during an impact).
"""
from __future__ import annotations

import ctypes
import threading
import weakref

import llvmlite.binding as llvm
import mujoco
import numba
import numpy as np
from llvmlite import ir as llvmir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

from usv_mj import clock, mujoco_messages
from usv_mj import hydrodynamics as hd, layout_cache  # coldstart: layout_cache
from usv_mj.numba_start import blas_check_by_file  # coldstart: see the cfunc below
from usv_mj.hull_actuators import configuration_matrices, no_transmission

# --- packed layouts ------------------------------------------------------------------------
# Hull row: M (9), M^-1 (9), m, x_g, I_z, X_udot, Y_vdot, Y_rdot, N_vdot, N_rdot, damping (15).
_DAMPING = ("X_u", "X_uu", "X_uuu", "Y_v", "Y_vv", "Y_rv", "Y_r", "Y_vr", "Y_rr",
            "N_v", "N_vv", "N_rv", "N_r", "N_vr", "N_rr")
HULL_WIDTH = 18 + 8 + len(_DAMPING)
# Registry row (int64): model address, n vessels, n actuators per vessel, n harmonics, then the
# addresses of the arrays dof (n,), actuator ids (n, ka), B (n, 3, ka), hull (n, HULL_WIDTH),
# disturbance (n, 6 + 9K), external force (n, 3), current (n, 2).
_F_MODEL, _F_N, _F_KA, _F_K, _F_DOF, _F_ACT, _F_B, _F_HULL, _F_DIST, _F_EXT, _F_CUR, _F_RANGE = range(12)
_REGISTRY_WIDTH = 12
_MAX_SLOTS = 256
_REGISTRY = np.zeros((_MAX_SLOTS, _REGISTRY_WIDTH), dtype=np.int64)
_REGISTRY_ADDR = _REGISTRY.ctypes.data
_LOCK = threading.Lock()


def pack_hull(params: hd.HullParams) -> np.ndarray:
    mass = hd.mass_matrix(params)
    head = [params.m, params.x_g, params.I_z, params.X_udot, params.Y_vdot,
            0.5 * (params.Y_rdot + params.N_vdot), params.N_vdot, params.N_rdot]
    return np.concatenate([mass.ravel(), np.linalg.inv(mass).ravel(), head,
                           [getattr(params, n) for n in _DAMPING]])


def _candidates(struct_addr: int, value: bytes, limit: int) -> set[int]:
    """Offsets i (multiples of 8, i + 8 <= limit) where the struct holds the 8 bytes ``value``."""
    words = np.frombuffer(ctypes.string_at(struct_addr, limit - limit % 8), np.int64)
    return set((np.flatnonzero(words == np.frombuffer(value, np.int64)[0]) * 8).tolist())


_PROBES = (
    "<mujoco><worldbody><body><joint name='j' type='slide'/><geom size='.1'/></body></worldbody>"
    "<actuator><motor joint='j'/></actuator></mujoco>",
    "<mujoco><worldbody><body><freejoint/><geom size='.1'/></body><body pos='1 0 0'><joint name='h'/>"
    "<geom size='.1'/></body></worldbody><actuator><motor joint='h'/><general joint='h' dyntype='integrator'/>"
    "</actuator></mujoco>",
)


def _discover_offsets() -> dict[str, int]:
    """Offsets of qpos, qvel, qacc, qfrc_passive, ctrl (pointers), time (double) and ncon (int).

    Measured on the installed MuJoCo build, not assumed: each field's value is searched for in
    the raw struct of probe models of different sizes (a zero-length array can share a
    neighbour's address, so candidates are intersected across probes until one remains). The
    window grows by 8 KiB at a time, so the scan reads little past the fields it needs (mjData's
    statistics arrays put qpos ~160 KiB in).
    """
    names = ("qpos", "qvel", "qacc", "qfrc_passive", "ctrl", "time")
    probes = []
    for xml in _PROBES:
        model = mujoco.MjModel.from_xml_string(xml)
        for sentinel in (1234.5678125, -8765.4321875):
            data = mujoco.MjData(model)
            data.time = sentinel
            probes.append((model, data, {name: (np.array(sentinel) if name == "time" else np.array(
                getattr(data, name).ctypes.data, np.int64)).tobytes() for name in names}))
    for limit in range(8192, 1 << 22, 8192):
        found = {name: None for name in names}
        for _model, data, values in probes:
            for name in names:
                hits = _candidates(data._address, values[name], limit)
                found[name] = hits if found[name] is None else found[name] & hits
        if all(found.values()):
            break
    else:
        raise RuntimeError(f"cannot locate the mjData fields usv_mj needs: {found}")
    # Zero-length arrays allocated just before a field share its address; the field itself is
    # the last of them. check_layout() re-verifies the choice on every model that is registered.
    offsets = {name: max(h) for name, h in found.items()}
    offsets["ncon"] = _discover_ncon(limit)
    return offsets


def _discover_ncon(limit: int) -> int:
    """Offset of the int ``ncon``, told apart from look-alikes (high-water marks, island counts):
    separate touching pairs, chains of touching spheres, then the same data pulled apart."""
    found = None

    def scan(data):
        words = np.frombuffer(ctypes.string_at(data._address, limit - limit % 4), np.int32)
        return set((np.flatnonzero(words == np.int32(data.ncon)) * 4).tolist())

    layouts = [[(3.0 * i, 0.0) for i in range(k)] for k in (1, 2, 5)] + [[(0.0, 0.0)] * 1, [(0.0, 0.0)] * 3]
    for k, pairs in enumerate(layouts):
        chain = k >= 3  # all spheres in one overlapping row: one island, several contacts
        count = len(pairs) + 1 if chain else 2 * len(pairs)
        xs = [0.15 * i for i in range(count)] if chain else [x + dx for x, _ in pairs for dx in (0.0, 0.05)]
        bodies = "".join(f"<body pos='{x} 0 0'><freejoint/><geom size='.1'/></body>" for x in xs)
        model = mujoco.MjModel.from_xml_string(f"<mujoco><worldbody>{bodies}</worldbody></mujoco>")
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
        found = scan(data) if found is None else found & scan(data)
        data.qpos[0::7] = np.arange(model.nbody - 1) * 10.0  # pulled apart: ncon drops to 0
        mujoco.mj_forward(model, data)
        found &= scan(data)
    if not found or len(found) != 1:
        raise RuntimeError(f"cannot locate mjData.ncon unambiguously ({sorted(found or [])[:5]})")
    return found.pop()


def check_layout(model: mujoco.MjModel) -> None:
    """Verify the discovered offsets on a fresh mjData of ``model`` (refuse to run if wrong)."""
    data = mujoco.MjData(model)
    data.time = 4321.0625
    raw = ctypes.string_at(data._address, max(_OFFSETS.values()) + 8)
    for name, off in _OFFSETS.items():
        if name == "ncon":
            continue  # an int, checked by the compiled loop's tests against data.ncon
        got = raw[off:off + 8]
        want = (np.array(data.time) if name == "time"
                else np.array(getattr(data, name).ctypes.data, np.int64)).tobytes()
        if got != want:
            raise RuntimeError(f"mjData layout check failed for {name!r} on this MuJoCo build")


_OFFSETS = layout_cache.offsets(  # coldstart: measured once per MuJoCo build, kept on disk
    _discover_offsets, ("qpos", "qvel", "qacc", "qfrc_passive", "ctrl", "time", "ncon"))
_OFF_QPOS, _OFF_QVEL, _OFF_QFRC, _OFF_CTRL, _OFF_TIME = (
    _OFFSETS[k] for k in ("qpos", "qvel", "qfrc_passive", "ctrl", "time"))


@intrinsic
def _as_pointer(typingctx, address):
    sig = types.voidptr(address)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], cgutils.voidptr_t)
    return sig, codegen


@numba.njit(inline="always")
def _f64(address, length):
    return numba.carray(_as_pointer(address), (length,), dtype=np.float64)


@numba.njit(inline="always")
def _i64(address, length):
    return numba.carray(_as_pointer(address), (length,), dtype=np.int64)


@numba.njit(cache=True, fastmath=False)
def hull_forces(t, qpos, qvel, qfrc, ctrl, n, ka, k, dof, act, bmat, hull, dist, ext, cur, ctrl_range):
    """Add the hydrodynamic passive force of n hulls to qfrc (the kernel of the callback)."""
    hw = HULL_WIDTH
    dw = 6 + 9 * k
    for i in range(n):
        j = dof[i]
        h = hull[i * hw:(i + 1) * hw]
        psi = qpos[j + 2]
        c, s = np.cos(psi), np.sin(psi)
        xd, yd, r = qvel[j], qvel[j + 1], qvel[j + 2]
        u, v = c * xd + s * yd, -s * xd + c * yd
        uc, vc = c * cur[2 * i] + s * cur[2 * i + 1], -s * cur[2 * i] + c * cur[2 * i + 1]
        ur, vr = u - uc, v - vc
        # tau = B ctrl (the actuators' body-frame wrench at the origin)
        t0 = t1 = t2 = 0.0
        for a in range(ka):
            # MuJoCo clamps a limited actuator's ctrl to its range; so does the force model.
            f = min(max(ctrl[act[i * ka + a]], ctrl_range[2 * (i * ka + a)]), ctrl_range[2 * (i * ka + a) + 1])
            t0 += bmat[(i * 3 + 0) * ka + a] * f
            t1 += bmat[(i * 3 + 1) * ka + a] * f
            t2 += bmat[(i * 3 + 2) * ka + a] * f
        # delta = M R^T d(t): the analytic world-frame disturbance acceleration d(t)
        dd = dist[i * dw:(i + 1) * dw]
        d0, d1, d2 = dd[0] + dd[3] * t, dd[1] + dd[4] * t, dd[2] + dd[5] * t
        for q in range(k):
            d0 += dd[6 + q] * np.cos(dd[6 + 3 * k + q] * t + dd[6 + 6 * k + q])
            d1 += dd[6 + k + q] * np.cos(dd[6 + 4 * k + q] * t + dd[6 + 7 * k + q])
            d2 += dd[6 + 2 * k + q] * np.cos(dd[6 + 5 * k + q] * t + dd[6 + 8 * k + q])
        b0, b1, b2 = c * d0 + s * d1, -s * d0 + c * d1, d2
        e0 = h[0] * b0 + h[1] * b1 + h[2] * b2 + ext[3 * i]
        e1 = h[3] * b0 + h[4] * b1 + h[5] * b2 + ext[3 * i + 1]
        e2 = h[6] * b0 + h[7] * b1 + h[8] * b2 + ext[3 * i + 2]
        m, x_g, I_z, X_ud, Y_vd, Y_rd, N_vd, N_rd = h[18], h[19], h[20], h[21], h[22], h[23], h[24], h[25]
        X_u, X_uu, X_uuu, Y_v, Y_vv, Y_rv, Y_r, Y_vr, Y_rr, N_v, N_vv, N_rv, N_r, N_vr, N_rr = h[26:41]
        # C_RB(nu) nu
        cr0, cr1, cr2 = -m * (v + x_g * r) * r, m * u * r, m * x_g * u * r
        # C_A(nu_r) nu_r + M_A S(r) nu_c
        a13, a23 = Y_vd * vr + Y_rd * r, -X_ud * ur
        ca0 = a13 * r - X_ud * r * vc
        ca1 = a23 * r + Y_vd * r * uc
        ca2 = -a13 * ur - a23 * vr + N_vd * r * uc
        # D(nu_r) nu_r
        aur, avr, ar = abs(ur), abs(vr), abs(r)
        dn0 = (-X_u - X_uu * aur - X_uuu * ur * ur) * ur
        dn1 = (-Y_v - Y_vv * avr - Y_rv * ar) * vr + (-Y_r - Y_vr * avr - Y_rr * ar) * r
        dn2 = (-N_v - N_vv * avr - N_rv * ar) * vr + (-N_r - N_vr * avr - N_rr * ar) * r
        g0 = t0 + e0 - cr0 - ca0 - dn0
        g1 = t1 + e1 - cr1 - ca1 - dn1
        g2 = t2 + e2 - cr2 - ca2 - dn2
        a0 = h[9] * g0 + h[10] * g1 + h[11] * g2
        a1 = h[12] * g0 + h[13] * g1 + h[14] * g2
        a2 = h[15] * g0 + h[16] * g1 + h[17] * g2
        # f = M_RB nu'* + C_RB nu, rotated to the joint coordinates: MuJoCo's rigid body gets the
        # whole force here, tau included (the actuators push through no transmission: usv_mj/hull_actuators.py)
        f0 = m * a0 + cr0
        f1 = m * a1 + m * x_g * a2 + cr1
        f2 = m * x_g * a1 + I_z * a2 + cr2
        qfrc[j] += c * f0 - s * f1
        qfrc[j + 1] += s * f0 + c * f1
        qfrc[j + 2] += f2


# The callback is cached on disk like the kernels: the two process-specific addresses it needs
# (the registry and the mjData field offsets of this MuJoCo build) are external symbols that
# llvmlite resolves when the code is loaded, not constants compiled into it.
_SYMBOLS = {"usv_mj_hydro_registry": _REGISTRY}
_OFFSET_TABLE = np.array([_OFF_QPOS, _OFF_QVEL, _OFF_QFRC, _OFF_CTRL, _OFF_TIME], dtype=np.int64)
_SYMBOLS["usv_mj_mjdata_offsets"] = _OFFSET_TABLE
for _name, _array in _SYMBOLS.items():
    llvm.add_symbol(_name, _array.ctypes.data)


def _symbol(name: str):
    """An intrinsic returning the address bound to the external symbol ``name``."""
    @intrinsic
    def address(typingctx):
        def codegen(context, builder, signature, args):
            var = cgutils.add_global_variable(builder.module, llvmir.IntType(8), name)
            var.linkage = "external"
            return builder.ptrtoint(var, cgutils.intp_t)
        return types.intp(), codegen
    return address


_registry_address = _symbol("usv_mj_hydro_registry")
_offsets_address = _symbol("usv_mj_mjdata_offsets")


def _passive_callback(model_addr, data_addr):
    registry = _i64(_registry_address(), _MAX_SLOTS * _REGISTRY_WIDTH)
    off = _i64(_offsets_address(), 5)
    for slot in range(_MAX_SLOTS):
        row = registry[slot * _REGISTRY_WIDTH:(slot + 1) * _REGISTRY_WIDTH]
        if row[_F_MODEL] != model_addr:
            continue
        n, ka, k = row[_F_N], row[_F_KA], row[_F_K]
        # Views without bounds: the lengths only satisfy carray; indices come from the model.
        ptrs = _i64(data_addr, 1 << 20)
        big = 1 << 30
        time = _f64(data_addr + off[4], 1)[0]
        hull_forces(time, _f64(ptrs[off[0] // 8], big), _f64(ptrs[off[1] // 8], big),
                    _f64(ptrs[off[2] // 8], big), _f64(ptrs[off[3] // 8], big), n, ka, k, _i64(row[_F_DOF], n), _i64(row[_F_ACT], max(n * ka, 1)),
                    _f64(row[_F_B], max(n * 3 * ka, 1)), _f64(row[_F_HULL], n * HULL_WIDTH),
                    _f64(row[_F_DIST], n * (6 + 9 * k)), _f64(row[_F_EXT], 3 * n), _f64(row[_F_CUR], 2 * n),
                    _f64(row[_F_RANGE], max(2 * n * ka, 1)))
        return


with blas_check_by_file():  # coldstart: without importing scipy.linalg (numba starts in usv_mj.clock, imported above)
    _passive_callback = numba.cfunc(types.void(types.intp, types.intp), cache=True)(_passive_callback)


_installed = False


def _install() -> None:
    """Install the callback once per process (after the first model is compiled)."""
    global _installed
    current = mujoco.get_mjcb_passive()
    if _installed and current is not None:
        return
    if current is not None:
        raise RuntimeError("another mjcb_passive callback is installed; usv_mj needs that slot")
    mujoco.set_mjcb_passive(_passive_callback.ctypes)
    clock.install()  # MuJoCo's stage timers off (~25 % of a bare step): usv_mj/clock.py
    mujoco_messages.install()  # MuJoCo's warnings to logging, its fatal errors in compiled code handled
    _installed = True


class HydroCoupling:
    """The hydrodynamics of n hulls in one compiled model, registered with the callback.

    Owns the packed arrays the kernel reads; writable views let the simulation set the
    disturbance, the external body-frame force (held over a step: wind, waves) and the current.
    Deregisters itself when garbage-collected or :meth:`close`-d.
    """

    def __init__(self, model: mujoco.MjModel, vessels: list[str], params: list[hd.HullParams],
                 actuators: list[list[str]], bmat: np.ndarray | None = None):
        n = len(vessels)
        self.model, self.vessels, self.n = model, list(vessels), n
        self.dof = np.array([model.jnt_dofadr[model.joint(f"{v}_x").id] for v in vessels], dtype=np.int64)
        for v, j in zip(vessels, self.dof):
            names = [model.joint(model.dof_jntid[j + a]).name for a in range(3)]
            qadr = [model.jnt_qposadr[model.dof_jntid[j + a]] for a in range(3)]
            if names != [f"{v}_x", f"{v}_y", f"{v}_yaw"] or qadr != [j, j + 1, j + 2]:
                raise ValueError(f"vessel {v!r}: expected joints {v}_x, {v}_y, {v}_yaw in order, got {names}")
        ka = len(actuators[0]) if actuators else 0
        self.ka = ka
        self.actuator_ids = np.array([[model.actuator(a).id for a in acts] for acts in actuators],
                                     dtype=np.int64).reshape(n, ka)
        # B measured from the actuators' transmission, which is then taken away; a copy of a coupled
        # model (no transmission left to measure) is given its original's B.
        self.bmat = configuration_matrices(model, self.dof, self.actuator_ids) if bmat is None else \
            np.ascontiguousarray(np.broadcast_to(bmat, (n, 3, ka)), dtype=float)
        no_transmission(model, self.dof, self.actuator_ids, copied=bmat is not None)
        limited = model.actuator_ctrllimited[self.actuator_ids].astype(bool)
        ranges = model.actuator_ctrlrange[self.actuator_ids]
        ranges[~limited] = (-np.inf, np.inf)
        self.ctrl_range = np.ascontiguousarray(ranges)
        self.hull = np.stack([pack_hull(p) for p in params])
        self.external_force = np.zeros((n, 3))
        self.current = np.zeros((n, 2))
        check_layout(model)
        self.set_disturbance(None)
        _install()

    def set_disturbance(self, disturbances) -> None:
        """Set each hull's analytic disturbance (a list of HarmonicDisturbance or None)."""
        from usv_mj.environment.analytic import NONE
        items = [d if d is not None else NONE for d in (disturbances or [None] * self.n)]
        k = max(d.n_harmonics for d in items)
        rows = []
        for d in items:
            pad = lambda a: np.pad(a, ((0, 0), (0, k - a.shape[1])))  # noqa: E731
            rows.append(np.concatenate([d.offset, d.ramp, pad(d.amplitude).ravel(),
                                        pad(d.omega).ravel(), pad(d.phase).ravel()]))
        self.k = k
        self.disturbance = np.ascontiguousarray(np.stack(rows))
        self._register()

    def _register(self) -> None:
        row = np.array([self.model._address, self.n, self.ka, self.k,
                        self.dof.ctypes.data, self.actuator_ids.ctypes.data, self.bmat.ctypes.data,
                        self.hull.ctypes.data, self.disturbance.ctypes.data,
                        self.external_force.ctypes.data, self.current.ctypes.data,
                        self.ctrl_range.ctypes.data], dtype=np.int64)
        with _LOCK:
            slots = np.flatnonzero(_REGISTRY[:, _F_MODEL] == self.model._address)
            if slots.size == 0:
                slots = np.flatnonzero(_REGISTRY[:, _F_MODEL] == 0)
                if slots.size == 0:
                    raise RuntimeError(f"more than {_MAX_SLOTS} simulated models alive at once")
            _REGISTRY[slots[0]] = row
        if not hasattr(self, "_finalizer"):
            self._finalizer = weakref.finalize(self, _deregister, self.model._address)

    def close(self) -> None:
        self._finalizer()


def _deregister(model_addr: int) -> None:
    with _LOCK:
        _REGISTRY[_REGISTRY[:, _F_MODEL] == model_addr] = 0


