"""The Otter in scenarios: scenario.load -> Simulation -> the logged /<vessel>/state, against
independent integrations (tests/otter_reference.py, scipy's DOP853 at 1e-12), and in a mixed
fleet with CyberShip II.

Frames: the log is MuJoCo's world (z up) / body FLU; Fossen's NED/FRD state is
(x, -y, -z, phi, -theta, -psi), (u, -v, -w, p, -q, -r) (models/otter/README.md).
"""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import otter_reference as ref
from usv_mj import otter_model as om, recording, run, scenario as scenario_mod, vessels
from usv_mj.actuation import PropellerAllocation
from usv_mj.controllers.heading_autopilot import HeadingAutopilot, HeadingAutopilotSpec
from usv_mj.sim import Simulation

OTTER = vessels.get("otter").hull
PK = OTTER.packed()
FLIP = np.array([1.0, -1.0, -1.0, 1.0, -1.0, -1.0])  # world/FLU <-> NED/FRD, eta and nu alike
# The bounds (1e-6 m, 1e-6 rad). Measured through the scenario and its log: see each test.
_ATOL_POS, _ATOL_ANG = 1e-6, 1e-6


def _wrap(a):
    return (a + math.pi) % (2 * math.pi) - math.pi


def _logged(tmp_path, name, duration=None):
    s = scenario_mod.load(name)
    if duration is not None:
        s = s.with_simulation(duration=duration)
    result, _ = run.simulate(s, tmp_path)
    return result, recording.read(tmp_path / "run.mcap")


def test_otter_step_scenario_log_agrees_with_dop853_over_80_s_in_6_dof(tmp_path):
    result, log = _logged(tmp_path, "otter_step")
    v = log["otter0"]
    assert v["eta"].shape[1] == 6 and v["nu"].shape[1] == 6
    want = ref.trajectory(ref.Otter().f, np.zeros(14), ref.SCHEDULE)      # at 20, 40, 60, 80 s
    rows = [int(np.argmin(np.abs(v["t"] - t))) for t in (20.0, 40.0, 60.0, 80.0)]
    eta, nu = v["eta"][rows] * FLIP, v["nu"][rows] * FLIP
    err_pos = np.abs(eta[:, 0:3] - want[:, 0:3]).max()
    err_ang = np.abs(_wrap(eta[:, 3:6] - want[:, 3:6])).max()
    assert err_pos < _ATOL_POS and err_ang < _ATOL_ANG          # measured 8.2e-9 m, 7.7e-10 rad (the bounds)
    assert np.abs(nu - want[:, 6:12]).max() < 3e-10              # measured 2.8e-11
    assert np.abs(eta[:, 2]).max() > 0.03 and np.abs(eta[:, 3:5]).max() > 1e-3  # heave, roll/pitch present
    # the planar view the laws and metrics see is eta6[[0, 1, 5]]
    np.testing.assert_array_equal(result.arrays["eta"][:, 0], result.arrays["eta6"][:, 0, [0, 1, 5]])
    np.testing.assert_array_equal(v["ctrl"][[r - 1 for r in rows]], [n for _, n in ref.SCHEDULE])  # held to t


def _closed_loop_reference(periods, h, headings_world):
    """Fossen's law (NED) closed around otter_model with DOP853 between control instants."""
    law = HeadingAutopilot(HeadingAutopilotSpec(), heading_deg=0.0, dt=h, k_pos=OTTER.params.k_pos,
                           l1=OTTER.l1, l2=OTTER.l2)
    law.reset(0.0)
    x, out = np.zeros(14), []
    for k in range(periods):
        t = k * h
        law.psi_ref = -math.radians([hd for t0, hd in headings_world if t0 <= t + 1e-9][-1])
        n_cmd = law.update(x[5], x[11])
        out.append(np.r_[x, n_cmd])
        x = solve_ivp(lambda s, y: om.dynamics(s, y, n_cmd, PK), (t, t + h), x, method="DOP853",
                      rtol=1e-12, atol=1e-12).y[:, -1]
    return np.array(out)


def test_heading_autopilot_scenario_matches_the_dop853_closed_loop_of_fossens_law(tmp_path):
    s = scenario_mod.load("otter_heading_autopilot").with_simulation(duration=40.0)
    headings = s.vessels[0].controller.headings
    h = 1.0 / s.simulation.control_hz
    result, _ = run.simulate(s, tmp_path)
    v = recording.read(tmp_path / "run.mcap")["otter0"]
    want = _closed_loop_reference(int(round(40.0 / h)) + 1, h, headings)
    every = int(round(s.simulation.control_hz / s.simulation.log_rate))
    want = want[::every][:len(v["t"])]
    eta = v["eta"] * FLIP
    assert np.abs(eta[:, 0:3] - want[:, 0:3]).max() < _ATOL_POS                # measured 6.7e-11 m (the bound)
    assert np.abs(_wrap(eta[:, 3:6] - want[:, 3:6])).max() < _ATOL_ANG         # measured 1.5e-12 rad (the bound)
    np.testing.assert_allclose(v["ctrl"], want[:, 14:16], rtol=0, atol=5e-10)  # measured 5.5e-11 rad/s
    held = [hd for t0, hd in headings if t0 < v["t"][-1]][-1]   # the set-point of the last 40 s
    assert abs(math.degrees(_wrap(v["eta"][-1, 5] - math.radians(held)))) < 0.5  # measured 5.5e-4 deg


def test_allocation_reproduces_fossens_control_allocation_and_inverts_the_thrust_law():
    fossen, exact = PropellerAllocation(OTTER, "k_pos"), PropellerAllocation(OTTER, "k_neg")
    B = OTTER.params.k_pos * np.array([[1.0, 1.0], [-OTTER.l1, -OTTER.l2]])
    for X, N_frd in ((120.0, 5.0), (60.0, -20.0), (-30.0, 3.0), (10.0, 40.0)):
        u = np.linalg.solve(B, [X, N_frd])
        n = np.clip(np.sign(u) * np.sqrt(np.abs(u)), OTTER.n_min, OTTER.n_max)   # otter.controlAllocation
        np.testing.assert_allclose(fossen.allocate([X, 0.0, -N_frd]), n, rtol=1e-14, atol=1e-12)
        wrench = exact.wrench(exact.allocate([X, 0.0, -N_frd]))        # the thrust law inverted exactly
        if np.all(np.abs(exact.allocate([X, 0.0, -N_frd])) < OTTER.n_max * 0.999):
            np.testing.assert_allclose(wrench, [X, 0.0, -N_frd], rtol=1e-12, atol=1e-10)
    assert np.all(fossen.allocate([1e6, 0.0, 0.0]) == OTTER.n_max)      # saturated to the shaft limit


MIXED = """
[simulation]
duration = {duration}
timestep = 0.001
log_rate = 50.0
control_rate = 50.0
{vessels}
"""
CS2 = """
[[vessels]]
name = "cs0"
eta0 = [0.0, 10.0, 0.0]
controller = { kind = "open_loop", tau = [2.0, 0.5, 0.3] }
"""
OTTER_VESSEL = """
[[vessels]]
name = "otter0"
model = "otter"
eta0 = [0.0, -10.0, 0.5]
controller = { kind = "open_loop", propeller_speed = [[0.0, 80.0, 60.0], [2.0, 40.0, 90.0]] }
"""


def _arrays(text):
    return Simulation(scenario_mod.parse(text)).run().arrays


@pytest.mark.parametrize("otter_first", [False, True])
def test_mixed_fleet_each_hull_runs_as_alone(otter_first):
    both = _arrays(MIXED.format(duration=4.0, vessels=OTTER_VESSEL + CS2 if otter_first else CS2 + OTTER_VESSEL))
    cs_alone = _arrays(MIXED.format(duration=4.0, vessels=CS2))
    otter_alone = _arrays(MIXED.format(duration=4.0, vessels=OTTER_VESSEL))
    cs, ot = (1, 0) if otter_first else (0, 1)
    for key in ("eta", "nu", "tau"):
        np.testing.assert_array_equal(both[key][:, cs], cs_alone[key][:, 0])  # bit-identical
    np.testing.assert_array_equal(both["eta6"][:, ot], otter_alone["eta6"][:, 0])
    np.testing.assert_array_equal(both["nu6"][:, ot], otter_alone["nu6"][:, 0])
    assert np.isnan(both["eta6"][:, cs]).all()


@pytest.mark.parametrize("vessel, message", [
    ('model = "cybership2"\ncontroller = { kind = "open_loop", propeller_speed = [[0.0, 1.0, 1.0]] }',
     r"vessels\[0\].controller.propeller_speed = \[\[0.0, 1.0, 1.0\]\]: expected rows \[t, n_1, n_2\] for a vessel "
     r"with 2 propellers"),
    ('model = "otter"\ncontroller = { kind = "open_loop", propeller_speed = [[0.0, 1.0, 1.0, 1.0]] }',
     r"vessels\[0\].controller.propeller_speed = \[\[0.0, 1.0, 1.0, 1.0\]\]: expected rows \[t, n_1, n_2\]"),
    ('model = "otter"\ncontroller = { kind = "open_loop", tau = [1.0, 0.0, 0.0], propeller_speed = [[0.0, 1.0, 1.0]] }',
     r"vessels\[0\].controller.propeller_speed = \[\[0.0, 1.0, 1.0\]\]: expected no propeller_speed with tau"),
    ('model = "otter"\ncontroller = { kind = "ftfism" }\nreference = { kind = "paper_td1" }',
     r"vessels\[0\].controller.kind = 'ftfism': expected a controller kind that runs on a otter_6dof vessel "
     r"\(autopilot, heading_autopilot, maneuver, open_loop;"),
    ('model = "otter"\nobserver = { kind = "ftdo" }', r"vessels\[0\].observer.kind = 'ftdo': expected 'none'"),
    ('model = "otter"\nactuators = { kind = "generalized" }',
     r"vessels\[0\].actuators.kind = 'generalized': expected actuators of a otter_6dof vessel \(propellers\)"),
    ('model = "cybership2"\nactuators = { kind = "propellers" }',
     r"vessels\[0\].actuators.kind = 'propellers': expected actuators of a planar_3dof vessel"),
    ('model = "otter"\ndisturbance = { kind = "paper_leader" }',
     r"vessels\[0\].disturbance.kind = 'paper_leader': expected one of none, current, waves, wind on a otter_6dof vessel"),
    ('model = "otter"\nparams = { m = 10.0 }', r"vessels\[0\].params = \{'m': 10.0\}: expected no hull overrides"),
    ('model = "otter"\ncontroller = { kind = "heading_autopilot", headings = [[1.0, 30.0]] }',
     r"vessels\[0\].controller.headings\[0\]\[0\] = 1.0: expected 0.0"),
])
def test_bad_otter_tables_are_refused_in_one_line(vessel, message):
    with pytest.raises(scenario_mod.ScenarioError, match=message):
        scenario_mod.parse(f"[[vessels]]\nname = 'usv0'\n{vessel}\n", "s.toml")


def test_the_cli_refuses_a_propeller_schedule_on_cybership2_with_exit_2(tmp_path):
    import subprocess
    import sys
    path = tmp_path / "bad.toml"
    path.write_text('[[vessels]]\ncontroller = { kind = "open_loop", propeller_speed = [[0.0, 1.0, 1.0]] }\n')
    proc = subprocess.run([sys.executable, "-m", "usv_mj.cli", "run", str(path), "--out", str(tmp_path / "o")],
                          capture_output=True, text=True)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "vessels[0].controller.propeller_speed" in lines[0]
    assert not (tmp_path / "o").exists()


def test_mixed_fleet_log_has_planar_and_6_dof_channels_and_6_dof_poses(tmp_path):
    import json
    from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
    from mcap.reader import make_reader
    s = scenario_mod.parse(MIXED.format(duration=1.0, vessels=CS2 + OTTER_VESSEL), "mixed.toml")
    run.simulate(s, tmp_path)
    log = recording.read(tmp_path / "run.mcap")
    assert log["cs0"]["eta"].shape[1] == 3 and log["otter0"]["eta"].shape[1] == 6
    assert "eta6" not in log["cs0"] and "eta6" not in log["otter0"]
    with open(tmp_path / "run.mcap", "rb") as f:
        reader = make_reader(f)
        schemas = {c.topic: reader.get_summary().schemas[c.schema_id] for c in reader.get_summary().channels.values()}
        poses = [PoseInFrame.FromString(m.data) for _, ch, m in reader.iter_messages(topics=["/otter0/pose"])]
    assert schemas["/cs0/state"].name == "usv_mj.VesselState"
    six = json.loads(schemas["/otter0/state"].data)
    assert schemas["/otter0/state"].name == "usv_mj.VesselState6"
    assert "(x, -y, -z, phi, -theta, -psi)" in six["properties"]["eta"]["description"]
    last, eta = poses[-1].pose, log["otter0"]["eta"][-1]
    assert abs(last.position.z - eta[2]) < 1e-12 and abs(eta[2]) > 1e-3     # the hull sinks towards its rest
    w, x, y, z = last.orientation.w, last.orientation.x, last.orientation.y, last.orientation.z
    pitch = math.asin(2 * (w * y - z * x))
    assert abs(pitch - eta[4]) < 1e-9 and abs(eta[4]) > 1e-4


def test_a_current_on_the_otter_enters_fossens_model_through_nu_r():
    text = MIXED.format(duration=10.0, vessels=OTTER_VESSEL.replace(
        "[2.0, 40.0, 90.0]", "[20.0, 40.0, 90.0]") + 'disturbance = { kind = "current", speed = 0.5, direction_deg = 60.0 }\n')
    a = Simulation(scenario_mod.parse(text)).run().arrays
    x0 = np.zeros(14)
    x0[1], x0[5] = 10.0, -0.5                      # eta0 [0, -10, 0.5] (world) = y 10 m, psi -0.5 rad (NED)
    current = (0.5, -math.radians(60.0))           # towards 60 deg world = -60 deg from north (NED)
    want = ref.trajectory(lambda s, x, u: ref.Otter().f(s, x, u, current), x0, [(10.0, (80.0, 60.0))])
    got = np.r_[a["eta6"][-1, 0] * FLIP, a["nu6"][-1, 0] * FLIP]
    assert np.abs(got[0:3] - want[0, 0:3]).max() < 7e-8            # measured 7.0e-9 m
    assert np.abs(_wrap(got[3:6] - want[0, 3:6])).max() < 7e-9     # measured 6.8e-10 rad


def test_a_6_dof_hull_defined_in_toml_alone_runs_in_a_scenario_next_to_cybership2():
    from pathlib import Path
    boat6 = Path(__file__).resolve().parents[1] / "examples" / "vessels" / "boat6"
    vessel = OTTER_VESSEL.replace('name = "otter0"', 'name = "b6"').replace('model = "otter"', f'model = "{boat6}"')
    a = _arrays(MIXED.format(duration=2.0, vessels=CS2 + vessel))
    assert a["eta6"].shape == (101, 2, 6) and np.isfinite(a["eta6"][:, 1]).all()
    assert a["eta"][-1, 1, 0] > 0.1 and np.isnan(a["eta6"][:, 0]).all()   # it moves ahead on its propellers
