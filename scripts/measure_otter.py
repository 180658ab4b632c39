"""Print the Otter's validation numbers (README "The Otter"): model vs the independent reference,
the MuJoCo run vs DOP853, the payload trim, and natural periods; then the same checks through the
scenarios (scenario.load -> Simulation -> the logged /<vessel>/state).

    PYTHONPATH=. python scripts/measure_otter.py
"""
import dataclasses
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
import otter_reference as ref  # noqa: E402
import test_otter as t  # noqa: E402
from usv_mj import otter_model as om  # noqa: E402


def main():
    other = ref.Otter()
    d = max(np.abs(om.dynamics(0, x, (70.0, 20.0), t.PK, c) - other.f(0, x, np.array([70.0, 20.0]), c)).max()
            for x in t._random_states(20) for c in ((0.0, 0.0), (0.4, 1.0)))
    print(f"derivative vs independent Fossen form, 40 states: max |diff| = {d:.2e}")
    want = ref.trajectory(other.f, np.zeros(14), ref.SCHEDULE)
    got = ref.trajectory(lambda s, x, u: om.dynamics(s, x, u, t.PK), np.zeros(14), ref.SCHEDULE)
    print(f"80 s schedule, both DOP853 1e-12: max |diff| = {np.abs(got - want).max():.2e}")
    for current in ((0.0, 0.0), (0.5, math.radians(30.0))):
        want = ref.trajectory(lambda s, x, u: other.f(s, x, u, current), np.zeros(14), ref.SCHEDULE)
        model, data, coupling = t._mujoco_otter()
        coupling.current[0] = current
        eta, nu, R, rows = np.empty(6), np.empty(6), np.empty((3, 3)), []
        for duration, n_cmd in ref.SCHEDULE:
            data.ctrl[:] = n_cmd
            t.mujoco.mj_step(model, data, nstep=int(round(duration / model.opt.timestep)))
            t.coupling6.fossen_state(data.qpos.copy(), data.qvel.copy(), R, eta, nu)
            rows.append(np.r_[eta, nu])
        want[:, 5] = (want[:, 5] + math.pi) % (2 * math.pi) - math.pi
        err = np.abs(np.array(rows) - want[:, :12])
        print(f"MuJoCo RK4 1 ms vs DOP853 over 80 s, current V_c, beta_c = {current[0]} m/s, "
              f"{math.degrees(current[1]):.0f} deg: position {err[:, 0:3].max():.2e} m, angles {err[:, 3:6].max():.2e} rad")
        print("  eta at 20/40/60/80 s [x y z phi theta psi]:")
        for row in want[:, :6]:
            print("   ", np.array2string(row, precision=5, suppress_small=True))
    z, phi, theta, u, w = t._steady_state(t.PK)
    print(f"payload steady state: z = {z:.5f} m, theta = {theta:.5f} rad ({math.degrees(theta):.3f} deg), "
          f"surge drift u = {u:.4f} m/s")
    for zeta in ((0.0, 0.0, 0.0), (0.3, 0.2, 0.4)):
        p = dataclasses.replace(t.OTTER.params, m_p=0.0, r_g_hull=(0.0, 0.0, 0.0), LCF=0.0, zeta=zeta)
        h = om.build(p)
        for i, name in ((2, "heave"), (3, "roll"), (4, "pitch")):
            wn = math.sqrt(h.G[i, i] / h.M[i, i])
            T = 2 * math.pi / (wn * math.sqrt(1 - zeta[i - 2] ** 2))
            got_T = t._period(h.packed(), i, 0.01)
            print(f"decoupled hull zeta={zeta[i - 2]}: {name} period {got_T:.5f} s vs {T:.5f} s ({got_T / T - 1:+.2e})")
    m = t.OTTER
    A = np.zeros((12, 12))
    A[0:6, 6:12] = np.eye(6)
    A[6:, 0:6], A[6:, 6:] = -np.linalg.solve(m.M, m.G), -np.linalg.solve(m.M, m.D)
    ev = np.linalg.eigvals(A)
    periods = sorted({round(2 * math.pi / abs(e.imag), 4) for e in ev if abs(e.imag) > 1e-6})
    decoupled = [2 * math.pi / math.sqrt(m.G[i, i] / m.M[i, i]) for i in (2, 3, 4)]
    print(f"Otter (coupled) linearised damped periods {periods} s; 2 pi sqrt(M_ii/G_ii) heave/roll/pitch = "
          + ", ".join(f"{v:.4f}" for v in decoupled) + " s")


def autopilot():
    import test_otter_laws as a
    periods = int(60.0 / a.H)
    want = a._closed_loop_reference(periods)
    plant, law = a.OtterPlant(a.OTTER), a._law()
    law.reset(0.0)
    got = []
    for _ in range(periods):
        eta, nu = plant.state()
        plant.step(law.update(eta[5], nu[5]), a.STEPS)
        got.append(np.concatenate(plant.state()))
    got = np.array(got)
    print(f"heading autopilot (-30 deg, 60 s, h = 0.02 s) MuJoCo vs DOP853 closed loop: position "
          f"{np.abs(got[:, 0:3] - want[:, 0:3]).max():.2e} m, angles {np.abs(got[:, 3:6] - want[:, 3:6]).max():.2e} rad; "
          f"final heading error {math.degrees(a.ssa(got[-1, 5] - math.radians(-30.0))):+.4f} deg, "
          f"max |r| {math.degrees(np.abs(got[:, 11]).max()):.3f} deg/s, max |phi| {math.degrees(np.abs(got[:, 3]).max()):.3f} deg")


def scenarios():
    """The bundled Otter scenarios through the whole stack, against DOP853 (tests/test_otter_run.py)."""
    import tempfile
    import test_otter_run as r
    from usv_mj import recording, run, scenario as sm
    from usv_mj.sim import Simulation
    with tempfile.TemporaryDirectory() as d:
        _, log = r._logged(Path(d), "otter_step")
        v = log["otter0"]
        want = ref.trajectory(ref.Otter().f, np.zeros(14), ref.SCHEDULE)
        rows = [int(np.argmin(np.abs(v["t"] - t))) for t in (20.0, 40.0, 60.0, 80.0)]
        eta = v["eta"][rows] * r.FLIP
        print(f"scenario otter_step, logged state vs DOP853 over 80 s: position {np.abs(eta[:, :3] - want[:, :3]).max():.2e} m, "
              f"angles {np.abs(r._wrap(eta[:, 3:] - want[:, 3:6])).max():.2e} rad; max |z|, |phi|, |theta| = "
              + ", ".join(f"{x:.4f}" for x in np.abs(v["eta"][:, 2:5]).max(0)))
    with tempfile.TemporaryDirectory() as d:
        s = sm.load("otter_heading_autopilot").with_simulation(duration=40.0)
        h = 1.0 / s.simulation.control_hz
        run.simulate(s, Path(d))
        v = recording.read(Path(d) / "run.mcap")["otter0"]
        want = r._closed_loop_reference(int(round(40.0 / h)) + 1, h, s.vessels[0].controller.headings)[:len(v["t"])]
        eta = v["eta"] * r.FLIP
        print(f"scenario otter_heading_autopilot (40 s) vs Fossen's law closed around DOP853: position "
              f"{np.abs(eta[:, :3] - want[:, :3]).max():.2e} m, angles {np.abs(r._wrap(eta[:, 3:6] - want[:, 3:6])).max():.2e} rad, "
              f"shaft commands {np.abs(v['ctrl'] - want[:, 14:16]).max():.2e} rad/s; heading error at 40 s "
              f"{math.degrees(r._wrap(v['eta'][-1, 5] - math.radians(30.0))):+.2e} deg")
    both = r._arrays(r.MIXED.format(duration=4.0, vessels=r.CS2 + r.OTTER_VESSEL))
    cs = r._arrays(r.MIXED.format(duration=4.0, vessels=r.CS2))
    ot = r._arrays(r.MIXED.format(duration=4.0, vessels=r.OTTER_VESSEL))
    same = (np.array_equal(both["eta"][:, 0], cs["eta"][:, 0]), np.array_equal(both["eta6"][:, 1], ot["eta6"][:, 0]))
    print(f"mixed fleet (4 s): CyberShip II bit-identical to its run alone: {same[0]}; Otter: {same[1]}")
    text = r.MIXED.format(duration=10.0, vessels=r.OTTER_VESSEL.replace("[2.0, 40.0, 90.0]", "[20.0, 40.0, 90.0]")
                          + 'disturbance = { kind = "current", speed = 0.5, direction_deg = 60.0 }\n')
    a = Simulation(sm.parse(text)).run().arrays
    x0 = np.zeros(14)
    x0[1], x0[5] = 10.0, -0.5
    want = ref.trajectory(lambda s_, x, u: ref.Otter().f(s_, x, u, (0.5, -math.radians(60.0))), x0, [(10.0, (80.0, 60.0))])
    got = a["eta6"][-1, 0] * r.FLIP
    print(f"scenario current 0.5 m/s towards 60 deg (10 s) vs DOP853: position {np.abs(got[:3] - want[0, :3]).max():.2e} m, "
          f"angles {np.abs(r._wrap(got[3:6] - want[0, 3:6])).max():.2e} rad")


if __name__ == "__main__":
    main()
    autopilot()
    scenarios()
