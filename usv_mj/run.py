"""One run of a scenario into an output folder: ``run.mcap`` (streamed) and ``metrics.json``.

The library side of ``usv-mj run``; ``compare`` calls it too (videos come from the log:
:func:`usv_mj.rendering.render_log`). Never imports the CLI: errors are raised (``ValueError`` for
a scenario that cannot be built) and the CLI maps them to messages and exit codes.
"""
from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Callable

from usv_mj import metrics, recording
from usv_mj.compose import Overrides
from usv_mj.guidance import reference_tracks
from usv_mj.scenario import Scenario
from usv_mj.sim import RunResult, Simulation

__all__ = ["simulate", "record"]


def simulate(scenario: Scenario, out_dir: Path, *, overrides: Overrides | None = None, command: str = "",
             progress: Callable[[float, float], None] | None = None) -> tuple[RunResult, dict]:
    """Build, run and log one scenario; returns the RunResult and the metrics (also written:
    ``out_dir/run.mcap``, ``out_dir/metrics.json``)."""
    sim = Simulation(scenario, overrides=overrides)
    sc = scenario.simulation
    meta = {"seed": sim.seed, "scenario": scenario.path, "command": command, "timestep": sc.timestep,
            "control_rate": sc.control_hz}
    started = time.perf_counter()
    result = record(sim, out_dir / "run.mcap", meta, progress=progress)
    wall = time.perf_counter() - started
    report = metrics.run_metrics(result, settle_after=sc.settle_after)
    report["wall_time"] = wall
    report["real_time_factor"] = float(result.arrays["t"][-1] / wall) if wall > 0 else None
    (out_dir / "metrics.json").write_text(json.dumps(report, indent=2, allow_nan=False, default=float) + "\n")
    return result, report


def record(sim: Simulation, path: Path, metadata: dict, *, progress=None) -> RunResult:
    """Run ``sim`` to its duration, streaming its log to ``path`` (the scene first: hulls from each
    vessel's definition, reference tracks, obstacles)."""
    scenario = sim.scenario
    with recording.Recorder(path, vessels=sim.names, scenario_text=scenario.text,
                            scenario_name=Path(scenario.path).name, metadata=metadata) as rec:
        hulls = {v.name: _dimensions(v) for v in scenario.vessels}
        rec.write_scene(0.0, hulls=hulls,
                        references=reference_tracks(sim.references, sim.names, scenario.simulation.duration),
                        obstacles=[_obstacle_table(o) for o in scenario.obstacles])
        return sim.run(recorder=rec, progress=progress)


def _dimensions(vessel) -> tuple[float, float, float]:
    g = vessel.definition.geometry
    return g.length, g.beam, g.height


def _obstacle_table(o) -> dict:
    return {"kind": o.kind, "name": o.name, "pos": list(o.pos), "radius": o.radius, "size": list(o.size),
            "height": o.height, "yaw_deg": o.yaw_deg}
