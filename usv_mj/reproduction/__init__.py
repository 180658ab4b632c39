"""Variants of the bundled paper scenarios that issue 12 measures, and their summaries.

A variant is the bundled scenario's TOML text edited in a few named places (no new file in
``scenarios/``), so it follows the bundled one when that changes:

* :func:`formation_text` -- `paper_fig13_15_formation` (the paper's law as printed, no force
  limit, issue 12 item 1) or its saturated variant, optionally with other slot offsets.
* :func:`far_start_text` -- `paper_fig07_09_backstepping` (ftdo + ftfism on T_D1) from a far
  initial pose and with no disturbance (issue 12 item 2).

:func:`run_text` runs a text through ``scenario.load`` and ``sim.Simulation`` (the public path),
and :func:`formation_summary` / :func:`tracking_summary` reduce a result to plain numbers (peak
force and speed at the logging rate: log at the control rate for the loop's own peaks).
:func:`eq16_track` tests a reading of the paper (issue 12 item 6): T_D1/T_D2 as the input tau_d
of eq. 16's desired-trajectory model rather than as eta_d itself.
``scripts/measure_issue12.py`` prints them; ``tests/test_reproduction_claims.py`` pins them.
"""
from __future__ import annotations

import re
import tempfile
from pathlib import Path

import numpy as np

__all__ = ["formation_text", "far_start_text", "run_text", "formation_summary", "tracking_summary",
           "eq16_track", "MIRRORED_OFFSETS", "TEN_METRE_OFFSETS"]

from usv_mj.scenario import SCENARIOS_DIR as _SCENARIOS  # noqa: E402  (wheel or source checkout)
_TAU_MAX = re.compile(r",\s*tau_max\s*=\s*\[[^\]]*\]")
# docs/formation.md: side-5 m triangle, usv1 to starboard; mirrored (usv1 to port); side 10 m.
MIRRORED_OFFSETS = {"usv1": (-2.5, -4.330127), "usv2": (2.5, -4.330127)}
TEN_METRE_OFFSETS = {"usv1": (5.0, -8.660254), "usv2": (-5.0, -8.660254)}


def _set(text: str, pattern: str, new: str) -> str:
    out, count = re.subn(pattern, new, text, flags=re.M)
    if count == 0:
        raise ValueError(f"reproduction: {pattern!r} not found in the scenario text")
    return out


def _simulation(text: str, log_rate=None, duration=None) -> str:
    if log_rate is not None:
        text = _set(text, r"^log_rate = [0-9.eE+-]+", f"log_rate = {float(log_rate)!r}")
    if duration is not None:
        text = _set(text, r"^duration = [0-9.eE+-]+", f"duration = {float(duration)!r}")
    return text


def formation_text(*, tau_max=None, anti_windup=None, offsets=None, log_rate=None, duration=None) -> str:
    """`paper_fig13_15_formation.toml` (the paper's law: no `tau_max`, ``None``), its saturated
    variant `paper_fig13_15_formation_saturated.toml` (``"bundled"``: 1000 N, 1000 N, 200 N m) or
    every vessel limited to ``(X, Y, N)`` [N, N, N m];
    ``anti_windup`` (e.g. ``"conditional"``) set on every FTFISM; ``offsets`` {"usv1": (dx, dy),
    "usv2": ...} [m, world frame] replaces the custom slots."""
    bundled = "paper_fig13_15_formation" + ("_saturated" if tau_max == "bundled" else "")
    text = (_SCENARIOS / f"{bundled}.toml").read_text(encoding="utf-8")
    if tau_max != "bundled":
        text = _TAU_MAX.sub("", text)
        if "tau_max" in text:
            raise ValueError("reproduction: a tau_max survived the edit of paper_fig13_15_formation.toml")
        if tau_max is not None:
            limit = ", ".join(repr(float(v)) for v in tau_max)
            text = _set(text, r'(controller = \{ kind = "ftfism")', rf"\1, tau_max = [{limit}]")
    if anti_windup is not None:
        text = _set(text, r'(controller = \{ kind = "ftfism")', rf'\1, anti_windup = "{anti_windup}"')
    if offsets is not None:
        table = ", ".join(f"{k} = [{float(x)!r}, {float(y)!r}]" for k, (x, y) in offsets.items())
        text = _set(text, r"^offsets = .*$", f"offsets = {{ {table} }}")
    return _simulation(text, log_rate, duration)


def far_start_text(eta0=(100.0, -60.0, 0.0), *, log_rate=None, duration=25.0, max_speed=None) -> str:
    """`paper_fig07_09_backstepping.toml` (ftdo + ftfism, T_D1) from ``eta0`` [m, m, rad], at
    rest, with its disturbance removed (the default kind ``none``); ``max_speed`` [m/s] sets
    ``[simulation] max_speed`` (stop the run above it)."""
    text = (_SCENARIOS / "paper_fig07_09_backstepping.toml").read_text(encoding="utf-8")
    if max_speed is not None:
        text = _set(text, r"^\[simulation\]\n", f"[simulation]\nmax_speed = {float(max_speed)!r}\n")
    text = _set(text, r"^eta0 = .*$", "eta0 = [" + ", ".join(repr(float(v)) for v in eta0) + "]")
    text = _set(text, r"^disturbance = .*\n", "")
    return _simulation(text, log_rate, duration)


def run_text(text: str):
    """``sim.Simulation(scenario.load(tmp)).run()`` of a scenario text -> ``RunResult``."""
    from usv_mj import scenario, sim
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "variant.toml"
        path.write_text(text, encoding="utf-8")
        return sim.Simulation(scenario.load(path)).run()


def _peaks(a) -> dict:
    uv = a["nu"][:, :, :2]
    return {"top_speed": np.linalg.norm(uv, axis=-1).max(0),  # (n,) |[u, v]| [m/s]
            "top_speed_component": np.abs(uv).max(axis=(0, 2)),  # (n,) max(|u|, |v|) [m/s]
            "peak_tau": np.abs(a["tau"]).max(0)}  # (n, 3) [N, N, N m]


def formation_summary(result) -> dict:
    """Status, per-vessel peaks (:func:`_peaks`), per-follower formation settling (5 cm) [s],
    final and RMS-after-`settle_after` formation errors [m], contacts and minimum separation."""
    from usv_mj.formation_metrics import formation_metrics
    from usv_mj.metrics import min_separation
    a, s = result.arrays, result.simulation
    sep, k = min_separation(a["eta"])
    fm = formation_metrics(result, s.formation, settle_after=s.scenario.simulation.settle_after)
    return {"status": result.status, "diverged_at": result.diverged.time if result.diverged else None,
            "t_end": float(a["t"][-1]), "names": list(s.names), **_peaks(a),
            "followers": fm["followers"], "collisions": list(s.contacts.events),
            "min_separation": sep, "min_separation_time": float(a["t"][k]),
            "delta_gap": _delta_gap(a, [i for i, v in enumerate(s.names) if v in fm["followers"]])}


def _delta_gap(a, followers, edges=(0.0, 5.0, 10.0)) -> dict:
    """Sec. 3.3 assumes Delta_1 = Delta_2: max over follower pairs of |Delta_i - Delta_j| [m/s^2]
    per time window [edges[k], edges[k + 1]) (the last to the end), keyed by the window."""
    t, d = a["t"], a["delta"]
    gap = np.zeros(len(t))
    for x, i in enumerate(followers):
        for j in followers[x + 1:]:
            gap = np.maximum(gap, np.linalg.norm(d[:, i] - d[:, j], axis=-1))
    bounds = [*edges, np.inf]
    return {(lo, hi): float(gap[(t >= lo) & (t < hi)].max()) for lo, hi in zip(bounds[:-1], bounds[1:])
            if np.any((t >= lo) & (t < hi))}


def tracking_summary(result, times=(10.0, 25.0)) -> dict:
    """Status, vessel 0's position error |p - p_d| [m] at t = 0 and at ``times`` (nan past the
    end), and the peaks (:func:`_peaks`)."""
    a = result.arrays
    t = a["t"]
    e = np.linalg.norm(a["eta"][:, 0, :2] - a["eta_d"][:, 0, :2], axis=-1)
    at = {}
    for when in times:
        k = int(np.searchsorted(t, when - 1e-9))
        at[when] = float(e[k]) if k < len(t) and abs(t[k] - when) < 1e-6 else float("nan")
    speed = np.linalg.norm(a["nu"][:, 0, :2], axis=-1)
    return {"status": result.status, "diverged_at": result.diverged.time if result.diverged else None,
            "t_end": float(t[-1]), "error0": float(e[0]), "error_at": at,
            "top_speed_time": float(t[np.argmax(speed)]), **_peaks(a)}


def eq16_track(reference, eta_d0, *, zero_sway=False, t_end=80.0, params=None) -> dict:
    """Eq. 16, eta_d' = R(psi_d) nu_d, M nu_d' + C(nu_d) nu_d + D(nu_d) nu_d = tau_d, driven by
    tau_d(t) = ``reference.sample(t)[0]`` read as [X, Y, N] (sway zeroed if ``zero_sway``: the
    printed tau_d = [tau_d1, 0, tau_d3]), from eta_d0 at rest (Tables 5/6: nu_d(0) = 0), with
    CyberShip II as M_d, C, D (the paper names no other). Returns the peak |nu_d| per axis,
    eta_d(t_end) and the x, y extent of the path [m]."""
    from scipy.integrate import solve_ivp
    from usv_mj.hydrodynamics import dynamics
    from usv_mj.vessels import get
    p = get("cybership2").hull if params is None else params

    def rate(t, x):
        tau = np.array(reference.sample(t)[0], dtype=float)
        if zero_sway:
            tau[1] = 0.0
        return dynamics(t, x, tau, p)

    sol = solve_ivp(rate, (0.0, t_end), np.r_[np.asarray(eta_d0, float), 0.0, 0.0, 0.0],
                    max_step=0.01, rtol=1e-8, atol=1e-10)
    x = sol.y
    return {"peak_nu": np.abs(x[3:6]).max(axis=1), "eta_end": x[:3, -1],
            "x_range": (float(x[0].min()), float(x[0].max())), "y_range": (float(x[1].min()), float(x[1].max()))}
