"""Leader-follower formations: the followers' references from the leader's (Li et al. 2023, sec. 3.3).

Follower i tracks a slot p_i = p_L + o_i(t) next to the leader L, where the offset o_i is

* ``frame = "world"`` (the paper: the triangle keeps its orientation): a constant world vector,
  so p_i' = p_L', p_i'' = p_L'';
* ``frame = "leader"``: o_i = R(psi_L) c_i with c_i fixed in the leader's heading frame (x ahead,
  y to port), so with S = [[0, -1], [1, 0]] and R' = psi_L' S R:

      p_i'  = p_L'  + psi_L' S R c_i
      p_i'' = p_L'' + (psi_L'' S - psi_L'^2 I) R c_i

Every follower's desired heading is the leader's. ``source = "reference"`` (the paper) takes
(p_L, psi_L) and their derivatives from the leader's reference; ``source = "measured"`` from the
leader's measured state through :class:`MeasuredLeader` (eta, eta' = R(psi) nu measured; eta''
a low-pass filtered estimate), which the simulation updates every control period.

Named shapes are laid out in the formation frame (x ahead, y to port, the leader at the origin)
with ``spacing`` the smallest distance between any two slots, the leader's included; with
``frame = "world"`` the formation frame is the leader's initial heading psi_L(0), held fixed.
``custom`` offsets are taken as given in the chosen frame (world [dx, dy], or [ahead, port]).
"""
from __future__ import annotations

import numpy as np

from usv_mj import hydrodynamics as hd

__all__ = ["SHAPES", "FRAMES", "SOURCES", "MAX_FOLLOWERS", "shape_offsets", "follower_offsets",
           "FormationReference", "MeasuredLeader", "Slot", "MeasuredSlot", "Formation", "build_formation",
           "build_references", "formation_error", "formation_metrics"]

SHAPES = ("triangle", "line_abreast", "column", "v", "diamond", "grid", "custom")
FRAMES = ("world", "leader")
SOURCES = ("reference", "measured")
MAX_FOLLOWERS = 100
_KEYS = {"leader", "shape", "spacing", "frame", "source", "offsets", "filter_time"}
_DEFAULT_FILTER_TIME = 0.05  # s; low-pass time constant of the measured leader's eta'' estimate
_MAX_EXTRAPOLATION = 1.0     # s; a measured leader not observed for this long is an error
_C45 = np.sqrt(0.5)


# --- shapes ---------------------------------------------------------------------------------

def _lattice(cells: np.ndarray, n: int) -> np.ndarray:
    """The first n cells (k, 2) after the leader's (row 0): nearest first, port before starboard."""
    cells = cells[np.any(np.abs(cells) > 1e-12, axis=1)]
    order = np.lexsort((-cells[:, 1], np.round(np.abs(cells[:, 1]), 9), np.round(-cells[:, 0], 9)))
    return cells[order[:n]]


def shape_offsets(shape: str, n_followers: int, spacing: float) -> np.ndarray:
    """Slots (n_followers, 2) [m] of a named shape in the formation frame (x ahead, y to port).

    The leader is at the origin and the nearest two slots (leader included) are ``spacing`` apart:

    * ``triangle``: rows behind the leader on an equilateral lattice (row r holds r + 1 slots,
      x = -r s sqrt(3)/2); two followers make the equilateral triangle of side s.
    * ``v``: two arms at 45 degrees behind the leader, s apart along each arm.
    * ``line_abreast``: abeam, alternately to port and starboard; ``column``: in line astern.
    * ``diamond``: a square lattice turned 45 degrees, the leader at the front vertex (three
      followers make the diamond of side s).
    * ``grid``: a square lattice behind the leader, ceil(sqrt(n + 1)) columns, the leader in the
      middle of the front row.
    """
    n, s = int(n_followers), float(spacing)
    if n < 0:
        raise ValueError(f"n_followers = {n_followers!r}: expected >= 0")
    if not (np.isfinite(s) and s > 0):
        raise ValueError(f"formation.spacing = {spacing!r}: expected a positive distance [m]")
    if n == 0:
        return np.zeros((0, 2))
    k = np.arange(1, n + 1)
    side = np.where(k % 2 == 1, 1.0, -1.0)  # alternate port / starboard
    rank = (k + 1) // 2
    if shape == "v":
        return s * _C45 * np.stack([-rank, side * rank], axis=1)
    if shape == "line_abreast":
        return s * np.stack([np.zeros(n), side * rank], axis=1)
    if shape == "column":
        return s * np.stack([-k, np.zeros(n)], axis=1).astype(float)
    rows = int(np.ceil(np.sqrt(2 * n + 2))) + 1
    if shape == "triangle":
        cells = [(-r * np.sqrt(0.75), r / 2 - j) for r in range(rows) for j in range(r + 1)]
        return s * _lattice(np.array(cells), n)
    side_len = int(np.ceil(np.sqrt(n + 1)))
    if shape == "diamond":
        ij = np.array([(i, j) for i in range(side_len) for j in range(side_len)], dtype=float)
        cells = np.stack([-(ij[:, 0] + ij[:, 1]) * _C45, (ij[:, 0] - ij[:, 1]) * _C45], axis=1)
        return s * _lattice(cells, n)
    if shape == "grid":
        centre = (side_len - 1) // 2
        cells = np.array([(-r, centre - c) for r in range(side_len) for c in range(side_len)], dtype=float)
        return s * _lattice(cells, n)
    raise ValueError(f"formation.shape = {shape!r}: expected one of {', '.join(SHAPES)}")


def follower_offsets(formation: dict, followers: list[str]) -> np.ndarray:
    """Offsets (k, 2) [m] of ``followers`` from the ``[formation]`` table, in its frame."""
    shape = formation.get("shape", "triangle")
    if shape == "custom":
        offsets = formation.get("offsets")
        if not isinstance(offsets, dict):
            raise ValueError(f"formation.offsets = {offsets!r}: expected a table {{ usv1 = [dx, dy], ... }} [m]")
        unknown = sorted(set(offsets) - set(followers))
        if unknown:
            raise ValueError(f"formation.offsets.{unknown[0]}: not a follower; expected one of {followers}")
        missing = [f for f in followers if f not in offsets]
        if missing:
            raise ValueError(f"formation.offsets: no offset for {missing[0]!r}; expected one [dx, dy] per follower")
        out = []
        for f in followers:
            o = offsets[f]
            if not (isinstance(o, list) and len(o) == 2 and all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                                                 and np.isfinite(x) for x in o)):
                raise ValueError(f"formation.offsets.{f} = {o!r}: expected [dx, dy], two finite numbers [m]")
            out.append(o)
        return np.array(out, dtype=float).reshape(len(followers), 2)
    if "offsets" in formation:
        raise ValueError(f"formation.offsets: only used with shape = 'custom' (shape = {shape!r})")
    spacing = formation.get("spacing", 5.0)
    if isinstance(spacing, bool) or not isinstance(spacing, (int, float)):
        raise ValueError(f"formation.spacing = {spacing!r}: expected a positive distance [m]")
    return shape_offsets(shape, len(followers), spacing)


def _rotate(psi, xy):
    """R(psi) xy for xy (..., 2) and psi broadcasting against xy.shape[:-1]."""
    c, s = np.cos(psi), np.sin(psi)
    return np.stack([c * xy[..., 0] - s * xy[..., 1], s * xy[..., 0] + c * xy[..., 1]], -1)


# --- references -----------------------------------------------------------------------------

class FormationReference:
    """The slots of k followers as one vectorized reference: ``sample(t)`` has shape
    ``np.shape(t) + (k, 3, 3)`` (per follower rows eta_d, eta_d', eta_d''; columns x, y, psi).

    ``leader``: anything with ``sample(t) -> np.shape(t) + (3, 3)`` (a guidance reference or a
    :class:`MeasuredLeader`); ``offsets`` (k, 2) [m] world vectors (``frame = "world"``) or
    leader-frame [ahead, port] (``frame = "leader"``). See the module docstring for the maths.
    """

    def __init__(self, leader, offsets, frame: str = "world"):
        if frame not in FRAMES:
            raise ValueError(f"formation.frame = {frame!r}: expected one of {', '.join(FRAMES)}")
        self.leader, self.frame = leader, frame
        self.offsets = np.asarray(offsets, dtype=float).reshape(-1, 2)
        # sim.py samples precomputable references in blocks ahead of time; a measured leader is not
        self.precomputable = not isinstance(leader, MeasuredLeader)
        self._cache_t, self._cache = None, None

    def __len__(self) -> int:
        return len(self.offsets)

    def observe(self, *args, **kwargs) -> None:
        """Pass the fleet's measured state on to a measured leader (no-op otherwise)."""
        if isinstance(self.leader, MeasuredLeader):
            self.leader.observe(*args, **kwargs)
            self._cache_t = None

    def reset(self) -> None:
        if isinstance(self.leader, MeasuredLeader):
            self.leader.reset()
        self._cache_t = None

    def sample_cached(self, t) -> np.ndarray:
        """:meth:`sample`, reusing the last result when ``t`` is the same (for :class:`Slot`)."""
        t = np.asarray(t, dtype=float)
        last = self._cache_t
        if last is None or last.shape != t.shape or not np.array_equal(last, t):
            self._cache, self._cache_t = self.sample(t), t.copy()
        return self._cache

    def sample(self, t) -> np.ndarray:
        lead = np.asarray(self.leader.sample(t), dtype=float)   # (..., 3, 3)
        out = np.repeat(lead[..., None, :, :], len(self.offsets), axis=-3)  # (..., k, 3, 3)
        if self.frame == "world":
            out[..., 0, :2] += self.offsets
            return out
        psi, r, r_dot = lead[..., 0, 2], lead[..., 1, 2], lead[..., 2, 2]
        ro = _rotate(psi[..., None], self.offsets)              # R c, (..., k, 2)
        sro = np.stack([-ro[..., 1], ro[..., 0]], -1)           # S R c
        out[..., 0, :2] += ro
        out[..., 1, :2] += r[..., None, None] * sro
        out[..., 2, :2] += r_dot[..., None, None] * sro - (r * r)[..., None, None] * ro
        return out


class MeasuredLeader:
    """The leader's measured pose as a reference (``source = "measured"``).

    :meth:`observe` is called once per control period with the fleet's measured state; it keeps
    eta_L, eta_L' = R(psi_L) nu_L and an estimate a_L of eta_L'', low-pass filtered with time
    constant ``filter_time`` T_f [s] (a' = (a_raw - a)/T_f, discretised exactly). a_raw is the
    model-based R M^-1 tau + Delta_hat when the caller passes ``tau`` and ``delta_hat`` (the
    observer's plant, observers.py), else the backward difference of eta_L'.
    :meth:`sample` extrapolates at constant a_L from the last observation t_k:

        eta(t) = eta_k + eta_k' (t - t_k) + a_L (t - t_k)^2 / 2,  eta'(t) = eta_k' + a_L (t - t_k)

    so the slot is continuous within a period. Sampling more than 1 s past the last observation
    (or past t = 1 s before any) raises: the simulation is not feeding the leader's state (see
    docs/formation.md, hooks).
    """

    def __init__(self, index: int, eta0, nu0, *, mass=None, filter_time: float = _DEFAULT_FILTER_TIME):
        if not (np.isfinite(filter_time) and filter_time > 0):
            raise ValueError(f"formation.filter_time = {filter_time!r}: expected a positive time constant [s]")
        self.index, self.filter_time = int(index), float(filter_time)
        self.mass_inv = None if mass is None else np.linalg.inv(np.asarray(mass, dtype=float))
        self._eta0 = np.asarray(eta0, dtype=float).copy()
        self._nu0 = np.asarray(nu0, dtype=float).copy()
        self.reset()

    def reset(self) -> None:
        self.t = 0.0
        self.eta = self._eta0.copy()
        self.eta_dot = hd.rotation(self.eta[2]) @ self._nu0
        self.eta_ddot = np.zeros(3)
        self._observed = False

    def observe(self, t: float, eta: np.ndarray, nu: np.ndarray, tau: np.ndarray | None = None,
                delta_hat: np.ndarray | None = None) -> None:
        """Take the leader's row of the fleet's measured ``eta``, ``nu`` (n, 3) at time t [s];
        ``tau`` (n, 3) [N, N, N m] applied and ``delta_hat`` (n, 3) observer estimates, optional."""
        i = self.index
        eta_i = np.array(eta[i], dtype=float)
        eta_dot = hd.rotation(eta_i[2]) @ np.asarray(nu[i], dtype=float)
        dt = float(t) - self.t
        if tau is not None and delta_hat is not None and self.mass_inv is not None:
            raw = hd.rotation(eta_i[2]) @ (self.mass_inv @ np.asarray(tau[i], dtype=float)) + delta_hat[i]
        elif self._observed and dt > 0:
            raw = (eta_dot - self.eta_dot) / dt
        else:
            raw = self.eta_ddot
        if self._observed and dt > 0:
            self.eta_ddot = raw + (self.eta_ddot - raw) * np.exp(-dt / self.filter_time)
        self.t, self.eta, self.eta_dot, self._observed = float(t), eta_i, eta_dot, True

    def sample(self, t) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        if np.any(t - self.t > _MAX_EXTRAPOLATION):
            raise RuntimeError(
                f"formation.source = 'measured': the leader was last observed at t = {self.t:.3f} s and is "
                f"sampled at t = {float(np.max(t)):.3f} s; the simulation must call observe() every control "
                f"period (docs/formation.md)")
        h = (t - self.t)[..., None]
        eta = self.eta + self.eta_dot * h + 0.5 * self.eta_ddot * h * h
        eta_dot = self.eta_dot + self.eta_ddot * h
        eta_ddot = np.broadcast_to(self.eta_ddot, eta.shape)
        return np.stack([eta, eta_dot, eta_ddot], -2)


# --- scenario -> formation ------------------------------------------------------------------

class Formation:
    """A scenario's formation: leader index, follower indices, the slots' reference and offsets.

    ``world_offsets`` is True when ``offsets`` are world vectors (frame ``"world"``), False when
    they are leader-frame [ahead, port] (frame ``"leader"``).
    """

    def __init__(self, leader: int, followers: np.ndarray, reference: FormationReference, source: str):
        self.leader, self.followers, self.reference, self.source = leader, followers, reference, source

    @property
    def frame(self) -> str:
        return self.reference.frame

    @property
    def offsets(self) -> np.ndarray:
        return self.reference.offsets


def build_formation(scenario, make_reference) -> Formation | None:
    """The :class:`Formation` of ``scenario.formation`` (None without one); followers are the
    vessels other than the leader that have no ``reference`` of their own."""
    formation = scenario.formation
    if formation is None:
        return None
    unknown = sorted(set(formation) - _KEYS)
    if unknown:
        raise ValueError(f"formation.{unknown[0]}: unknown key; expected one of {', '.join(sorted(_KEYS))}")
    names = scenario.vessel_names
    if formation.get("leader") not in names:
        raise ValueError(f"formation.leader = {formation.get('leader')!r}: expected one of the vessel names {names}")
    leader = names.index(formation["leader"])
    lead = scenario.vessels[leader]
    if lead["reference"] is None:
        raise ValueError(f"formation.leader = {formation['leader']!r}: the leader needs a reference")
    followers = np.array([i for i, v in enumerate(scenario.vessels) if i != leader and v["reference"] is None], int)
    if len(followers) > MAX_FOLLOWERS:
        raise ValueError(f"formation: {len(followers)} followers; expected at most {MAX_FOLLOWERS}")
    frame, source = formation.get("frame", "world"), formation.get("source", "reference")
    if frame not in FRAMES:
        raise ValueError(f"formation.frame = {frame!r}: expected one of {', '.join(FRAMES)}")
    if source not in SOURCES:
        raise ValueError(f"formation.source = {source!r}: expected one of {', '.join(SOURCES)}")
    offsets = follower_offsets(formation, [names[i] for i in followers])
    if source == "reference":
        base = make_reference(lead["reference"])
        psi0 = float(np.asarray(base.sample(0.0))[0, 2])
    else:
        mass = hd.mass_matrix(hd.FleetParams((scenario.hull_params(lead),)))[0]
        base = MeasuredLeader(leader, lead["eta0"], lead["nu0"], mass=mass,
                              filter_time=formation.get("filter_time", _DEFAULT_FILTER_TIME))
        psi0 = float(lead["eta0"][2])
    if frame == "world" and formation.get("shape", "triangle") != "custom":
        offsets = _rotate(np.asarray(psi0), offsets)  # named shapes face the leader's initial heading
    return Formation(leader, followers, FormationReference(base, offsets, frame), source)


class Slot:
    """Follower j of a :class:`FormationReference` as a one-vessel reference (``sample(t)`` is
    ``np.shape(t) + (3, 3)``). The slots of a formation share one vectorized evaluation per t."""

    def __init__(self, formation: FormationReference, j: int):
        self.formation, self.j = formation, int(j)
        self.precomputable = formation.precomputable

    def sample(self, t) -> np.ndarray:
        return self.formation.sample_cached(t)[..., self.j, :, :]


class MeasuredSlot(Slot):
    """The first slot of a measured-leader formation: the one that forwards :meth:`observe`."""

    def observe(self, t, eta, nu, tau=None, delta_hat=None) -> None:
        """Called by the simulation once per control period, before the references are sampled,
        with the fleet's measured ``eta``, ``nu`` (n, 3) and optionally the applied ``tau`` and the
        observers' ``delta_hat`` (n, 3)."""
        self.formation.observe(t, eta, nu, tau, delta_hat)

    def reset(self) -> None:
        self.formation.reset()


def build_references(scenario, make_reference) -> list[tuple[object, np.ndarray]]:
    """(reference, vessel indices) pairs, one per vessel: its own reference, or its formation
    :class:`Slot` (one per follower, sharing one vectorized :class:`FormationReference`)."""
    formation = build_formation(scenario, make_reference)
    pairs = [(make_reference(v["reference"]), np.array([i]))
             for i, v in enumerate(scenario.vessels) if v["reference"] is not None]
    if formation is not None:
        for j, i in enumerate(formation.followers):
            cls = MeasuredSlot if (j == 0 and formation.source == "measured") else Slot
            pairs.append((cls(formation.reference, j), np.array([i])))
    return pairs


# --- metrics --------------------------------------------------------------------------------

def formation_error(eta: np.ndarray, formation: Formation) -> np.ndarray:
    """|p_i - (p_L + o_i)| [m], shape (T, k): each follower against the leader's ACTUAL position
    (and, with ``frame = "leader"``, actual heading), not against its reference slot.
    ``eta`` (T, n, 3) logged poses."""
    eta = np.asarray(eta, dtype=float)
    lead = eta[:, formation.leader]
    offsets = formation.offsets
    slot_offsets = (np.broadcast_to(offsets, (len(eta),) + offsets.shape) if formation.frame == "world"
                    else _rotate(lead[:, 2:3], offsets))
    slots = lead[:, None, :2] + slot_offsets
    return np.linalg.norm(eta[:, formation.followers, :2] - slots, axis=-1)


def formation_metrics(result, *, settle_after: float, band: float | None = None) -> dict | None:
    """Per follower: RMS formation error after ``settle_after`` [m], its settling time to
    ``band`` [m] (default analysis.SETTLING_BAND) [s] and final value [m]; None without a
    formation. ``result``: a :class:`usv_mj.sim.RunResult`."""
    from usv_mj.analysis import SETTLING_BAND, settling_time
    sim = result.simulation
    from usv_mj.guidance import make_reference
    formation = build_formation(sim.scenario, make_reference)
    if formation is None:
        return None
    t, eta = result.arrays["t"], result.arrays["eta"]
    err = formation_error(eta, formation)
    late = t >= settle_after
    rms = np.sqrt(np.mean(err[late] ** 2, axis=0)) if late.any() else np.full(err.shape[1], np.nan)
    settle = settling_time(t, err, SETTLING_BAND if band is None else band)
    out = {}
    for j, i in enumerate(formation.followers):
        out[sim.names[i]] = {"formation_rms_error": _finite(rms[j]), "formation_settling_time": _finite(settle[j]),
                             "formation_final_error": _finite(err[-1, j]) if len(err) else None}
    return {"leader": sim.names[formation.leader], "frame": formation.frame, "source": formation.source,
            "followers": out}


def _finite(x):
    x = float(x)
    return x if np.isfinite(x) else None
