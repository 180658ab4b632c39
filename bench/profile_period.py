"""What one control period of the compiled plant block costs, part by part, beside a bare step.

    python bench/profile_period.py [scenario ...] [--calls 200000]

For each scenario (default: the closed-loop and realistic targets' scenarios of ``run_all.py``)
the block's own arguments are captured from one short run, and each part of a period
(usv_mj/fastloop_plant.py's ``plant_block``) is timed alone in a compiled loop of ``--calls``
calls with those arguments, borrowed as the block borrows them: the state read, the measurement,
B ctrl, the observer and controller kernels, the actuation, the fields (current, wind, waves),
the observed references; then the whole block over as many control periods without physics (the
state stays put: ``run_all.py``'s ``control``), and a bare RK4 ``mj_step``. Prints ns per call
and, per millisecond of simulated time, against the bare steps of that millisecond. Parts the
block does not call for the scenario (no sensors, fields or observed references) are marked. The
parts are timed out of the block's context (hot caches), so they do not add up to it exactly.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import mujoco  # noqa: E402
import numba  # noqa: E402

from usv_mj import fastloop_plant as fp  # noqa: E402
from usv_mj.coupling import _f64, _i64  # noqa: E402
from usv_mj.fastloop import _OFF_CTRL, _OFF_QPOS, _OFF_QVEL, _OFF_TIME, applied_tau, read_state  # noqa: E402
from usv_mj.fastloop_borrow import borrowed  # noqa: E402
from usv_mj.fastloop_guidance import guide  # noqa: E402
from usv_mj.scenario import load  # noqa: E402
from usv_mj.sim import Simulation  # noqa: E402

DEFAULT = ("open_loop_turn", "paper_fig10_12_tsm", "paper_fig13_15_formation", "paper_fig10_12_tsm_realistic",
           "station_keeping_storm")


@numba.njit(inline="always")
def _state(data_addr):
    ptrs = _i64(data_addr, _OFF_TIME // 8 + 4096)
    big = 1 << 30
    return _f64(ptrs[_OFF_QPOS // 8], big), _f64(ptrs[_OFF_QVEL // 8], big), _f64(ptrs[_OFF_CTRL // 8], big)


@numba.njit
def _read(n, data_addr, dof, work):
    dof, work = borrowed((dof, work))
    qpos, qvel, _ = _state(data_addr)
    for _ in range(n):
        read_state(qpos, qvel, dof, work[0], work[1])


@numba.njit
def _measure(n, work, sen, xi):
    work, sen, xi = borrowed((work, sen, xi))
    for _ in range(n):
        fp.measure(0.0, work[0], work[1], work[2], work[3], sen, xi, 0)


@numba.njit
def _applied(n, data_addr, bmat, ctrl_index, out):
    bmat, ctrl_index, out = borrowed((bmat, ctrl_index, out))
    ctrl = _state(data_addr)[2]
    for _ in range(n):
        applied_tau(bmat, ctrl, ctrl_index, out)


@numba.njit
def _actuate(n, data_addr, ctrl_index, tau, gen, thr):
    ctrl_index, tau, gen, thr = borrowed((ctrl_index, tau, gen, thr))
    ctrl = _state(data_addr)[2]
    for _ in range(n):
        fp.actuate(ctrl, ctrl_index, tau, gen)
        if thr[0].shape[0] > 0:
            fp.allocate_thrusters(ctrl, ctrl_index, tau, thr)


@numba.njit
def _fields(n, work, current, external, cur, wnd, wav, xi):
    work, current, external, cur, wnd, wav, xi = borrowed((work, current, external, cur, wnd, wav, xi))
    for _ in range(n):
        fp.fields(0.0, work[0], work[1], current, external, cur, wnd, wav, xi, 0)


@numba.njit
def _guide(n, work, delta_hat, ref_table, ref_row, gui):
    work, delta_hat, ref_table, gui = borrowed((work, delta_hat, ref_table, gui))
    for _ in range(n):
        guide(0.0, 0, work[2], work[3], work[4], delta_hat, ref_table, ref_row, gui)


def _laws(obs_kernel, ctl_kernel):
    """A compiled loop calling the two kernels as the block calls them."""
    @numba.njit
    def laws(n, dt, work, delta_hat, tau, ref, obs_state, ctl_state):
        work, delta_hat, tau, ref, obs_state, ctl_state = borrowed((work, delta_hat, tau, ref, obs_state, ctl_state))
        for _ in range(n):
            obs_kernel(work[2], work[3], work[4], dt, delta_hat, *obs_state)
            ctl_kernel(work[2], work[3], ref, delta_hat, dt, tau, *ctl_state)
    return laws


def _timed(fn, *args, calls):
    fn(10, *args)
    best = float("inf")
    for _ in range(3):
        start = time.perf_counter()
        fn(calls, *args)
        best = min(best, time.perf_counter() - start)
    return 1e9 * best / calls


def profile(name: str, calls: int) -> None:
    sim = Simulation(load(name).with_simulation(duration=1.0))
    sim.run(0.1)
    sim.reset()
    loop = sim._compiled_block()
    if not hasattr(loop, "call"):
        print(f"{name}: not run by the compiled plant block")
        return
    captured = {}
    block = loop._block

    def spy(*args):
        captured["args"] = args
        return block(*args)
    loop._block = spy
    periods = int(round(1.0 / sim.control_dt))
    sim.reference_table.fill(0, periods + 1)
    loop.call(periods, 0, 0, 0, loop.draw(periods)[1])
    loop._block = block
    (_, data_addr, _, _, _, dt, dof, bmat, ctrl_index, ref_table, ref_row, *laws, work, delta_hat, tau, held, _,
     current, external, gen, thr, sen, cur, wnd, wav, _, gui, _, xi, _) = captured["args"]
    # what the block calls (plant_block skips the calls a scenario has nothing for); None: not called
    sensed, _, fielded, guided = fp.called(sen, thr, cur, wnd, gui)
    rows = [("state read", _timed(_read, data_addr, dof, work, calls=calls)),
            ("measure", _timed(_measure, work, sen, xi, calls=calls) if sensed else None),
            ("B ctrl (x2)", 2 * _timed(_applied, data_addr, bmat, ctrl_index, held, calls=calls)),
            ("actuate", _timed(_actuate, data_addr, ctrl_index, tau, gen, thr, calls=calls)),
            ("fields", _timed(_fields, work, current, external, cur, wnd, wav, xi, calls=calls // 10 or 1)
             if fielded else None),
            ("observed references", _timed(_guide, work, delta_hat, ref_table, ref_row, gui, calls=calls)
             if guided else None)]
    specs = [(g.observer.kernel_spec(), g.controller.kernel_spec()) for g in sim.groups]
    if len(specs) == 1:
        (obs_kernel, obs_state), (ctl_kernel, ctl_state) = specs[0]
        rows.insert(3, ("observer + controller", _timed(_laws(obs_kernel, ctl_kernel), dt, work, delta_hat, tau,
                                                        ref_table[ref_row], obs_state, ctl_state, calls=calls)))
    control_periods = max(1000, calls // 20)
    sim.reset()
    sim.reference_table.fill(0, control_periods + 1)
    xi = loop.draw(control_periods)[1]
    start = time.perf_counter()
    loop.call(control_periods, 0, 0, 0, xi)
    whole = 1e9 * (time.perf_counter() - start) / control_periods
    sim.reset()
    steps = 5000
    best = float("inf")
    for _ in range(3):
        sim.reset()
        start = time.perf_counter()
        mujoco.mj_step(sim.model, sim.data, nstep=steps)
        best = min(best, time.perf_counter() - start)
    sim.reset()
    bare = 1e9 * best / steps
    per_ms = 1e-3 / sim.control_dt  # control periods per ms of simulated time
    steps_per_ms = 1e-3 / sim.timestep
    print(f"\n{name}: {sim.n} hull(s), control every {sim.control_dt * 1e3:g} ms, bare mj_step {bare:.0f} ns")
    print(f"  {'part':24s} {'ns a call':>10s} {'/ bare, per ms':>15s}")
    for label, ns in rows + [("whole period, no physics", whole)]:
        if ns is None:
            print(f"  {label:24s} {'not called':>10s}")
        else:
            print(f"  {label:24s} {ns:10.1f} {ns * per_ms / (bare * steps_per_ms):15.3f}")


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenarios", nargs="*", default=DEFAULT)
    parser.add_argument("--calls", type=int, default=200_000)
    args = parser.parse_args(argv)
    print(f"MuJoCo {mujoco.__version__}; load average {os.getloadavg()[0]:.2f}")
    for name in args.scenarios:
        profile(name, args.calls)


if __name__ == "__main__":
    main()
