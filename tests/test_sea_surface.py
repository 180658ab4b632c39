"""The sea surface of a run with waves: the log's components are the physics' own, and the MCAP
scene and the video show the elevation field ``Waves.elevation`` computes."""
from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from mcap.reader import make_reader
from test_video_sea import _dark_fraction, _frames, _MAX_DARK_FRACTION

from usv_mj import rendering, run
from usv_mj import scenario as scenarios
from usv_mj.environment.waves import BoxHull, Waves, WaveSpectrum
from usv_mj.recording import sea as sea_log

rendering.select_backend()

import mujoco  # noqa: E402

from usv_mj.rendering.backend import gl_context_class  # noqa: E402
from usv_mj.rendering.sea_surface import SeaSurface  # noqa: E402

_DURATION_S = 3.0
_ATOL_GRID_M = 1e-12  # separable grid vs Waves.elevation; measured <= 3e-14 m at |x| ~ 2 km, t = 1000 s
_W, _H, _FPS = 320, 240, 4


@pytest.fixture(scope="module")
def storm(tmp_path_factory):
    """station_keeping_storm (JSONSWAP H_s = 2 cm, T_p = 0.9 s, 250 components), 3 s, logged."""
    out = tmp_path_factory.mktemp("storm")
    scenario = scenarios.load("station_keeping_storm").with_simulation(duration=_DURATION_S)
    result, _ = run.simulate(scenario, out)
    waves = [m for m, _ in result.simulation.environment.forces if isinstance(m, Waves)]
    assert len(waves) == 1
    return result.simulation, waves[0], out / "run.mcap"


def test_the_logged_components_are_the_models_bit_exact(storm):
    sim, waves, log = storm
    (sea,) = sea_log.read_components(log)
    for name in ("omega", "theta", "phase", "amplitude"):
        np.testing.assert_array_equal(getattr(sea, name), getattr(waves, name))
    assert sea.omega.size == 250 and sea.g == waves.hulls[0].g and sea.vessels == ("usv0",)
    assert sea.spectrum["hs"] == 0.02 and sea.spectrum["tp"] == 0.9 and sea.spectrum["kind"] == "jonswap"
    assert sea.hs == pytest.approx(0.02, rel=2e-3)  # 4 sqrt(sum a^2 / 2); measured 0.019994 (bins of m0)


def test_the_components_schema_names_every_unit(storm):
    _, _, log = storm
    with open(log, "rb") as f:
        schema = next(s for s, c, _ in make_reader(f).iter_messages(topics=[sea_log.COMPONENTS_TOPIC]))
    assert schema.name == "usv_mj.SeaComponents" and schema.encoding == "jsonschema"
    fields = json.loads(schema.data)["properties"]["seas"]["items"]["properties"]
    units = {name: fields[name]["description"] for name in ("omega", "theta", "phase", "amplitude", "g")}
    for name, unit in (("omega", "[rad/s]"), ("theta", "[rad]"), ("phase", "[rad]"), ("amplitude", "[m]"),
                       ("g", "[m/s^2]")):
        assert unit in units[name]


def _reference_sea(seed=3):
    return Waves(spectrum=WaveSpectrum(hs=0.5, tp=3.0), hull=BoxHull(L=2.0, B=1.0, T=0.3),
                 rng=np.random.default_rng(seed))


@pytest.mark.parametrize("t, centre", [(0.0, (0.0, 0.0)), (119.7, (240.0, -37.0)), (1000.0, (1e3, -2e3))])
def test_the_grid_elevation_equals_waves_elevation(t, centre):
    waves = _reference_sea()
    sea = sea_log.SeaComponents.of(waves)
    xs, ys, zeta = sea_log.surface_grid(sea, t, np.array([centre]))
    X, Y = np.meshgrid(xs, ys)
    np.testing.assert_allclose(zeta, waves.elevation(t, np.stack([X, Y], axis=-1)), rtol=0, atol=_ATOL_GRID_M)
    assert np.ptp(zeta) > 0.3  # a real sea on the grid, not zeros


def test_the_surface_messages_decode_and_their_heights_are_the_elevation(storm):
    _, waves, log = storm
    n, times = 0, []
    with open(log, "rb") as f:
        for schema, _, message in make_reader(f).iter_messages(topics=[sea_log.SURFACE_TOPIC]):
            assert schema.name == "foxglove.SceneUpdate"
            update = SceneUpdate.FromString(message.data)
            (entity,) = update.entities
            assert (entity.id, entity.frame_id) == ("sea", "world")
            assert entity.timestamp.ToNanoseconds() == message.log_time
            (tri,) = entity.triangles
            p = np.array([(q.x, q.y, q.z) for q in tri.points])
            assert len(p) == sea_log.SURFACE_POINTS ** 2
            assert len(tri.indices) == 6 * (sea_log.SURFACE_POINTS - 1) ** 2 and max(tri.indices) == len(p) - 1
            t = message.log_time * 1e-9
            np.testing.assert_allclose(p[:, 2], waves.elevation(t, p[:, :2]), rtol=0, atol=_ATOL_GRID_M)
            times.append(t)
            n += 1
    assert n == int(_DURATION_S * sea_log.SURFACE_HZ) + 1
    np.testing.assert_allclose(np.diff(times), 1.0 / sea_log.SURFACE_HZ, atol=1e-9)


def test_a_flat_sea_run_logs_no_sea(tmp_path):
    scenario = scenarios.load("paper_fig13_15_formation").with_simulation(duration=0.2)
    run.simulate(scenario, tmp_path)
    assert sea_log.read_components(tmp_path / "run.mcap") == []
    with open(tmp_path / "run.mcap", "rb") as f:
        topics = {c.topic for c in make_reader(f).get_summary().channels.values()}
    assert not {sea_log.COMPONENTS_TOPIC, sea_log.SURFACE_TOPIC} & topics


def test_the_rendered_heights_are_the_elevation_to_float32(storm):
    """The height field's vertices, placed as MuJoCo draws them (x, y from its size and the geom's
    position, z = pos_z + data size_z), against Waves.elevation at those points."""
    sim, waves, log = storm
    (sea,) = sea_log.read_components(log)
    surface = SeaSurface(sim.model, sea)
    assert surface.active
    gl = gl_context_class(rendering.select_backend())(64, 64)
    gl.make_current()
    con = mujoco.MjrContext(surface.assets, mujoco.mjtFontScale.mjFONTSCALE_100)
    try:
        worst = []
        for t, centre in ((0.5, (0.3, -0.2)), (2.75, (40.0, 12.0))):
            surface.update(t, centre, 5.0, con)
            m, h = surface.assets, surface.hfield
            nrow, ncol = int(m.hfield_nrow[h]), int(m.hfield_ncol[h])
            sx, sy, sz = m.hfield_size[h, :3]
            cx, cy = 0.5 * (surface.xs[0] + surface.xs[-1]), 0.5 * (surface.ys[0] + surface.ys[-1])
            x = cx + np.linspace(-sx, sx, ncol)
            y = cy + np.linspace(-sy, sy, nrow)
            data = m.hfield_data[m.hfield_adr[h]:m.hfield_adr[h] + nrow * ncol].reshape(nrow, ncol)
            z = surface.z_min + data.astype(float) * sz
            X, Y = np.meshgrid(x, y)
            zeta = waves.elevation(t, np.stack([X, Y], axis=-1))
            np.testing.assert_allclose(surface.heights(), z, rtol=0, atol=1e-15)
            quantum = float(sz) * 2.0 ** -23  # float32 data in [0, 1], rounded: <= half an ulp at 1
            worst.append(float(np.abs(z - zeta).max()) / quantum)
            assert np.abs(z - zeta).max() <= quantum, (np.abs(z - zeta).max(), quantum)  # measured 0.25 quanta
        print(f"rendered heights - elevation: <= {max(worst):.2f} float32 quanta (span 2^-23)")
    finally:
        con.free()
        gl.free()


def _mode_fraction(pixels: np.ndarray) -> float:
    """The share of ``pixels`` (..., 3) that have the most common colour."""
    _, counts = np.unique(pixels.reshape(-1, 3), axis=0, return_counts=True)
    return float(counts.max() / counts.sum())


def test_a_sea_state_frame_shows_moving_waves_and_no_frame_is_black(storm, tmp_path):
    """Top camera, no annotations; the water below the hull. Against the same log rendered flat
    (the plane) and with every amplitude zeroed (the same pipeline, no waves)."""
    sim, _, log = storm
    (sea,) = sea_log.read_components(log)
    seas = {"sea": sea, "calm": dataclasses.replace(sea, amplitude=np.zeros_like(sea.amplitude)), "flat": None}
    frames = {}
    for name, components in seas.items():
        path = tmp_path / f"{name}.mp4"
        rendering.render_log(sim.model, log, path, fps=_FPS, width=_W, height=_H, annotate=False, sea=components)
        frames[name] = np.stack(_frames(path))
    assert max(_dark_fraction(f) for f in frames["sea"]) < _MAX_DARK_FRACTION
    water = {k: f[:, int(0.62 * _H):, :].astype(float) for k, f in frames.items()}
    moving = {k: float(np.abs(np.diff(w.mean(axis=3), axis=0)).mean()) for k, w in water.items()}
    vs_flat = float(np.abs(water["sea"] - water["flat"]).mean())
    mode = max(_mode_fraction(f) for f in frames["sea"][:, int(0.62 * _H):])
    print(f"water: frame-to-frame |d luma| {moving['sea']:.2f} (sea), {moving['calm']:.2f} (calm), "
          f"{moving['flat']:.2f} (flat); |sea - flat| {vs_flat:.1f}; most common colour {mode:.3f} of the pixels")
    assert moving["sea"] > 1.0 and moving["calm"] < 0.05   # measured 3.6 and 0.0
    assert vs_flat > 10.0                                   # measured 62 (plain colour vs the texture)
    assert mode < 0.5                                       # not one colour; measured 0.08


@pytest.mark.parametrize("payload, match", [
    (b'{"t": 0, "seas": [{"omega": [1, 2], "theta": [0], "phase": [0], "amplitude": [0], "g": 9.81}]}',
     "equal-length"),
    (b'{"t": 0, "seas": [{"omega": [1], "theta": [0], "phase": [0], "amplitude": [NaN], "g": 9.81}]}', "finite"),
    (b'{"t": 0}', "KeyError"),
    (b'[' * 100_000, "not a list of seas"),
])
def test_a_hostile_components_message_is_refused_in_one_line(tmp_path, payload, match):
    from usv_mj.recording import LogError, Recorder
    path = tmp_path / "bad.mcap"
    with Recorder(path, vessels=["usv0"]) as rec:
        rec.write_json(0.0, sea_log.COMPONENTS_TOPIC, payload, sea_log.COMPONENTS_SCHEMA_NAME, b"{}")
    with pytest.raises(LogError, match=match):
        sea_log.read_components(path)
