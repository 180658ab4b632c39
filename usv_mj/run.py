"""One run of a scenario into an output folder: ``run.mcap`` (streamed), ``metrics.json``, and
optionally a video rendered from the log. The library side of ``usv-mj run``; ``compare`` and
``sweep`` call it too. Never imports the CLI: errors are raised (``ValueError`` for a scenario
that cannot be built), the CLI maps them to messages and exit codes.
"""
from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Callable

import numpy as np

from usv_mj import metrics, recording
from usv_mj.compose import Overrides
from usv_mj.guidance import reference_tracks
from usv_mj.scenario import Scenario
from usv_mj.sim import RunResult, Simulation

__all__ = ["simulate", "render_log", "qpos_track"]


def simulate(scenario: Scenario, out_dir: Path, *, overrides: Overrides | None = None, command: str = "",
             progress: Callable[[float, float], None] | None = None) -> tuple[RunResult, dict]:
    """Build, run and log one scenario; returns the RunResult and the metrics (also written:
    ``out_dir/run.mcap``, ``out_dir/metrics.json``)."""
    sim = Simulation(scenario, overrides=overrides)
    sc = scenario.simulation
    meta = {"seed": sim.seed, "scenario": scenario.path, "command": command, "timestep": sc.timestep,
            "control_rate": sc.control_hz}
    started = time.perf_counter()
    with recording.Recorder(out_dir / "run.mcap", vessels=sim.names, scenario_text=scenario.text,
                            scenario_name=Path(scenario.path).name, metadata=meta) as rec:
        hulls = {v.name: _dimensions(v) for v in scenario.vessels}
        rec.write_scene(0.0, hulls=hulls, references=reference_tracks(sim.references, sim.names, sc.duration),
                        obstacles=[_obstacle_table(o) for o in scenario.obstacles])
        result = sim.run(recorder=rec, progress=progress)
    wall = time.perf_counter() - started
    report = metrics.run_metrics(result, settle_after=sc.settle_after)
    report["wall_time"] = wall
    report["real_time_factor"] = float(result.arrays["t"][-1] / wall) if wall > 0 else None
    (out_dir / "metrics.json").write_text(json.dumps(report, indent=2, allow_nan=False, default=float) + "\n")
    return result, report


def _dimensions(vessel) -> tuple[float, float, float]:
    g = vessel.definition.geometry
    return g.length, g.beam, g.height


def _obstacle_table(o) -> dict:
    return {"kind": o.kind, "name": o.name, "pos": list(o.pos), "radius": o.radius, "size": list(o.size),
            "height": o.height, "yaw_deg": o.yaw_deg}


def qpos_track(model, data: dict) -> tuple[np.ndarray, np.ndarray]:
    """(times (T,), qpos (T, nq)) of every logged vessel, from a log read by :func:`recording.read`."""
    names = list(data)
    times = data[names[0]]["t"]
    qpos = np.zeros((len(times), model.nq))
    for name in names:
        adr = model.jnt_qposadr[model.joint(f"{name}_x").id]
        qpos[:, adr:adr + 3] = data[name]["eta"][: len(times)]
    return times, qpos


def render_log(model, log_path: Path, video_path: Path, *, fps: float, width: int, height: int, camera: str,
               progress=None) -> dict:
    """An MP4 of a logged run on ``model`` (the scene it ran in), with the references drawn."""
    from usv_mj import rendering
    rendering.select_backend()
    data = recording.read(log_path)
    times, qpos = qpos_track(model, data)
    refs = {name: v["eta_d"][:, :2] for name, v in data.items() if "eta_d" in v}
    return rendering.render_video(model, times, qpos, video_path, fps=fps, width=width, height=height, camera=camera,
                                  references=refs, vessel_bodies=list(data), progress=progress)
