"""A vessel defined in TOML alone (issue 15, item 5): Fossen-style [hull], generated MJCF
(usv_mj/vessel_mjcf.py), named by path from a scenario; refusals are one line naming the key."""
import functools
import os
import re
import subprocess
import sys
import warnings
from pathlib import Path

import mujoco
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from usv_mj import hydrodynamics as hd
from usv_mj import scenario, sim, vessels
from usv_mj.actuation import configuration_matrix
from usv_mj.scene import SceneVessel, build_scene
from usv_mj.specs import SpecError

ROOT = Path(__file__).resolve().parent.parent
EXAMPLE = ROOT / "examples" / "vessels" / "harbour_usv"
EXAMPLE_TEXT = (EXAMPLE / "vessel.toml").read_text()
_ATOL_B = 1e-12  # B from MuJoCo's site transmission vs the closed form: measured 0.0 (they round alike here)


@pytest.fixture(scope="module", autouse=True)
def _cache(tmp_path_factory):
    """Generated MJCF goes to a cache of this test module, not the user's ~/.cache."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("USV_MJ_CACHE", str(tmp_path_factory.mktemp("vessel_cache")))
        yield


def _vessel_folder(tmp_path: Path, text: str, name: str = "harbour_usv") -> Path:
    folder = tmp_path / name
    folder.mkdir(exist_ok=True)
    (folder / "vessel.toml").write_text(text)
    return folder


def _cybership_copy(tmp_path: Path) -> Path:
    """CyberShip II's vessel.toml with no mjcf/scene keys: its MJCF is generated."""
    text = (vessels.MODELS_DIR / "cybership2" / "vessel.toml").read_text()
    text = re.sub(r"^(mjcf|scene) = .*\n", "", text, flags=re.M).replace('name = "cybership2"', 'name = "cs2_toml"')
    return _vessel_folder(tmp_path, text, "cs2_toml")


def test_the_example_scenario_runs_its_toml_hull():
    sc = scenario.load("toml_hull")
    definition = sc.vessels[0].definition
    assert definition.folder == EXAMPLE and definition.mjcf.name == "harbour_usv.xml"
    result = sim.Simulation(sc).run(duration=20.0).arrays
    nu = result["nu"][-1, 0]
    assert np.all(np.isfinite(result["eta"]))
    # X = 80 N against X_u u + X_uu u|u| = -33 u - 20 u^2 gives 1.372 m/s straight ahead; the turn
    # (r > 0 from N = 20 N m) and the drift angle take a little of it (measured u = 1.43 m/s at 20 s)
    assert 1.0 < nu[0] < 1.6 and nu[2] > 0.05
    # the allocation puts [80, 0, 20] on the twin propellers: 15 N port, 65 N starboard
    np.testing.assert_allclose(result["ctrl"][-1, 0], [15.0, 65.0], atol=1e-6)


def test_generated_mjcf_keeps_the_vessel_contract():
    definition = vessels.load(EXAMPLE)
    spec = mujoco.MjSpec.from_file(str(definition.scene))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        model = spec.compile()
        data = mujoco.MjData(model)
        mujoco.mj_step(model, data)
    assert [model.joint(i).name for i in range(model.njnt)] == ["x", "y", "yaw"]
    assert {model.actuator(i).name for i in range(model.nu)} == {"tau_x", "tau_y", "tau_n", "thruster_port", "thruster_stbd"}
    assert {"water", "hull_collision", "hull_visual"} <= {model.geom(i).name for i in range(model.ngeom)}
    assert {"top", "overview"} <= {model.camera(i).name for i in range(model.ncam)}
    layout = definition.layout()
    scene = build_scene([SceneVessel(name="usv0", definition=definition, params=definition.hull,
                                     actuators=definition.actuator_names("thrusters"))])
    from usv_mj.coupling import configuration_matrices
    ids = np.array([[scene.actuator(f"usv0_thruster_{n}").id for n in layout.names]])
    bmat = configuration_matrices(scene, np.array([0]), ids)[0]
    np.testing.assert_allclose(bmat, configuration_matrix(layout), rtol=0, atol=_ATOL_B)
    np.testing.assert_array_equal(scene.actuator_ctrlrange[ids[0]], np.stack([layout.f_min, layout.f_max], axis=1))
    # MuJoCo's rigid-body mass matrix of the planar joints is Fossen's M_RB about the origin
    d = mujoco.MjData(scene)
    mujoco.mj_forward(scene, d)
    full = np.zeros((scene.nv, scene.nv))
    mujoco.mj_fullM(scene, d, full)
    np.testing.assert_allclose(full, hd.rigid_body_mass_matrix(definition.hull), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("name, duration", [("open_loop_turn", 10.0), ("paper_fig07_09_backstepping_realistic", 5.0)])
def test_cybership2_from_toml_alone_is_bit_identical_to_the_bundled_one(tmp_path, name, duration):
    """Generated MJCF (bow thruster site by xyaxes as in cybership2.xml; thrusters, wind, waves and
    sensors in the second scenario): the logged state is the same to the bit (measured over 20 s)."""
    folder = _cybership_copy(tmp_path)
    path = scenario.resolve(name)
    text = path.read_text()
    copy = (text.replace('model = "cybership2"', f'model = "{folder}"') if 'model = "cybership2"' in text
            else text.replace('name = "usv0"', f'name = "usv0"\nmodel = "{folder}"'))
    bundled, ours = scenario.load(name), scenario.parse(copy, str(tmp_path / "copy.toml"))
    assert ours.vessels[0].definition.mjcf.parent != vessels.MODELS_DIR / "cybership2"
    a = sim.Simulation(bundled).run(duration=duration).arrays
    b = sim.Simulation(ours).run(duration=duration).arrays
    assert set(a) == set(b)
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)


# (edit of the example's vessel.toml, the key path and message the one-line refusal must name)
REFUSALS = [
    ("N_rdot = -84.4", "N_rdot = 100.0", r"hull\.N_rdot = 100\.0: M = M_RB \+ M_A not positive definite \(eigenvalue -"),
    ("x_g = 0.05 ", "x_g = 0.9 ", r"hull\.I_z = 84\.75: expected a yaw inertia about the body origin above m x_g\^2 = 121\.5"),
    ("Y_rdot = 0.0 ", "Y_rdot = 300.0 ", r"hull\.Y_rdot = 300\.0: M = M_RB \+ M_A not symmetric; expected Y_rdot = N_vdot = 0\.0"),
    ("N_vdot = 0.0 ", "N_vdot = 2.0 ", r"hull\.N_vdot = 2\.0: M = M_RB \+ M_A not symmetric; expected N_vdot = Y_rdot = 0\.0"),
    ("X_u = -33.0", "X_u = 5.0", r"hull\.X_u = 5\.0: linear damping not dissipative"),
    ("Y_r = 0.0 ", "Y_r = 500.0 ", r"hull\.Y_r = 500\.0: linear damping not dissipative"),
    ("X_uu = -20.0", "X_uu = 20.0", r"hull\.X_uu = 20\.0: damping not passive: nu\^T D\(nu\) nu = .* at nu = \[-?5\.0"),
    ("N_r = -170.0 ", "", r"hull\.N_r: missing"),
    ("X_uu = -20.0", "X_vv = -20.0", r"hull\.X_vv: unknown hull parameter"),
    ('visual = "capsule"', 'visual = "capsule"\ncolor = [1.0, 0.0, 0.0, 1.0]', r"geometry\.color: unknown key"),
    ("beam = 1.2 ", "beam = -1.2 ", r"geometry\.beam = -1\.2: expected a number > 0"),
    ("length = 3.0 ", "length = 1.0 ", r"geometry\.beam = 1\.2: expected a beam < length 1 m for a capsule visual"),
    ('collision = "box"', 'collision = "sphere"', r"geometry\.collision = 'sphere': expected one of 'capsule', 'box'"),
    ("[[-1.4, 0.4], [-1.4, -0.4]]", "[[-2.0, 0.4], [-1.4, -0.4]]", r"thrusters\.twin\.positions\[0\] = \[-2\.0, 0\.4\]: expected a point on the hull"),
    ("k_forward = [0.16, 0.16]", "k_forward = [0.16, 0.16, 0.16]", r"thrusters\.twin\.k_forward = \[0\.16, 0\.16, 0\.16\]: expected 2 entries, one per thruster"),
    ('dynamics = "planar_3dof"', 'dynamics = "planar_3dof"\nmjcf = "harbour_usv.xml"', r"scene: missing; give both mjcf and scene, or neither"),
    ("[envelope]", "[envelop]", r"envelop: unknown key"),
]


@pytest.mark.parametrize("old, new, match", REFUSALS, ids=[r[2].split(":")[0].replace("\\", "") for r in REFUSALS])
def test_a_bad_vessel_toml_is_refused_in_one_line_naming_the_key(tmp_path, old, new, match):
    assert EXAMPLE_TEXT.count(old) == 1, old
    folder = _vessel_folder(tmp_path, EXAMPLE_TEXT.replace(old, new))
    with pytest.raises(SpecError, match=match) as info:
        vessels.load(folder)
    message = str(info.value)
    assert message.startswith(f"{folder / 'vessel.toml'}: ") and "\n" not in message


def test_a_scenario_names_a_vessel_by_folder_or_toml_relative_to_itself(tmp_path):
    (tmp_path / "boats").mkdir()
    _vessel_folder(tmp_path / "boats", EXAMPLE_TEXT)
    text = (ROOT / "scenarios" / "toml_hull.toml").read_text()
    for model in ("boats/harbour_usv", "boats/harbour_usv/vessel.toml", "./boats/harbour_usv"):
        sc = scenario.parse(text.replace('"../examples/vessels/harbour_usv"', f'"{model}"'), str(tmp_path / "s.toml"))
        assert sc.vessels[0].definition.folder.resolve() == (tmp_path / "boats" / "harbour_usv").resolve()
    with pytest.raises(scenario.ScenarioError, match=r"s\.toml: vessels\[0\]\.model = '.*/nowhere': expected a "
                       r"registered vessel name, a vessel folder holding vessel\.toml or a vessel \.toml file"):
        scenario.parse(text.replace('"../examples/vessels/harbour_usv"', '"nowhere/"'), str(tmp_path / "s.toml"))


def test_cli_refuses_an_indefinite_hull_with_exit_2_one_line_and_writes_nothing(tmp_path):
    folder = _vessel_folder(tmp_path, EXAMPLE_TEXT.replace("N_rdot = -84.4", "N_rdot = 100.0"))
    text = (ROOT / "scenarios" / "toml_hull.toml").read_text().replace('"../examples/vessels/harbour_usv"',
                                                                        '"./harbour_usv"')
    path = tmp_path / "bad.toml"
    path.write_text(text)
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "usv_mj.cli", "run", str(path), "--out", str(out)],
                          capture_output=True, text=True, cwd=ROOT,
                          env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr and proc.stderr.strip().count("\n") == 0, proc.stderr
    assert str(path) in proc.stderr and "vessels[0].model" in proc.stderr
    assert f"{folder / 'vessel.toml'}: hull.N_rdot = 100.0: M = M_RB + M_A not positive definite" in proc.stderr
    assert not out.exists()


_SPEED = st.floats(-3.0, 3.0, allow_nan=False)


@functools.cache
def _example_hull() -> hd.HullParams:
    return vessels.load(EXAMPLE).hull


@settings(max_examples=200, deadline=None)
@given(u=_SPEED, v=_SPEED, r=st.floats(-2.0, 2.0, allow_nan=False))
def test_invariants_of_the_generated_vessel(u, v, r):
    """M = M^T > 0, nu^T C(nu) nu = 0 (C skew-symmetric) and nu^T D(nu) nu > 0 for nu != 0."""
    hull = _example_hull()
    nu = np.array([u, v, r])
    mass = hd.mass_matrix(hull)
    np.testing.assert_array_equal(mass, mass.T)
    assert np.linalg.eigvalsh(mass).min() > 0
    c = hd.coriolis(hull, nu)
    np.testing.assert_allclose(c, -c.T, rtol=0, atol=0)
    assert abs(nu @ c @ nu) <= 1e-9 * max(1.0, float(nu @ nu)) * np.abs(mass).max()
    if np.linalg.norm(nu) > 1e-6:
        assert nu @ hd.damping(hull, nu) @ nu > 0


def test_the_readme_example_vessel_loads_and_runs(tmp_path):
    """README "Add a vessel in TOML alone": the complete example is a vessel that runs."""
    readme = (ROOT / "README.md").read_text()
    block = next(b for b in re.findall(r"```toml\n(.*?)```", readme, flags=re.S) if 'name = "my_usv"' in b)
    (tmp_path / "boats").mkdir()
    folder = _vessel_folder(tmp_path / "boats", re.sub(r"^  ", "", block, flags=re.M), "my_usv")
    text = (ROOT / "scenarios" / "toml_hull.toml").read_text().replace('"../examples/vessels/harbour_usv"',
                                                                        '"boats/my_usv/vessel.toml"')
    sc = scenario.parse(text, str(tmp_path / "s.toml"))
    assert sc.vessels[0].definition.folder == folder
    assert np.all(np.isfinite(sim.Simulation(sc).run(duration=2.0).arrays["eta"]))


# -- fossen_6dof: Fossen's 6-DOF matrices in TOML, run by the Otter's kernel (usv_mj/fossen6.py) --

def _toml(value) -> str:
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    return repr(float(value)) if isinstance(value, float) else repr(value)


def _otter_as_fossen6(tmp_path: Path) -> Path:
    """The bundled Otter's derived matrices written as a fossen_6dof vessel.toml (generated MJCF)."""
    o = vessels.get("otter").hull
    p = o.params
    hull = dict(m=o.m_total, r_g=o.r_g, I_g=o.I_g, M_A=np.diag(o.M_A), D=np.diag(o.D), N_rr_factor=p.N_rr_factor,
                G=o.G, Cd_2D=o.Cd_2D, draft=o.draft, n_strips=p.n_strips, m_p=p.m_p, r_p=list(p.r_p), rho=p.rho,
                rho_crossflow=p.rho_crossflow, g=p.g)
    props = dict(x=-1.0, y=[o.l1, o.l2], k_pos=p.k_pos, k_neg=p.k_neg, T_n=p.T_n, n_max=o.n_max, n_min=o.n_min)
    lines = ['name = "otter6"', 'dynamics = "fossen_6dof"', "[hull]", *(f"{k} = {_toml(v)}" for k, v in hull.items()),
             "[propellers]", *(f"{k} = {_toml(v)}" for k, v in props.items()),
             "[geometry]", "length = 2.0", "beam = 1.08", "height = 0.6", 'collision = "box"']
    return _vessel_folder(tmp_path, "\n".join(lines) + "\n", "otter6")


def _plant_run(definition, schedule, seconds_each: float) -> np.ndarray:
    from usv_mj.coupling6 import OtterPlant
    plant = OtterPlant(definition)
    out = []
    for n_cmd in schedule:
        for _ in range(int(round(seconds_each / 0.1))):
            plant.step(n_cmd, 100)
            out.append(np.concatenate(plant.state()))
    return np.array(out)


def test_the_otter_as_fossen6_matrices_packs_and_runs_bit_identically(tmp_path):
    """Every number of the packed kernel array is the bundled Otter's, and so is the trajectory
    through OtterPlant (propeller steps, straight and turning, heave/roll/pitch; measured: identical)."""
    bundled, ours = vessels.get("otter"), vessels.load(_otter_as_fossen6(tmp_path))
    assert ours.dynamics == "otter_6dof" and ours.mjcf.name == "otter6.xml"
    np.testing.assert_array_equal(ours.hull.packed(), bundled.hull.packed())
    schedule = [(100.0, 100.0), (60.0, 95.0), (-50.0, 80.0)]
    np.testing.assert_array_equal(_plant_run(ours, schedule, 1.5), _plant_run(bundled, schedule, 1.5))


_BOAT6 = (ROOT / "examples" / "vessels" / "boat6" / "vessel.toml").read_text()


def test_a_fossen6_hull_from_the_waterplane_heaves_at_its_natural_period(tmp_path):
    """Heave decoupled (x_g = y_g = 0, LCF = 0): M33 z'' + D33 z' + G33 z = 0, G33 = rho g A_wp;
    the damped period 2 pi / (w_n sqrt(1 - zeta^2)) of a free decay from 5 cm (0.587 s; measured error 1.6e-8)."""
    from usv_mj.coupling6 import OtterPlant
    definition = vessels.load(_vessel_folder(tmp_path, _BOAT6, "boat6"))
    m = definition.hull
    M33, D33, G33 = m.M[2, 2], m.D[2, 2], m.G[2, 2]
    assert G33 == 1025.0 * 9.81 * 2.4
    w_n = np.sqrt(G33 / M33)
    zeta = D33 / (2.0 * np.sqrt(M33 * G33))
    period = 2 * np.pi / (w_n * np.sqrt(1 - zeta ** 2))
    plant = OtterPlant(definition)
    plant.data.qpos[2] = -0.05  # MuJoCo z up: 5 cm down in NED
    z = []
    for _ in range(4000):
        plant.step((0.0, 0.0), 1)
        z.append(plant.state()[0][2])
    z = np.array(z)
    t = 0.001 * np.arange(1, z.size + 1)
    up = np.flatnonzero((z[:-1] < 0) & (z[1:] >= 0))
    crossings = t[up] - z[up] * 0.001 / (z[up + 1] - z[up])
    assert crossings.size >= 2
    measured = np.diff(crossings).mean()
    assert abs(measured / period - 1) < _RTOL_PERIOD, (measured, period)


_RTOL_PERIOD = 2e-7  # measured 1.6e-8: RK4 at 1 ms, zero crossings interpolated linearly


FOSSEN6_REFUSALS = [
    ("radii_of_gyration = [0.4, 0.7, 0.7]", "", r"hull\.radii_of_gyration: give either radii_of_gyration or I_g"),
    ("radii_of_gyration = [0.4, 0.7, 0.7]", "radii_of_gyration = [0.1, 0.1, 0.7]",
     r"hull\.radii_of_gyration = \[.*\]: principal inertias: expected positive, a \+ b >= c"),
    ("D = [40.0, 200.0, 300.0, 40.0, 150.0, 60.0]", "D = [40.0, 200.0, -300.0, 40.0, 150.0, 60.0]",
     r"hull\.D\[2\] = -300\.0: expected a number >= 0"),
    ("GM_L = 2.5", "", r"hull\.GM_L: missing; give the restoring matrix G, or A_wp, GM_T and GM_L"),
    ("y = [-0.35, 0.35]", "y = [0.35, -0.35]", r"propellers\.y = \[0\.35, -0\.35\]: expected \[port y < 0"),
    ("x = -1.2", "x = -2.0", r"propellers\.x = -2\.0: expected propellers on the hull"),
    ("y = [-0.35, 0.35]", "y = [-0.35, 0.35, 0.0]", r"propellers\.y = \[-0\.35, 0\.35, 0\.0\]: expected a list of 2"),
    ("T_n = 0.1", "T_n = 0.1\nrpm = 3", r"propellers\.rpm: unknown key"),
]


@pytest.mark.parametrize("old, new, match", FOSSEN6_REFUSALS, ids=[r[2].split(":")[0].replace("\\", "") for r in FOSSEN6_REFUSALS])
def test_a_bad_fossen6_vessel_is_refused_in_one_line_naming_the_key(tmp_path, old, new, match):
    assert _BOAT6.count(old) == 1, old
    folder = _vessel_folder(tmp_path, _BOAT6.replace(old, new), "boat6")
    with pytest.raises(SpecError, match=match) as info:
        vessels.load(folder)
    assert str(info.value).startswith(f"{folder / 'vessel.toml'}: ") and "\n" not in str(info.value)
