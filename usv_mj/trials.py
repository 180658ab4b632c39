"""Standard manoeuvring trials of any registered vessel (IMO MSC.137(76); Fossen 2021, sec. 7.x).

Each trial is one simulation of the vessel on its own thrusters (allocation, no propeller lag:
the thrust follows the command) under the steering program of
:class:`usv_mj.controllers.maneuver.Maneuver`, from the steady approach speed u_0 that the surge
force X_0 holds (X_0 = ``thrust_fraction`` of the largest surge force the layout gives with no
yaw moment). The steering input is a yaw moment N by the thrusters (differential thrust on a
twin-screw hull); "hard over" N_35 is the largest N the layout gives together with X_0, and a
steering angle delta [deg] means N = (delta / 35) N_35 (35 deg: the conventional hard-over
rudder angle), so "10/10 zig-zag" is N = (10/35) N_35 reversed at +-10 deg of heading change.

Quantities (L the vessel's length, V = u_0): turning circle at hard over -- advance and transfer
at 90 deg heading change, tactical diameter (transfer at 180 deg), steady turning radius U / r
and speed loss 1 - U / u_0 after 360 deg; zig-zag -- initial turning time (to the first reversal),
first and second overshoot; stopping -- track reach of a coasting stop (to U < 0.05 u_0) and of a
crash stop (full astern, to u = 0); pull-out -- the yaw rate left 60 s after hard over is released;
spiral (Dieudonne, run both ways) -- one continuous run from hard over to port down to hard over to
starboard and back, ``SPIRAL_HOLD`` s at each steering angle of ``SPIRAL_DEG`` (one run per branch,
the steering moment stepped by the program's ``yaw_schedule``), the yaw rate at the end of each hold: on a directionally unstable hull the
two branches differ (the hysteresis loop); the steady-turn curve N(r) (what Bech's reverse spiral
measures, unstable branch included), solved from the hull's steady surge-sway-yaw equations at X_0,
gives the loop's exact width (:func:`steady_turn_curve`); the straight course's sway-yaw eigenvalue
(directional stability).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import brentq

from usv_mj import hydrodynamics as hd
from usv_mj import recording, scenario as scenario_mod, vessels
from usv_mj import trials_forces as forces
from usv_mj.guidance import reference_tracks
from usv_mj.sim import Simulation
from usv_mj.trials_stability import (HARD_OVER_DEG, course_eigenvalue, separatrix_rate, spiral_loop,
                                     steady_rate_guess, steady_turn_curve)

__all__ = ["TrialSetup", "setup", "scenario_text", "run_trial", "turning_quantities", "zigzag_quantities",
           "run_all", "IMO", "imo_criteria", "SPIRAL_DEG", "steady_turn_curve", "spiral_loop", "separatrix_rate"]

SPIRAL_DEG = (35.0, 25.0, 15.0, 10.0, 5.0, 2.0, 0.0, -2.0, -5.0, -10.0, -15.0, -25.0, -35.0)
SPIRAL_HOLD = 40.0   # s at each steering angle of the spiral
_TIMESTEP, _CONTROL_HZ, _LOG_HZ = 0.002, 50.0, 50.0


@dataclass(frozen=True)
class TrialSetup:
    """The vessel, its thruster layout and the trial's forces: X_0 [N], N_35 [N m], X_astern [N],
    the approach speed u_0 [m/s] and the length L [m]; ``dynamics`` the vessel model, ``approach``
    [s] the straight run at X_0 from rest before each trial (6-DOF: the hull settles to its trim;
    planar hulls start at u_0, 0 s), ``hold`` [s] per spiral step, ``stop_duration`` [s]."""

    vessel: str
    layout: str
    surge_force: float
    hard_over: float
    astern_force: float
    speed: float
    length: float
    dynamics: str = "planar_3dof"
    approach: float = 0.0
    hold: float = SPIRAL_HOLD
    stop_duration: float = 120.0

    def steering(self) -> str:
        """The steering input named for the report."""
        what = "the two propellers" if self.dynamics != "planar_3dof" else f"the '{self.layout}' thrusters"
        return (f"yaw moment by differential thrust of {what}; hard over (35 deg "
                f"equivalent) N_35 = {self.hard_over:.4g} N m at X_0 = {self.surge_force:.4g} N")


def setup(name: str, layout: str | None = None, thrust_fraction: float = 0.5) -> TrialSetup:
    definition = vessels.get(name)
    planar = definition.dynamics == "planar_3dof"
    layout_name = (layout or definition.default_layout) if planar else "propellers"
    feasible = forces.feasibility(definition, layout_name if planar else None)
    x0 = thrust_fraction * forces.largest(feasible, [1.0, 0.0, 0.0])
    hard = forces.hard_over(feasible, x0)
    astern = -forces.largest(feasible, [-1.0, 0.0, 0.0])
    if not planar:
        return _setup6(TrialSetup(name, layout_name, x0, hard, astern, 0.0, definition.geometry.length,
                                  definition.dynamics, _APPROACH6, _HOLD6, _STOP6))
    hull = definition.hull

    def surge(u):
        return x0 - (hd.damping(hull, np.array([u, 0.0, 0.0])) @ np.array([u, 0.0, 0.0]))[0]
    return TrialSetup(name, layout_name, x0, hard, astern, brentq(surge, 0.0, 20.0, xtol=1e-14),
                      definition.geometry.length)


_APPROACH6, _HOLD6, _STOP6 = 20.0, 20.0, 40.0   # s: a 6-DOF hull's approach, spiral step, stop run


def _setup6(s: TrialSetup) -> TrialSetup:
    """u_0 of a 6-DOF hull: the surge speed at the end of its approach (a straight run at X_0)."""
    a = run_trial(s, 0.0)
    return dataclasses.replace(s, speed=float(a["nu"][-1, 0]))


def scenario_text(s: TrialSetup, duration: float, nu0=None, **program) -> str:
    """A scenario of the trial: the vessel at u_0 (or ``nu0``) on its thrusters under the steering
    program; a 6-DOF vessel from rest on its propellers, the program's times shifted by the approach."""
    if s.dynamics != "planar_3dof":
        return _scenario_text6(s, duration, **program)
    nu0 = [s.speed, 0.0, 0.0] if nu0 is None else [float(v) for v in nu0]
    fields = _program(s, program)
    return f"""name = "trial"
[simulation]
duration = {float(duration)!r}
timestep = {_TIMESTEP}
control_rate = {_CONTROL_HZ}
log_rate = {_LOG_HZ}
[[vessels]]
name = "usv0"
model = "{s.vessel}"
nu0 = [{nu0[0]!r}, {nu0[1]!r}, {nu0[2]!r}]
reference = {{ kind = "line", speed = {s.speed!r} }}
actuators = {{ kind = "thrusters", layout = "{s.layout}", dynamics = false }}
controller = {{ kind = "maneuver", surge_force = {s.surge_force!r}, {fields} }}
"""


def _program(s: TrialSetup, program: dict) -> str:
    """The maneuver's keys as TOML, its times after the approach."""
    out = []
    for k, v in program.items():
        if v is None:
            continue
        if k == "yaw_schedule":
            out.append(f"{k} = [{', '.join(f'[{float(t) + s.approach!r}, {float(n)!r}]' for t, n in v)}]")
        else:
            out.append(f"{k} = {float(v) + (s.approach if k.endswith('_time') else 0.0)!r}")
    if s.approach and "steer_time" not in program:
        out.append(f"steer_time = {s.approach!r}")
    return ", ".join(out)


def _scenario_text6(s: TrialSetup, duration: float, **program) -> str:
    return f"""name = "trial"
[simulation]
duration = {float(duration) + s.approach!r}
timestep = {_TIMESTEP}
control_rate = {_CONTROL_HZ}
log_rate = {_LOG_HZ}
settle_after = 0.0
[[vessels]]
name = "usv0"
model = "{s.vessel}"
actuators = {{ kind = "propellers" }}
controller = {{ kind = "maneuver", surge_force = {s.surge_force!r}, {_program(s, program)} }}
"""


def run_trial(s: TrialSetup, duration: float, log: Path | None = None, results=None, nu0=None, **program) -> dict:
    """One trial's arrays: t (T,), eta (T, 3), nu (T, 3), tau (T, 3), ctrl (T, k); logged to
    ``log`` (MCAP) with ``results(arrays) -> dict`` as the event ``/trials/results``."""
    sim = Simulation(scenario_mod.parse(scenario_text(s, duration, nu0, **program), f"trial of {s.vessel}"))
    if log is None:
        arrays = _arrays(sim.run(), s.approach)
        return arrays | {"results": results(arrays) if results else {}}
    with recording.Recorder(log, vessels=sim.names, scenario_text=sim.scenario.text, scenario_name="trial",
                            metadata={"command": "usv-mj trials", "trial": log.stem}) as rec:
        g = vessels.get(s.vessel).geometry
        rec.write_scene(0.0, hulls={"usv0": (g.length, g.beam, g.height)},
                        references=reference_tracks(sim.references, sim.names, duration), obstacles=[])
        arrays = _arrays(sim.run(recorder=rec), s.approach)
        out = results(arrays) if results else {}
        rec.write_event(float(arrays["t"][-1]), "/trials/results", {k: float(v) for k, v in out.items()})
    return arrays | {"results": out}


def _arrays(result, approach: float = 0.0) -> dict:
    """The logged planar arrays; after an approach, from its end on, in the frame of the pose there
    (t = 0, eta = 0: the trial starts at the origin heading +x, as from u_0 on a planar hull)."""
    if result.diverged is not None:
        raise RuntimeError(str(result.diverged))
    a = result.arrays
    out = {"t": a["t"], "eta": a["eta"][:, 0], "nu": a["nu"][:, 0], "tau": a["tau"][:, 0], "ctrl": a["ctrl"][:, 0]}
    if not approach:
        return out
    k = int(np.searchsorted(out["t"], approach - 1e-9))
    out = {key: v[k:] for key, v in out.items()}
    x, y, psi = (out["eta"][:, j] - out["eta"][0, j] for j in range(3))
    c, s = np.cos(out["eta"][0, 2]), np.sin(out["eta"][0, 2])
    out["eta"] = np.stack([c * x + s * y, -s * x + c * y, psi], -1)
    out["t"] = out["t"] - out["t"][0]
    return out


def _crossing(t, y, level):
    """First time and index where y reaches ``level`` (linear interpolation), or (nan, -1)."""
    k = np.flatnonzero(np.sign(y - level) != np.sign(y[0] - level))
    if len(k) == 0:
        return np.nan, -1
    k = k[0]
    w = (level - y[k - 1]) / (y[k] - y[k - 1])
    return t[k - 1] + w * (t[k] - t[k - 1]), k - 1 + w


def _at(values, index):
    k = int(np.floor(index))
    w = index - k
    return values[k] * (1 - w) + values[min(k + 1, len(values) - 1)] * w


def turning_quantities(t, eta, nu, u0, length) -> dict:
    """Advance, transfer, tactical diameter [m], steady radius [m], speed loss [-] (module doc);
    the turn starts at t = 0 from eta = 0 heading +x; turning to port (psi increasing)."""
    psi = np.unwrap(eta[:, 2]) - eta[0, 2]
    _, k90 = _crossing(t, np.abs(psi), np.pi / 2)
    _, k180 = _crossing(t, np.abs(psi), np.pi)
    _, k360 = _crossing(t, np.abs(psi), 2 * np.pi)
    steady = slice(int(k360), None)
    speed = np.hypot(nu[steady, 0], nu[steady, 1])
    radius = float(np.mean(speed / np.abs(nu[steady, 2])))
    return {"advance": float(_at(eta[:, 0], k90)), "transfer": float(abs(_at(eta[:, 1], k90))),
            "tactical_diameter": float(abs(_at(eta[:, 1], k180))), "turning_radius": radius,
            "speed_loss": float(1 - np.mean(speed) / u0), "advance_L": float(_at(eta[:, 0], k90) / length),
            "tactical_diameter_L": float(abs(_at(eta[:, 1], k180)) / length)}


def zigzag_quantities(t, eta, angle_deg, nu=None) -> dict:
    """Initial turning time [s] (heading change reaches +angle), first and second overshoot [deg]
    (nan: the heading never came back to -angle); with ``nu`` also the yaw rate at the first reversal
    and at the end [rad/s]."""
    psi = np.degrees(np.unwrap(eta[:, 2]) - eta[0, 2])
    t1, k1 = _crossing(t, psi, angle_deg)
    k2 = _after(t, psi, -angle_deg, k1)
    k3 = _after(t, psi, angle_deg, k2)
    first = psi[int(k1):int(k2) + 1].max() - angle_deg if k2 > 0 else np.nan
    second = -angle_deg - psi[int(k2):int(k3) + 1].min() if k3 > 0 else np.nan
    return {"initial_turning_time": float(t1), "first_overshoot": float(first), "second_overshoot": float(second),
            "initial_turning_distance": float(np.interp(t1, t, _distance(t, eta)))} | (
                {} if nu is None else {"rate_at_reversal": float(_at(nu[:, 2], k1)) if k1 >= 0 else np.nan,
                                       "final_rate": float(nu[-1, 2])})


def _after(t, y, level, start):
    """Index (fractional) where y next reaches ``level`` after index ``start``, or -1."""
    if start < 0:
        return -1
    k0 = int(np.ceil(start))
    _, k = _crossing(t[k0:], y[k0:], level)
    return -1 if k < 0 else k0 + k


def _distance(t, eta):
    step = np.hypot(np.diff(eta[:, 0]), np.diff(eta[:, 1]))
    return np.concatenate([[0.0], np.cumsum(step)])


def _reach(t, eta, mask_end) -> float:
    k = np.flatnonzero(mask_end)
    k = k[0] if len(k) else len(t) - 1
    return float(_distance(t, eta)[k])


IMO = "IMO MSC.137(76)"


def imo_criteria(q: dict, length: float, speed: float) -> list[tuple[str, float, str, bool]]:
    """(criterion, value, limit text, pass) for the quantities that have a criterion."""
    lv = length / speed
    first10 = 10.0 if lv < 10 else 20.0 if lv >= 30 else 5.0 + 0.5 * lv
    second10 = 25.0 if lv < 10 else 40.0 if lv >= 30 else 17.5 + 0.75 * lv
    first20 = 25.0
    rows = [("advance / L", q["turning.advance_L"], "<= 4.5", q["turning.advance_L"] <= 4.5),
            ("tactical diameter / L", q["turning.tactical_diameter_L"], "<= 5.0", q["turning.tactical_diameter_L"] <= 5.0),
            ("10/10 first overshoot [deg]", q["zigzag10.first_overshoot"], f"<= {first10:g} (L/V = {lv:.3g} s)",
             q["zigzag10.first_overshoot"] <= first10),
            ("10/10 second overshoot [deg]", q["zigzag10.second_overshoot"], f"<= {second10:g}",
             q["zigzag10.second_overshoot"] <= second10),
            ("20/20 first overshoot [deg]", q["zigzag20.first_overshoot"], f"<= {first20:g}",
             q["zigzag20.first_overshoot"] <= first20),
            ("initial turning distance / L (10 deg)", q["zigzag10.initial_turning_distance"] / length, "<= 2.5",
             q["zigzag10.initial_turning_distance"] / length <= 2.5),
            ("crash stop track reach / L", q["crash_stop.track_reach"] / length, "<= 15",
             q["crash_stop.track_reach"] / length <= 15)]
    return rows


def run_all(s: TrialSetup, out: Path | None = None) -> tuple[dict, dict]:
    """Every trial; (quantities by 'trial.name', arrays by trial). Logs into ``out`` when given."""
    log = (lambda name: out / f"{name}.mcap") if out is not None else (lambda name: None)
    q, runs = {}, {}
    time_360 = 2 * np.pi / max(1e-3, steady_rate_guess(s)) * 1.5 + 20.0
    turn = run_trial(s, time_360, log("turning"), lambda a: turning_quantities(a["t"], a["eta"], a["nu"], s.speed,
                                                                               s.length), yaw_moment=s.hard_over)
    runs["turning"] = turn
    q.update({f"turning.{k}": v for k, v in turn["results"].items()})
    curve = steady_turn_curve(s)
    for angle in (10, 20):
        z = run_trial(s, 6 * time_360 / 4, log(f"zigzag{angle}"), lambda a, A=angle: zigzag_quantities(
            a["t"], a["eta"], A, a["nu"]), yaw_moment=s.hard_over * angle / HARD_OVER_DEG, zigzag_deg=float(angle))
        runs[f"zigzag{angle}"] = z
        q.update({f"zigzag{angle}.{k}": v for k, v in z["results"].items()})
        q[f"zigzag{angle}.separatrix_rate"] = separatrix_rate(curve, -float(angle)) if curve else np.nan
    q.update(_stopping(s, log, runs))
    q.update(_pull_out(s, time_360, log, runs))
    q.update(_spiral(s, time_360, runs, curve))
    q["straight_course.eigenvalue"] = course_eigenvalue(s)
    return q, runs


def _stopping(s, log, runs) -> dict:
    out = {}
    for name, force in (("stopping", 0.0), ("crash_stop", s.astern_force)):
        a = run_trial(s, s.stop_duration, log(name), lambda a, u0=s.speed, f=force: {
            "track_reach": _reach(a["t"], a["eta"], (a["nu"][:, 0] <= 0.0) if f < 0 else
                                  (np.hypot(a["nu"][:, 0], a["nu"][:, 1]) < 0.05 * u0))},
            stop_time=0.0, stop_force=force)
        runs[name] = a
        out[f"{name}.track_reach"] = a["results"]["track_reach"]
    return out


def _pull_out(s, time_360, log, runs) -> dict:
    release = time_360
    a = run_trial(s, release + 60.0, log("pull_out"), lambda a: {
        "steady_rate": float(a["nu"][np.searchsorted(a["t"], release) - 1, 2]), "residual_rate": float(a["nu"][-1, 2])},
        yaw_moment=s.hard_over, release_time=release)
    runs["pull_out"] = a
    return {f"pull_out.{k}": v for k, v in a["results"].items()}


def _spiral(s, time_360, runs, curve) -> dict:
    """Both branches, one run each (module docstring): from a steady hard-over turn to port down to
    hard over to starboard, and from one to starboard up to hard over to port."""
    out, branches = {}, {}
    for name, angles in (("down", SPIRAL_DEG), ("up", SPIRAL_DEG[::-1])):
        ends = time_360 + s.hold * np.arange(len(angles))               # each step's end [s]
        schedule = [(0.0 if k == 0 else ends[k - 1], s.hard_over * a / HARD_OVER_DEG) for k, a in enumerate(angles)]
        a = run_trial(s, float(ends[-1]), None, None, yaw_moment=0.0, yaw_schedule=schedule)
        rates = a["nu"][np.searchsorted(a["t"], ends - 1e-9) - 1, 2]
        for angle, rate in zip(angles, rates):
            out[f"spiral.rate_{angle:+g}deg_{name}"] = float(rate)
        branches[name] = (np.array(angles), rates)
    runs["spiral"] = {"branches": branches, "curve": curve}
    loop = spiral_loop(curve) if curve is not None else {"loop_width_deg": np.nan, "loop_width_N": np.nan,
                                                          "loop_height": np.nan}
    return out | {f"spiral.{k}": v for k, v in loop.items()}
