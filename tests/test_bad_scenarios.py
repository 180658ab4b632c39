"""Every bad scenario is refused by ``scenario.load`` with the whole key path, before any MuJoCo
model is built, and by the CLI with one line and exit code 2 (no traceback)."""
import pytest

from usv_mj import cli, scenario
from usv_mj.scenario import ScenarioError

_VESSEL = '''
[[vessels]]
name = "usv0"
eta0 = [0.0, 2.0, 0.0]
reference = {{ kind = "paper_td2" }}
observer = {{ kind = "ftdo" }}
controller = {{ kind = "ftfism" {controller} }}
{extra}
'''


def vessel(controller="", extra=""):
    return _VESSEL.format(controller=controller, extra=extra)


def one(line):
    """The base closed-loop vessel with one more line."""
    return vessel(extra=line)


# (case id, scenario text, the key path and value the one-line error must name)
CASES = [
    ("unknown top key", "colour = 1\n" + vessel(), "colour: unknown key; expected one of"),
    ("unknown vessel key", one("speed = 1.0"), "vessels[0].speed: unknown key; expected one of"),
    ("unknown controller kind", vessel().replace('"ftfism"', '"bogus"'),
     "vessels[0].controller.kind = 'bogus': unknown controller kind; expected one of"),
    ("controller without kind", vessel().replace('kind = "ftfism" ', 'k_s = 1.0'), "vessels[0].controller.kind: missing"),
    ("negative gain", vessel(', k_s = -1.0'), "vessels[0].controller.k_s = -1.0: expected a number > 0"),
    ("string gain", vessel(', k_s = "abc"'), "vessels[0].controller.k_s = 'abc': expected"),
    ("bool gain", vessel(', a1 = true'), "vessels[0].controller.a1 = True: expected"),
    ("exponent out of range", vessel(', theta1 = 1.5'), "vessels[0].controller.theta1"),
    ("even exponent integer", vessel(', m = 4'), "vessels[0].controller.m = 4: expected"),
    ("unknown gain", vessel(', k_z = 1.0'), "vessels[0].controller.k_z: unknown key; expected one of"),
    ("tau_max a table", vessel(', tau_max = { x = 1 }'), "vessels[0].controller.tau_max = {'x': 1}: expected"),
    ("tau_max too short", vessel(', tau_max = [1.0, 2.0]'), "vessels[0].controller.tau_max = [1.0, 2.0]: expected"),
    ("tau_max a bool", vessel(', tau_max = [true, 1.0, 1.0]'), "vessels[0].controller.tau_max[0] = True: expected"),
    ("open-loop tau a date", one("").replace('{ kind = "ftfism"  }', '{ kind = "open_loop", tau = [2020-01-01, 0.0, 0.0] }'),
     "vessels[0].controller.tau[0] = datetime.date(2020, 1, 1): expected"),
    ("unknown observer kind", vessel().replace('"ftdo"', '"kalman"'),
     "vessels[0].observer.kind = 'kalman': unknown observer kind; expected one of"),
    ("negative observer gain", vessel().replace('{ kind = "ftdo" }', '{ kind = "ftdo", alpha1 = -1.0 }'),
     "vessels[0].observer.alpha1 = -1.0: expected"),
    ("eso bandwidth zero", vessel().replace('{ kind = "ftdo" }', '{ kind = "eso", omega0 = 0.0 }'),
     "vessels[0].observer.omega0 = 0.0: expected"),
    ("circle radius a string", vessel().replace('{ kind = "paper_td2" }', '{ kind = "circle", radius = "big" }'),
     "vessels[0].reference.radius = 'big': expected"),
    ("circle center a table", vessel().replace('{ kind = "paper_td2" }', '{ kind = "circle", center = { x = 1 } }'),
     "vessels[0].reference.center = {'x': 1}: expected"),
    ("line heading a list", vessel().replace('{ kind = "paper_td2" }', '{ kind = "line", heading = [true] }'),
     "vessels[0].reference.heading = [True]: expected"),
    ("line heading nan", vessel().replace('{ kind = "paper_td2" }', '{ kind = "line", heading = nan }'),
     "vessels[0].reference.heading = nan: expected"),
    ("waypoints without points", vessel().replace('{ kind = "paper_td2" }', '{ kind = "waypoints" }'),
     "vessels[0].reference.times: missing"),
    ("unknown disturbance kind", one('disturbance = { kind = "tsunami" }'),
     "vessels[0].disturbance.kind = 'tsunami': unknown disturbance kind; expected one of"),
    ("negative wave height", one('disturbance = [{ kind = "none" }, { kind = "waves", hs = -1.0 }]'),
     "vessels[0].disturbance[1].hs = -1.0: expected"),
    ("too many wave components", one('disturbance = { kind = "waves", hs = 0.5, tp = 3.0, n_frequencies = 100000 }'),
     "vessels[0].disturbance.n_frequencies = 100000: expected"),
    ("huge sensor buffer", one("sensors = { buffer = 1e12 }"), "vessels[0].sensors.buffer = 1000000000000.0: expected"),
    ("unknown actuator kind", one('actuators = { kind = "azimuth" }'),
     "vessels[0].actuators.kind = 'azimuth': unknown actuator kind; expected one of generalized, propellers, thrusters"),
    ("actuator layout the vessel has not", one('actuators = { kind = "thrusters", layout = "viknes" }'),
     "vessels[0].actuators.layout = 'viknes': expected a thruster layout of cybership2: full, underactuated"),
    ("negative generalized limit", one('actuators = { kind = "generalized", limits = [1.0, -1.0, 1.0] }'),
     "vessels[0].actuators.limits[1] = -1.0: expected a number > 0"),
    ("unknown vessel model", one('model = "viknes830"'), "vessels[0].model = 'viknes830': unknown vessel"),
    ("unknown hull parameter", one("params = { X_q = 1.0 }"), "vessels[0].params.X_q: unknown hull parameter"),
    ("indefinite mass matrix", one("params = { x_g = 0.46 }"), "vessels[0].params: mass matrix not positive definite"),
    ("hull parameter a string", one('params = { m = "heavy" }'), "vessels[0].params.m = 'heavy': expected a finite number"),
    ("short eta0", vessel().replace("eta0 = [0.0, 2.0, 0.0]", "eta0 = [0.0, 2.0]"),
     "vessels[0].eta0 = [0.0, 2.0]: expected a list of 3"),
    ("string in nu0", one('nu0 = [1.0, "a", 0.0]'), "vessels[0].nu0[1] = 'a': expected"),
    ("zero timestep", "[simulation]\ntimestep = 0.0\n" + vessel(), "simulation.timestep = 0.0: expected a number >= 1e-05"),
    ("timestep below the floor", "[simulation]\ntimestep = 1e-12\n" + vessel(), "simulation.timestep = 1e-12: expected"),
    ("control rate not dividing", "[simulation]\ncontrol_rate = 300.0\n" + vessel(),
     "simulation.control_rate = 300.0: expected the physics rate 1000 Hz divided by a whole number"),
    ("negative seed", "[simulation]\nseed = -1\n" + vessel(), "simulation.seed = -1: expected an integer >= 0"),
    ("unknown integrator", "[simulation]\nintegrator = \"RK5\"\n" + vessel(), "simulation.integrator = 'RK5': expected one of"),
    ("formation leader not a vessel", '[formation]\nleader = "usv9"\n' + vessel(), "formation.leader = 'usv9'"),
    ("formation spacing negative", '[formation]\nleader = "usv0"\nspacing = -1.0\n' + vessel(),
     "formation.spacing = -1.0: expected a number > 0"),
    ("formation spacing a string", '[formation]\nleader = "usv0"\nspacing = "x"\n' + vessel(), "formation.spacing = 'x'"),
    ("obstacle with a negative size", vessel() + '[[obstacles]]\nkind = "box"\npos = [1.0, 1.0]\nsize = [-1.0, 1.0]\n',
     "obstacles[0].size[0] = -1.0: expected a number > 0"),
    ("obstacle named like a vessel", vessel() + '[[obstacles]]\nkind = "sphere"\nname = "usv0"\npos = [1.0, 1.0]\n',
     "obstacles[0].name = 'usv0': expected a name no vessel"),
    ("obstacle name a number", vessel() + '[[obstacles]]\nkind = "sphere"\nname = 5\npos = [1.0, 1.0]\n',
     "obstacles[0].name = 5: expected a string"),
    ("vessel named world", vessel().replace('name = "usv0"', 'name = "world"'), "vessels[0].name = 'world'"),
    ("duplicate vessel names", vessel() + vessel(), "vessels[1].name = 'usv0': expected a unique name"),
    ("too many vessels", "".join(f'[[vessels]]\nname = "v{i}"\n' for i in range(1001)), "vessels: 1001 vessels: expected at most 1000"),
    ("nesting too deep", "x = " + "[" * 100 + "]" * 100 + "\n" + vessel(), "nested"),
    ("video width zero", "[video]\nwidth = 0\n" + vessel(), "video.width = 0: expected an integer >= 16"),
    ("video chase camera of nobody", '[video]\ncamera = "chase:nobody"\n' + vessel(), "video.camera = 'chase:nobody'"),
    ("closed loop without a reference", vessel().replace('reference = { kind = "paper_td2" }\n', ""),
     "vessels[0].reference: missing; controller 'ftfism' tracks a reference"),
]


def test_at_least_thirty_cases():
    assert len(CASES) >= 30 and len({c[0] for c in CASES}) == len(CASES)


@pytest.mark.parametrize("text, expected", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_load_names_the_key_path(tmp_path, text, expected):
    path = tmp_path / "s.toml"
    path.write_text(text)
    with pytest.raises(ScenarioError) as info:
        scenario.load(path)
    message = str(info.value)
    assert message.startswith(f"{path}: "), message
    assert expected in message, message
    assert "\n" not in message


@pytest.mark.parametrize("text, expected", [c[1:] for c in CASES[::4]], ids=[c[0] for c in CASES[::4]])
def test_cli_one_line_exit_2(tmp_path, capsys, text, expected):
    path = tmp_path / "s.toml"
    path.write_text(text)
    out = tmp_path / "out"
    assert cli.main(["run", str(path), "--out", str(out), "--quiet"]) == cli.EXIT_USAGE
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and expected in err and "Traceback" not in err
    assert not out.exists() or not any(out.iterdir())  # nothing written


def test_every_bundled_scenario_loads():
    for name in scenario.bundled():
        if not name.startswith("sweep_"):
            assert scenario.load(name).vessels
