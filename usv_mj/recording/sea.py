"""The sea channels of a log: the wave components and the sea surface the physics uses.

A run with a ``waves`` disturbance logs

- ``/sea/components`` (JSON, schema ``usv_mj.SeaComponents``, one message at t = 0): every
  component of every sea, ``omega`` [rad/s], ``theta`` [rad] (direction travelled towards),
  ``phase`` [rad], ``amplitude`` [m], gravity ``g`` [m/s^2], the spectrum spec and the vessels
  the sea acts on. Floats are written with ``repr`` (17 digits), so they read back bit-exact and
  the log alone reproduces the elevation field of :class:`usv_mj.environment.waves.Waves`:

      zeta(t, x, y) = sum_j a_j cos(omega_j t - k_j (x cos theta_j + y sin theta_j) + phase_j),
      k_j = omega_j^2 / g.

- ``/sea/surface`` (``foxglove.SceneUpdate``, :data:`SURFACE_HZ`): the first sea's elevation on
  a :data:`SURFACE_POINTS` square grid around the fleet, one ``TriangleListPrimitive`` (entity
  ``sea``, frame ``world``, z up [m]) replacing the previous one; for Foxglove's 3D panel.

:class:`SeaComponents` evaluates the field on a rectilinear grid in separable form,
``Re(E_y diag(a e^{i(omega t + phase)}) E_x)`` with ``E_x = e^{-i k_x x}``: matrix products
instead of ``nx ny K`` cosines (a 49 x 49 grid of 250 components: ~0.5 ms with its factors cached,
~4 ms without, ~40 ms as cosines; ``bench/bench_sea.py``),
equal to ``Waves.elevation`` to ~1e-15 m (``tests/test_sea_surface.py`` measures it). The video
uses the same class, built from the components read back from the log.
"""
from __future__ import annotations

import functools
import json
import math
import struct
import time
from dataclasses import dataclass
from os import PathLike

import numpy as np

from usv_mj.environment.waves import MAX_COMPONENTS, Waves
from usv_mj.recording.poses import WORLD_FRAME, _varint, field_bytes

COMPONENTS_TOPIC = "/sea/components"
SURFACE_TOPIC = "/sea/surface"
COMPONENTS_SCHEMA_NAME = "usv_mj.SeaComponents"
SURFACE_HZ = 2.0          # /sea/surface messages per second of sim time
SURFACE_POINTS = 25       # grid points per axis (bounded: 576 vertices, 3456 indices a message)
SURFACE_MARGIN_WAVELENGTHS = 2.0  # sea around the fleet's bounding box, in peak wavelengths (>= 1 m)
SURFACE_RGBA = (0.15, 0.4, 0.6, 0.85)
_BLAS_ONE_THREAD = 1 << 18

_ARRAY = {"type": "array", "items": {"type": "number"}}
COMPONENTS_SCHEMA = {
    "title": COMPONENTS_SCHEMA_NAME,
    "description": "The wave components of every sea of the run: zeta(t, x, y) = sum_j a_j cos(omega_j t "
                   "- k_j (x cos theta_j + y sin theta_j) + phase_j), k_j = omega_j^2 / g (deep water; "
                   "world frame, z up, x towards y).",
    "type": "object",
    "properties": {
        "t": {"type": "number", "description": "sim time of the message [s] (0)"},
        "seas": {"type": "array", "items": {"type": "object", "properties": {
            "vessels": {"type": "array", "items": {"type": "string"}, "description": "vessels the sea acts on"},
            "g": {"type": "number", "description": "gravity [m/s^2] (k = omega^2 / g)"},
            "omega": {**_ARRAY, "description": "component frequencies [rad/s]"},
            "theta": {**_ARRAY, "description": "directions each component travels towards [rad], world"},
            "phase": {**_ARRAY, "description": "phases [rad]"},
            "amplitude": {**_ARRAY, "description": "amplitudes [m]"},
            "spectrum": {"type": "object", "description": "the sampled spec: kind (jonswap/pm), hs [m], "
                         "tp [s], gamma [-], direction [rad], spreading, s [-], n_frequencies, n_directions"},
        }}},
    },
}


@dataclass(frozen=True)
class SeaComponents:
    """One sea's components ``(K,)`` and gravity: the elevation field, evaluated on grids."""

    omega: np.ndarray
    theta: np.ndarray
    phase: np.ndarray
    amplitude: np.ndarray
    g: float
    spectrum: dict
    vessels: tuple[str, ...] = ()

    @classmethod
    def of(cls, waves: Waves, vessels=()) -> SeaComponents:
        """The components the physics model ``waves`` uses (copies)."""
        spectrum = {"kind": waves.spectrum.kind, "hs": waves.spectrum.hs, "tp": waves.spectrum.tp,
                    "gamma": waves.spectrum.gamma, "direction": waves.direction, "spreading": waves.spreading,
                    "s": waves.s, "n_frequencies": waves.n_frequencies, "n_directions": waves.n_directions}
        return cls(waves.omega.copy(), waves.theta.copy(), waves.phase.copy(), waves.amplitude.copy(),
                   float(waves.hulls[0].g), spectrum, tuple(vessels))

    def to_dict(self) -> dict:
        return {"vessels": list(self.vessels), "g": self.g, "omega": self.omega.tolist(),
                "theta": self.theta.tolist(), "phase": self.phase.tolist(),
                "amplitude": self.amplitude.tolist(), "spectrum": dict(self.spectrum)}

    @classmethod
    def from_dict(cls, d: dict) -> SeaComponents:
        arrays = [np.asarray(d[k], dtype=float) for k in ("omega", "theta", "phase", "amplitude")]
        g = float(d["g"])
        if (len({a.shape for a in arrays}) != 1 or arrays[0].ndim != 1 or arrays[0].size > MAX_COMPONENTS
                or not all(np.isfinite(a).all() for a in arrays) or not (math.isfinite(g) and g > 0)):
            raise ValueError(f"omega, theta, phase, amplitude must be equal-length lists of at most "
                             f"{MAX_COMPONENTS} finite numbers and g > 0")
        return cls(*arrays, g, dict(d.get("spectrum", {})), tuple(str(v) for v in d.get("vessels", ())))

    @property
    def hs(self) -> float:
        """The significant wave height of the components, 4 sqrt(sum a^2 / 2) [m]."""
        return 4.0 * float(np.sqrt(0.5 * np.sum(self.amplitude ** 2)))

    @property
    def peak_wavelength(self) -> float:
        """g T_p^2 / (2 pi) [m] of the spectrum's peak (deep water); of the median component
        if the spec has no ``tp``."""
        tp = self.spectrum.get("tp") or 2.0 * math.pi / float(np.median(self.omega))
        return self.g * float(tp) ** 2 / (2.0 * math.pi)

    def grid(self, t: float, xs: np.ndarray, ys: np.ndarray, origin=(0.0, 0.0)) -> np.ndarray:
        """zeta [m] ``(len(ys), len(xs))`` at time ``t`` [s] at the points ``(origin[0] + xs[i],
        origin[1] + ys[j])`` [m]: ``Re(E_y diag(A) E_x)``, ``E_x = e^{-i k_x xs}``, ``A = a e^{i(omega t
        - k_x x_0 - k_y y_0 + phase)}``, as real matrix products. The factors of ``xs`` and ``ys`` are
        cached, the origin is folded into ``A``: a grid that moves keeps them."""
        xs, ys = np.asarray(xs, dtype=float), np.asarray(ys, dtype=float)
        key = (xs.tobytes(), ys.tobytes())
        k = self.omega ** 2 / self.g
        kx, ky = k * np.cos(self.theta), k * np.sin(self.theta)
        cached = getattr(self, "_factors", None)  # (key, factors): one attribute, set at once
        if cached is None or cached[0] != key:
            px, py = np.multiply.outer(kx, xs), np.multiply.outer(ys, ky)   # (K, nx), (ny, K)
            cached = (key, (np.cos(px), np.sin(px), np.cos(py), np.sin(py)))
            object.__setattr__(self, "_factors", cached)
        cx, sx, cy, sy = cached[1]
        arg = self.omega * float(t) - kx * float(origin[0]) - ky * float(origin[1]) + self.phase
        ar, ai = self.amplitude * np.cos(arg), self.amplitude * np.sin(arg)
        # e^{-i k_y y} A e^{-i k_x x}: real part of (cy - i sy)(ar + i ai)(cx - i sx)
        br, bi = cy * ar + sy * ai, cy * ai - sy * ar     # E_y A, (ny, K)
        # Row blocks of <= 2^18 multiply-adds: OpenBLAS runs those on one thread; its threads on a
        # busy machine made one 65 x 250 x 65 product 10-50x slower than the whole of this.
        rows = max(1, _BLAS_ONE_THREAD // max(1, br.shape[1] * cx.shape[1]))
        out = np.empty((br.shape[0], cx.shape[1]))
        for i in range(0, br.shape[0], rows):
            out[i:i + rows] = br[i:i + rows] @ cx + bi[i:i + rows] @ sx
        return out

    def square(self, t: float, centre, step: float, points: int):
        """``(xs, ys, zeta)`` on the ``points`` x ``points`` grid of spacing ``step`` [m] centred
        on ``centre`` [m] (the factors are those of the offsets: cached while ``step`` holds)."""
        offsets = (np.arange(points) - (points - 1) / 2) * step
        c = np.asarray(centre, dtype=float)[:2]
        return c[0] + offsets, c[1] + offsets, self.grid(t, offsets, offsets, origin=c)


_SEEN: dict[tuple, SeaComponents] = {}  # the seas logged lately, by content: their grid factors and JSON kept
_SEEN_MAX = 8


def _seen(sea: SeaComponents) -> SeaComponents:
    """``sea``, or the equal sea logged before (whose grid factors and JSON are computed: a run
    repeated in one process, e.g. a benchmark's or a sweep's, pays them once)."""
    key = (sea.omega.tobytes(), sea.theta.tobytes(), sea.phase.tobytes(), sea.amplitude.tobytes(), sea.g,
           repr(sea.spectrum), sea.vessels)
    found = _SEEN.get(key)
    if found is None:
        while len(_SEEN) >= _SEEN_MAX:
            _SEEN.pop(next(iter(_SEEN)))
        found = _SEEN[key] = sea
    return found


def seas(sim) -> list[SeaComponents]:
    """The seas of a simulation: every :class:`Waves` among its environment's body forces."""
    names = list(sim.names)
    return [_seen(SeaComponents.of(model, [names[i] for i in index]))
            for model, index in getattr(sim.environment, "forces", ()) if isinstance(model, Waves)]


def _sea_json(sea: SeaComponents) -> str:
    text = getattr(sea, "_json", None)
    if text is None:
        text = json.dumps(sea.to_dict())
        object.__setattr__(sea, "_json", text)
    return text


def components_message(t: float, sea_list: list[SeaComponents]) -> bytes:
    """``json.dumps({"t": t, "seas": [s.to_dict() ...]})``, each sea's part dumped once per sea."""
    return ('{"t": ' + json.dumps(float(t)) + ', "seas": [' + ", ".join(_sea_json(s) for s in sea_list)
            + "]}").encode()


def read_components(path: str | PathLike) -> list[SeaComponents]:
    """The seas logged on ``/sea/components`` of the log ``path`` (``[]`` for a flat-sea run).

    The message is logged at t = 0, before the first state: the scan stops at the first later
    message. A message that is not a list of seas of finite, equal-length components (at most
    :data:`usv_mj.environment.waves.MAX_COMPONENTS` each) raises :class:`LogError`."""
    from usv_mj.recording.reader import LogError, Scan, messages  # noqa: PLC0415
    scan = Scan()
    for message in messages(path, scan):
        if message.log_time > 0:
            break
        channel = scan.channels.get(message.channel_id)
        if channel is not None and channel.topic == COMPONENTS_TOPIC:
            try:
                seas_ = [SeaComponents.from_dict(d) for d in json.loads(message.data)["seas"]]
            except (ValueError, KeyError, TypeError, RecursionError) as exc:
                raise LogError(f"{COMPONENTS_TOPIC}: not a list of seas ({type(exc).__name__}: {exc})") from None
            return seas_
    return []


def surface_grid(sea: SeaComponents, t: float, xy: np.ndarray, points: int = SURFACE_POINTS):
    """``(xs, ys, zeta)``: the square grid of ``points`` per axis covering the fleet ``xy`` ``(n, 2)``
    [m] with :data:`SURFACE_MARGIN_WAVELENGTHS` peak wavelengths around it (the spacing a power of
    two metres, the centre snapped to it, so the grid does not slide with the fleet), and its
    elevation. A lone hull in the storm scenario (T_p = 0.9 s): 6 m square, 0.25 m spacing."""
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    half = 0.5 * float(np.max(hi - lo)) + max(1.0, SURFACE_MARGIN_WAVELENGTHS * sea.peak_wavelength)
    step = 2.0 * half / (points - 1)
    step = 2.0 ** np.ceil(np.log2(step))  # a power of two: a fleet that spreads changes it rarely
    return sea.square(t, np.round(0.5 * (lo + hi) / step) * step, step, points)


@functools.lru_cache(maxsize=8)
def _grid_indices(nx: int, ny: int) -> bytes:
    """Two counter-clockwise (seen from +z) triangles per grid cell, vertex index = j nx + i."""
    i, j = np.meshgrid(np.arange(nx - 1), np.arange(ny - 1))
    v = (j * nx + i).ravel()
    tri = np.stack([v, v + 1, v + nx + 1, v, v + nx + 1, v + nx], axis=1)
    return tri.astype("<u4").tobytes()


_POINT = np.dtype([("tag", "u1"), ("len", "u1"), ("tx", "u1"), ("x", "<f8"), ("ty", "u1"), ("y", "<f8"),
                   ("tz", "u1"), ("z", "<f8")])


def surface_update(ns: int, xs: np.ndarray, ys: np.ndarray, zeta: np.ndarray) -> bytes:
    """The serialised ``SceneUpdate`` of one surface, packed by hand (25 x 25: 0.03 ms, against
    0.8 ms filling the message objects, measured once on this machine); tests decode it with the
    official foxglove classes."""
    X, Y = np.meshgrid(xs, ys)
    pts = np.zeros(X.size, dtype=_POINT)
    pts["tag"], pts["len"], pts["tx"], pts["ty"], pts["tz"] = 0x12, 27, 0x09, 0x11, 0x19
    pts["x"], pts["y"], pts["z"] = X.ravel(), Y.ravel(), zeta.ravel()
    color = b"".join(struct.pack("<Bd", 0x09 + 8 * i, c) for i, c in enumerate(SURFACE_RGBA))
    triangles = (field_bytes(1, field_bytes(2, b"\x21" + struct.pack("<d", 1.0)))  # pose: orientation w = 1
                 + pts.tobytes() + field_bytes(3, color) + field_bytes(5, _grid_indices(len(xs), len(ys))))
    sec, nsec = divmod(int(ns), 1_000_000_000)
    stamp = field_bytes(1, b"\x08" + _varint(sec) + b"\x10" + _varint(nsec))  # Timestamp{seconds, nanos}
    entity = (stamp + field_bytes(2, WORLD_FRAME.encode()) + field_bytes(3, b"sea")
              + field_bytes(12, triangles))
    return field_bytes(2, entity)


class SurfaceRecords:
    """A recorder that also logs ``/sea/surface`` every 1 / :data:`SURFACE_HZ` s of sim time, from
    the fleet positions of the states it passes on; everything else goes to ``recorder``."""

    def __init__(self, recorder, sea: SeaComponents):
        self._rec, self._sea, self._next = recorder, sea, 0  # the next surface's index, t = k / SURFACE_HZ
        self.surfaces, self.seconds = 0, 0.0  # written so far, and the wall time they took [s]

    def __getattr__(self, name):
        return getattr(self._rec, name)

    def write_state(self, t, record) -> None:
        self._rec.write_state(t, record)
        self._due(t, record["eta"])

    def write_block(self, t, fields) -> None:
        """:meth:`write_state` at each instant of ``t`` (m,), ``fields`` (m, n, k), in the same
        order: the states up to a surface's instant, that surface, and so on."""
        from usv_mj.fastloop_records import write_block
        start = 0
        for r in range(len(t)):
            if t[r] * SURFACE_HZ >= self._next - 1e-6:
                write_block(self._rec, t[start:r + 1], {k: v[start:r + 1] for k, v in fields.items()})
                self._due(float(t[r]), fields["eta"][r])
                start = r + 1
        if start < len(t):
            write_block(self._rec, t[start:], {k: v[start:] for k, v in fields.items()})

    def _due(self, t, eta) -> None:
        """Log the surface at ``t`` [s] if one is due, around the fleet positions ``eta`` (n, k)."""
        k = t * SURFACE_HZ
        if k >= self._next - 1e-6:  # sim time is a sum of steps: 2.9999999999 is t = 3
            self._next = int(np.floor(k + 1e-6)) + 1
            make = functools.partial(self._surface, t, np.array(eta, dtype=float))  # a copy
            later = getattr(type(self._rec), "write_scene_update_later", None)  # a Recorder's own (not a Tee's)
            if later is None:
                self._rec.write_scene_update(t, SURFACE_TOPIC, make())
            else:  # computed with the states' block, on the recorder's writer thread
                later(self._rec, t, SURFACE_TOPIC, make)

    def _surface(self, t: float, eta: np.ndarray) -> bytes:
        started = time.perf_counter()
        xs, ys, zeta = surface_grid(self._sea, t, eta.reshape(len(eta), -1)[:, :2])
        data = surface_update(int(round(t * 1e9)), xs, ys, zeta)
        self.surfaces += 1
        self.seconds += time.perf_counter() - started
        return data


def log_sea(recorder, sim):
    """Log ``/sea/components`` of ``sim``'s seas and return ``recorder`` wrapped to log
    ``/sea/surface`` of the first (``recorder`` itself on a flat sea, or if it cannot write them)."""
    found = seas(sim)
    if not found or not hasattr(recorder, "write_json"):
        return recorder
    recorder.write_json(0.0, COMPONENTS_TOPIC, components_message(0.0, found), COMPONENTS_SCHEMA_NAME,
                        json.dumps(COMPONENTS_SCHEMA).encode())
    return SurfaceRecords(recorder, found[0])
