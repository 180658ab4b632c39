"""Variants of the bundled paper scenarios that issue 12 measures, and their summaries.

A variant is the bundled scenario's TOML text edited in a few named places (no new file in
``scenarios/``), so it follows the bundled one when that changes:

* :func:`formation_text` -- `paper_fig13_15_formation`, optionally without its `tau_max` (the
  paper's law as printed, issue 12 item 1) and with other slot offsets.
* :func:`far_start_text` -- `paper_fig07_09_backstepping` (ftdo + ftfism on T_D1) from a far
  initial pose and with no disturbance (issue 12 item 2).

:func:`run_text` runs a text through ``scenario.load`` and ``sim.Simulation`` (the public path),
and :func:`formation_summary` / :func:`tracking_summary` reduce a result to plain numbers (peak
force and speed at the logging rate: log at the control rate for the loop's own peaks).
``scripts/measure_issue12.py`` prints them; ``tests/test_reproduction_claims.py`` pins them.
"""
from __future__ import annotations

import re
import tempfile
from pathlib import Path

import numpy as np

__all__ = ["formation_text", "far_start_text", "run_text", "formation_summary", "tracking_summary",
           "MIRRORED_OFFSETS", "TEN_METRE_OFFSETS"]

_SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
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


def formation_text(*, force_limit: bool = False, offsets=None, log_rate=None, duration=None) -> str:
    """`paper_fig13_15_formation.toml` without every `tau_max` unless ``force_limit``; ``offsets``
    {"usv1": (dx, dy), "usv2": ...} [m, world frame] replaces the custom slots."""
    text = (_SCENARIOS / "paper_fig13_15_formation.toml").read_text(encoding="utf-8")
    if not force_limit:
        text = _TAU_MAX.sub("", text)
        if "tau_max" in text:
            raise ValueError("reproduction: a tau_max survived the edit of paper_fig13_15_formation.toml")
    if offsets is not None:
        table = ", ".join(f"{k} = [{float(x)!r}, {float(y)!r}]" for k, (x, y) in offsets.items())
        text = _set(text, r"^offsets = .*$", f"offsets = {{ {table} }}")
    return _simulation(text, log_rate, duration)


def far_start_text(eta0=(100.0, -60.0, 0.0), *, log_rate=None, duration=25.0) -> str:
    """`paper_fig07_09_backstepping.toml` (ftdo + ftfism, T_D1) from ``eta0`` [m, m, rad], at
    rest, with its disturbance removed (the default kind ``none``)."""
    text = (_SCENARIOS / "paper_fig07_09_backstepping.toml").read_text(encoding="utf-8")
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
            "top_speed_component": np.abs(uv).max(axis=(0, 2)),  # (n,) max(|u|, |v|): the runaway test
            "peak_tau": np.abs(a["tau"]).max(0)}  # (n, 3) [N, N, N m]


def formation_summary(result) -> dict:
    """Status, per-vessel peaks (:func:`_peaks`), per-follower formation settling (5 cm) [s],
    final and RMS-after-`settle_after` formation errors [m], contacts and minimum separation."""
    from usv_mj.formation import formation_metrics
    from usv_mj.metrics import min_separation
    a, s = result.arrays, result.simulation
    sep, k = min_separation(a["eta"])
    fm = formation_metrics(result, settle_after=s.scenario.simulation["settle_after"])
    return {"status": result.status, "diverged_at": result.diverged.time if result.diverged else None,
            "t_end": float(a["t"][-1]), "names": list(s.names), **_peaks(a),
            "followers": fm["followers"], "collisions": list(s.contacts.events),
            "min_separation": sep, "min_separation_time": float(a["t"][k])}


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
