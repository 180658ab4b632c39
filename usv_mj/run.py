"""One run of a scenario into an output folder: ``run.mcap`` (streamed) and ``metrics.json``.

The library side of ``usv-mj run``; ``compare`` calls it too (videos come from the log:
:func:`usv_mj.rendering.render_log`). Never imports the CLI: errors are raised (``ValueError`` for
a scenario that cannot be built) and the CLI maps them to messages and exit codes.
"""
from __future__ import annotations

import functools
import json
import time
from pathlib import Path
from typing import Callable

from usv_mj import metrics, mujoco_messages, recording
from usv_mj.compose import Overrides
from usv_mj.guidance import reference_tracks
from usv_mj.recording import sea
from usv_mj.recording.files import write_atomic
from usv_mj.scenario import Scenario
from usv_mj.sim import RunResult, Simulation

__all__ = ["simulate", "record", "hull_dimensions", "obstacle_table"]


def simulate(scenario: Scenario, out_dir: Path, *, overrides: Overrides | None = None, command: str = "",
             progress: Callable[[float, float], None] | None = None,
             check: Callable[[Simulation], None] | None = None, live=None) -> tuple[RunResult, dict]:
    """Build, run and log one scenario; returns the RunResult and the metrics (also written:
    ``out_dir/run.mcap``, ``out_dir/metrics.json``, each complete or not at all: the log is
    ``run.mcap.partial`` until it is finished, ``metrics.json`` is replaced atomically).

    ``check(sim)`` runs after the build and before anything is written (e.g. a video camera
    checked against the model). ``live`` (a :class:`usv_mj.recording.live.LivePublisher`) gets
    every message the log gets, as it is written."""
    sim = Simulation(scenario, overrides=overrides)
    if check is not None:
        check(sim)
    sc = scenario.simulation
    meta = {"seed": sim.seed, "scenario": scenario.path, "command": command, "timestep": sc.timestep,
            "control_rate": sc.control_hz}
    started = time.perf_counter()
    with mujoco_messages.kept_warnings() as warned:  # what MuJoCo printed on the terminal before
        result = record(sim, out_dir / "run.mcap", meta, progress=progress, live=live)
    wall = time.perf_counter() - started
    if len(result.arrays.get("t", ())):
        report = metrics.run_metrics(result, settle_after=sc.settle_after)
    else:  # diverged before the first log instant: nothing to measure
        report = {"scenario": scenario.name, "seed": sim.seed, "status": result.status,
                  "diverged_at": result.diverged.time if result.diverged else None,
                  "duration": 0.0, "settle_after": sc.settle_after, "vessels": {}}
    if result.diverged is not None:
        report["divergence"] = divergence(result)
    if warned:
        report["mujoco_warnings"] = warned
    report["wall_time"] = wall
    t = result.arrays.get("t", ())
    report["real_time_factor"] = float(t[-1] / wall) if len(t) and wall > 0 else None
    text = json.dumps(metrics.rounded(report), indent=2, allow_nan=False, default=float) + "\n"
    write_atomic(out_dir / "metrics.json", text.encode())
    return result, report


def divergence(result: RunResult) -> dict:
    """When, where and why a run diverged: ``{"time", "vessel", "reason"}`` (vessel may be None)."""
    exc = result.diverged
    reason = getattr(exc, "reason", None) or str(exc).split(": ", 1)[-1]
    return {"time": float(exc.time), "vessel": getattr(exc, "vessel", None), "reason": reason}


def record(sim: Simulation, path: Path, metadata: dict, *, progress=None, live=None) -> RunResult:
    """Run ``sim`` to its duration, streaming its log to ``path`` (the scene first: hulls from each
    vessel's definition, reference tracks, obstacles), and to ``live`` too if given."""
    scenario = sim.scenario
    with recording.Recorder(path, vessels=sim.names, scenario_text=scenario.text, partial=True,
                            scenario_name=Path(scenario.path).name, metadata=metadata) as log, \
            mujoco_messages.on_fatal(functools.partial(_finish_on_fatal, log)):
        rec = log if live is None else _tee(log, live)
        hulls = {v.name: hull_dimensions(v) for v in scenario.vessels}
        rec.write_scene(0.0, hulls=hulls,
                        references=reference_tracks(sim.references, sim.names, scenario.simulation.duration),
                        obstacles=[obstacle_table(o) for o in scenario.obstacles])
        try:
            every = scenario.simulation.state_every
            result = sim.run(recorder=FiniteRecords(sea.log_sea(rec, sim), sim.names, every), progress=progress,
                             records_per_call=None if live is None else 1)  # live: each record as it is made
        except KeyboardInterrupt:
            rec.set_end("interrupted", reason="SIGINT")
            raise
        except SystemExit as exc:
            rec.set_end("interrupted", reason=_signal_name(exc.code))
            raise
        except BaseException as exc:
            rec.set_end("failed", reason=f"{type(exc).__name__}: {exc}")
            raise
        if result.diverged is not None:
            rec.set_end("diverged", **divergence(result))
        else:
            rec.set_end("completed")
        return result


def _finish_on_fatal(log, message: str) -> None:
    """A MuJoCo fatal error in compiled code ends the process (usv_mj/mujoco_messages.py): the
    log is finished first, its end record saying so."""
    log.set_end("failed", reason=f"FatalError: {message}")  # as the Python loop's mujoco.FatalError reads
    log.close()


def _tee(log, live):
    from usv_mj.recording.live import Tee
    return Tee(log, live)


def _signal_name(code) -> str:
    import signal
    try:
        return signal.Signals(int(code) - 128).name
    except (TypeError, ValueError):
        return f"exit {code}"


class FiniteRecords:
    """The recorder, refusing a record with a non-finite value in a core field: the run is
    declared diverged there (naming field and vessel) and the record is not logged. ``every``: only
    every ``every``-th record is logged (``[simulation] state_rate``), each one checked."""

    CORE = ("eta", "nu", "tau", "tau_cmd", "eta_d", "eta_d_dot", "delta", "delta_hat", "ctrl")

    def __init__(self, recorder, names, every: int = 1):
        self._rec, self._names = recorder, names
        self._every, self._count = every, 0

    def __getattr__(self, name):
        return getattr(self._rec, name)

    def write_state(self, t, record) -> None:
        import numpy as np
        core = [record[key] for key in self.CORE if key in record]
        try:  # one vectorized check; the per-field loop below only names the culprit
            finite = np.isfinite(np.concatenate(core, axis=1)).all() if core else True
        except (TypeError, ValueError, np.exceptions.AxisError):  # a field of shape (n,)
            finite = False
        if not finite:
            for key in self.CORE:
                value = record.get(key)
                if value is not None and not np.isfinite(value).all():
                    rows = np.nonzero(~np.isfinite(np.asarray(value, dtype=float).reshape(len(self._names), -1)).all(axis=1))[0]
                    raise _diverged(t, f"non-finite {key} of {self._names[rows[0]]}", self._names[rows[0]])
        self._count += 1
        if (self._count - 1) % self._every == 0:
            self._rec.write_state(t, record)


    def write_block(self, t, fields) -> None:
        """:meth:`write_state` at each instant of ``t`` (m,), ``fields`` (m, n, k): the finite
        instants before the first non-finite one are logged at once, then that one raises."""
        import numpy as np

        from usv_mj.fastloop_records import write_block
        core = [fields[key] for key in self.CORE if key in fields]
        try:
            finite = np.isfinite(np.concatenate(core, axis=2)).all(axis=(1, 2)) if core else np.ones(len(t), bool)
        except (TypeError, ValueError, np.exceptions.AxisError):
            finite = np.zeros(len(t), bool)  # not (m, n, k): the per-instant check names it
        good = len(t) if finite.all() else int(np.argmin(finite))
        keep = (self._count + np.arange(good)) % self._every == 0
        if good == len(t) and self._every == 1:  # logcost: every instant kept, no copies
            write_block(self._rec, t, fields)
        elif keep.any():
            write_block(self._rec, t[:good][keep], {k: v[:good][keep] for k, v in fields.items()})
        self._count += good
        if good < len(t):
            self.write_state(float(t[good]), {k: v[good] for k, v in fields.items()})


def _diverged(t, reason, vessel):
    from usv_mj.sim import SimulationDiverged
    exc = SimulationDiverged(t, reason)
    exc.vessel = vessel
    return exc


def hull_dimensions(vessel) -> tuple[float, float, float]:
    g = vessel.definition.geometry
    return g.length, g.beam, g.height


def obstacle_table(o) -> dict:
    return {"kind": o.kind, "name": o.name, "pos": list(o.pos), "radius": o.radius, "size": list(o.size),
            "height": o.height, "yaw_deg": o.yaw_deg}
