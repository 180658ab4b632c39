"""Waves that move a 6-DOF hull: the strip Froude-Krylov wrench (``usv_mj.environment.waves6``),
its entry into the Otter's MuJoCo run (``Coupling6.external_force``) and the hull's response in a sea.

References: the pressure integrated numerically (Gauss-Legendre) over every wetted face of the
strip boxes; the rectangle's closed form; scipy's DOP853 of Fossen's equations plus M^-1 tau; the
hull's linear transfer function (``waves6_harness.expected_spectra``).
"""
import math

import numpy as np
import pytest
from numpy.polynomial.legendre import leggauss

import waves6_harness as H
from usv_mj.environment.waves6 import StripHull, Waves6, force6, wrench_kernel
from usv_mj.specs import SpecError

HULL = H.OTTER.waves
_RNG = np.random.default_rng(15)


def _components(K, w=(1.0, 9.0)):
    return (_RNG.uniform(*w, K), _RNG.uniform(-math.pi, math.pi, K), _RNG.uniform(0, 2 * math.pi, K),
            _RNG.uniform(0.01, 0.1, K))


def _pose():
    return np.r_[_RNG.normal(size=2) * 3.0, 0.0, 0.0, 0.0, _RNG.uniform(-math.pi, math.pi)]


def _world_direction(beta, psi=0.0):
    """World direction (towards, from x to y) of a wave travelling at beta in BODY (FRD)."""
    return -beta - psi


# -- the wrench ---------------------------------------------------------------------------------
def test_flat_water_gives_exactly_zero_wrench():
    eta = np.array([_pose(), _pose()])
    assert not force6(([], [], [], []), HULL, 3.0, eta).any()
    omega, theta, phase, _ = _components(7)
    assert not force6((omega, theta, phase, np.zeros(7)), HULL, 3.0, eta).any()
    assert force6((omega, theta, phase, np.zeros(7)), HULL, 3.0, eta).shape == (2, 6)


def _quadrature(comp, hull, t, eta, n=40):
    """-int p n dS and -int p (r x n) dS over the bottom and four sides of every strip series' box."""
    om_, th, ph, a = comp
    k = om_ ** 2 / hull.g
    xg, wg = leggauss(n)
    c, s = math.cos(eta[5]), math.sin(eta[5])
    out = np.zeros(6)

    def face(x, y, d, normal, weight):
        xw, yw = eta[0] + x * c - y * s, -(eta[1] + x * s + y * c)      # world: y_world = -y_NED
        chi = np.multiply.outer(xw, -k * np.cos(th)) + np.multiply.outer(yw, -k * np.sin(th)) + om_ * t + ph
        p = (hull.rho * hull.g * a * np.exp(-np.multiply.outer(d, k)) * np.cos(chi)).sum(axis=1)
        f = -(p * weight)[:, None] * np.asarray(normal)[None, :]
        out[:3] += f.sum(axis=0)
        out[3:] += np.cross(np.stack([x, y, d], axis=1), f).sum(axis=0)

    b = hull.beams[0]
    for yc in hull.y:
        X, wx = hull.x_aft + (hull.x_fore - hull.x_aft) * (xg + 1) / 2, wg * (hull.x_fore - hull.x_aft) / 2
        Y, wy = yc + b * xg / 2, wg * b / 2
        D, wd = hull.T * (xg + 1) / 2, wg * hull.T / 2
        g = lambda u, v: [q.ravel() for q in np.meshgrid(u, v, indexing="ij")]
        (xx, yy), w = g(X, Y), np.outer(wx, wy).ravel()
        face(xx, yy, np.full(xx.size, hull.T), (0, 0, 1), w)
        for xs, nx in ((hull.x_fore, 1.0), (hull.x_aft, -1.0)):
            (yy, dd), w = g(Y, D), np.outer(wy, wd).ravel()
            face(np.full(yy.size, xs), yy, dd, (nx, 0, 0), w)
        for ys, ny in ((yc + b / 2, 1.0), (yc - b / 2, -1.0)):
            (xx, dd), w = g(X, D), np.outer(wx, wd).ravel()
            face(xx, np.full(xx.size, ys), dd, (0, ny, 0), w)
    return out


@pytest.mark.parametrize("trial", range(4))
def test_wrench_is_the_pressure_integrated_over_the_wetted_strip_boxes(trial):
    comp, eta = _components(4), _pose()
    got = force6(comp, HULL, 1.7, eta)[0]
    want = _quadrature(comp, HULL, 1.7, eta)
    # measured: 1.1e-14 relative (the exact per-strip integral vs 40-point Gauss-Legendre per axis)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-11 * np.abs(want).max())


@pytest.mark.parametrize("n_strips", [1, 7, 20])
def test_one_pontoon_in_a_regular_wave_is_the_rectangles_closed_form(n_strips):
    """Heave and pitch of a rectangular waterplane L x b at (x_c, y_c), draught T, one regular wave:
    F_z = -rho g a e^{-kT} L b sinc(k_x L/2) sinc(k_y b/2) cos(chi_c), and
    M = rho g a [e^{-kT} b sinc(k_y b/2) (x_c L sinc(u) cos(chi_c) + L^2/2 j(u) sin(chi_c)) + E_2 cos(beta) L b s s sin(chi_c)]
    with u = k_x L/2 (the strips sum to it exactly: each is integrated exactly)."""
    L, b, xc, yc, T = 1.9, 0.3, -0.35, 0.6, 0.12
    hull = StripHull(y=(yc,), x_aft=xc - L / 2, x_fore=xc + L / 2, beams=(b,), n_strips=n_strips, T=T)
    for _ in range(5):
        w, th, ph, a = (v[0] for v in _components(1, (0.5, 12.0)))
        eta = _pose()
        k, psi = w * w / hull.g, eta[5]
        beta = -th - psi
        kx, ky = k * math.cos(beta), k * math.sin(beta)
        # phase at the rectangle's centre (world position of the body point (x_c, y_c))
        xn, yn = eta[0] + xc * math.cos(psi) - yc * math.sin(psi), eta[1] + xc * math.sin(psi) + yc * math.cos(psi)
        chi = w * 1.3 - k * (xn * math.cos(th) - yn * math.sin(th)) + ph
        u, v = kx * L / 2, ky * b / 2
        su, sv = math.sin(u) / u, math.sin(v) / v
        ju = (math.sin(u) - u * math.cos(u)) / u ** 2
        E0, E2 = math.exp(-k * T), (1 - math.exp(-k * T) * (1 + k * T)) / k
        rga = hull.rho * hull.g * a
        Fz = -rga * E0 * L * b * su * sv * math.cos(chi)
        My = rga * (E0 * b * sv * (xc * L * su * math.cos(chi) + 0.5 * L * L * ju * math.sin(chi))
                    - E2 * math.cos(beta) * L * b * su * sv * math.sin(chi))
        got = force6(([w], [th], [ph], [a]), hull, 1.3, eta)[0]
        # measured: 2e-15 relative (rounding)
        assert abs(got[2] - Fz) <= 1e-9 * abs(Fz) + 1e-12
        assert abs(got[4] - My) <= 1e-9 * (abs(My) + abs(Fz) * abs(xc)) + 1e-12


def _regular(beta_deg, omega=4.0, a=0.05, phase=0.3):
    return [omega], [_world_direction(math.radians(beta_deg))], [phase], [a]


@pytest.mark.parametrize("t", [0.0, 0.41, 1.1])
def test_head_following_and_beam_seas_by_symmetry(t):
    eta = np.zeros(6)
    xc = 0.5 * (HULL.x_aft + HULL.x_fore)   # the strips' centre (the Otter's LCF)
    for beta in (180.0, 0.0):                # head, following: the hull is symmetric in y
        f = force6(_regular(beta), HULL, t, eta)[0]
        scale = np.abs(f).max()
        assert abs(f[1]) < 1e-12 * scale and abs(f[3]) < 1e-12 * scale and abs(f[5]) < 1e-12 * scale
        assert abs(f[4]) > 1e-2 * scale      # pitch is excited (measured ~0.1-0.6 of |F_z|)
    f = force6(_regular(90.0), HULL, t, eta)[0]   # beam sea: fore-aft symmetric about the strips' centre
    scale = np.abs(f).max()
    assert abs(f[0]) < 1e-12 * scale
    assert abs(f[4] + xc * f[2]) < 1e-12 * scale   # pitch about the centre: zero (M = -x_c F_z)
    assert abs(f[5] - xc * f[1]) < 1e-12 * scale   # yaw about the centre: zero
    assert abs(f[3]) > 1e-2 * scale               # roll is excited


def test_long_waves_give_the_hulls_own_hydrostatics():
    """k -> 0: F_z = -rho g A_w zeta = -G33 zeta (A_w of the strips is Fossen's), and the roll moment
    is the pressure part of the roll stiffness times the slope, rho g (I_T - nabla T/2) k a (the side
    pressure acts at half the draught; port up when the surface slopes down to starboard)."""
    w = 0.05
    for beta in (0.0, 90.0):
        comp = _regular(beta, omega=w, a=1.0, phase=0.0)
        f = force6(comp, HULL, 0.0, np.zeros(6))[0]
        assert f[2] == pytest.approx(-H.OTTER.hull.G[2, 2], rel=1e-4)   # e^{-kT}: 2.7e-5 (measured)
    k = w * w / HULL.g
    roll = force6(_regular(90.0, omega=w, a=1.0, phase=-math.pi / 2), HULL, 0.0, np.zeros(6))[0, 3]
    b, L = HULL.beams[0], HULL.x_fore - HULL.x_aft
    I_T = sum(L * b ** 3 / 12 + L * b * y * y for y in HULL.y)
    want = HULL.rho * HULL.g * (I_T - HULL.waterplane_area * HULL.T * HULL.T / 2) * k
    assert roll == pytest.approx(want, rel=1e-4)   # measured 2.7e-5 (O(kT) terms)


def test_compiled_kernel_is_bit_exact_with_its_python_twin_and_matches_the_numpy_strips():
    sea = H.sea(0.1, 1.5, 0.7)
    varying = StripHull(y=(-0.3, 0.0, 0.4), x_aft=-0.9, x_fore=1.1, beams=(0.1, 0.1, 0.2, 0.25, 0.25, 0.1),
                        n_strips=6, T=0.08)
    for hull in (HULL, varying):
        w6 = Waves6(sea, hull)
        for _ in range(5):
            eta, t = _pose(), _RNG.uniform(0, 100)
            got = w6.force6(t, eta)[0]
            twin = np.empty(6)
            wrench_kernel(t, eta[0], eta[1], eta[5], w6.packed()[0], w6.elements[0], twin)
            np.testing.assert_array_equal(got, twin)
            # merged runs (kernel) vs every strip (numpy): the same integral; measured 1e-15 relative
            want = force6(w6.components(), hull, t, eta)[0]
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * np.abs(want).max())
    assert len(HULL.elements()[0]) == 2 and len(varying.elements()[0]) == 12   # 4 runs x 3 series


def test_waves6_shares_the_components_of_waves_and_refuses_bad_hulls():
    sea = H.sea(0.1, 1.5, 0.7)
    eta = np.array([_pose(), _pose()])
    want = Waves6(sea, HULL).force6(2.0, eta)
    np.testing.assert_allclose(want, force6((sea.omega, sea.theta, sea.phase, sea.amplitude), HULL, 2.0, eta),
                               rtol=0, atol=1e-12 * np.abs(want).max())
    np.testing.assert_array_equal(Waves6(sea, [HULL, HULL]).force6(2.0, eta), want)
    sea.reset(np.random.default_rng(99))       # new components: the wrench follows them
    assert not np.array_equal(Waves6(sea, HULL).force6(2.0, eta), want)
    with pytest.raises(TypeError):
        Waves6(sea, H._box())
    with pytest.raises(SpecError, match="beams"):
        StripHull(y=(0.0,), x_aft=-1, x_fore=1, beams=(0.1, 0.2), n_strips=3, T=0.1)
    with pytest.raises(SpecError, match="x_fore"):
        StripHull(y=(0.0,), x_aft=1, x_fore=-1, beams=(0.1,), n_strips=3, T=0.1)


def test_the_otters_strip_waterplane_keeps_its_hydrostatics():
    p = H.OTTER.hull.params
    assert HULL.waterplane_area == pytest.approx(2 * p.Cw_pont * p.B_pont * p.L, rel=1e-12)
    assert HULL.T * HULL.waterplane_area == pytest.approx(H.OTTER.hull.nabla, rel=1e-12)
    assert 0.5 * (HULL.x_aft + HULL.x_fore) == pytest.approx(p.LCF)
    assert HULL.y == (-p.y_pont, p.y_pont) and (HULL.rho, HULL.g) == (p.rho, p.g)


# -- the engine ---------------------------------------------------------------------------------
def test_external_force_enters_fossens_equations_as_tau():
    """A constant FRD wrench on the Otter under way: MuJoCo (RK4, 1 ms) vs DOP853 of
    x' = f(x) + [0; M^-1 tau; 0] (``waves6_harness.external_force_error``, also printed by
    scripts/measure_waves6.py)."""
    err_m, err_rad, excited = H.external_force_error()
    # measured: 2.9e-10 m, 5.4e-11 rad over 10 s (turning, heave, roll and pitch all excited)
    assert err_m < 3e-9 and err_rad < 6e-10, (err_m, err_rad)
    assert excited.min() > 1e-2   # the wrench moves heave, roll and pitch (measured >= 0.041)


def test_flat_water_is_bit_identical_to_no_waves_and_stays_at_equilibrium():
    a, b = H.plant(40.0), H.plant(40.0)
    start = a.state()[0]
    ea = H.run(a, None, 10.0)
    eb = H.run(b, _flat_sea(), 10.0)   # writes force6 = 0 into external_force every period
    np.testing.assert_array_equal(ea, eb)
    np.testing.assert_array_equal(a.data.qpos, b.data.qpos)
    # heave, roll, pitch stay at the payload's equilibrium (measured drift over 10 s: < 1e-9)
    assert np.abs(ea[:, 2:5] - start[2:5]).max() < 1e-6


def _flat_sea():
    sea = H.sea(0.1, 1.5, 0.3)
    sea.set_components([], [], [], [])
    return sea


# -- the hull in a sea --------------------------------------------------------------------------
# A short-fetch sea the 2 m Otter feels: JONSWAP (gamma 3.3) Hs 0.15 m, Tp 2.0 s (WMO sea state 2,
# "smooth": Hs 0.1-0.5 m), long-crested, 250 components, from 30 deg off the port bow (beta = 150
# deg, travelling aft and to starboard): heave, roll and pitch each have one clear response peak
# (the transfer function's response spectra: FWHM ~20 %, no second peak above 1 % of the first).
SEA = dict(hs=0.15, tp=2.0, beta_deg=150.0, seconds=240.0, segment=30.0)


@pytest.mark.slow
def test_in_a_sea_state_heave_roll_and_pitch_peak_where_the_transfer_function_says():
    p = H.plant()
    eta, nu = p.state()
    state = np.r_[eta, nu]
    th = _world_direction(math.radians(SEA["beta_deg"]), eta[5])
    sea = H.sea(SEA["hs"], SEA["tp"], th)
    record = H.run(p, sea, SEA["seconds"])
    _, psd, measured = H.welch_peaks(record, SEA["segment"])
    omega = np.linspace(0.5, 6.0, 3000) * sea.spectrum.omega_p   # the sampled band
    we, S = H.expected_spectra(sea.spectrum, th, state, omega)
    expected = H.peak_frequency(we, S)
    # measured: heave, roll, pitch peaks 3.315, 3.552, 3.505 rad/s vs expected 3.233, 3.360, 3.350
    # (+2.6, +5.7, +4.6 %; the expected argmax 3.210, 3.282, 3.276; omega_p = 3.142). Over 12 seeds of
    # the linear superposition a 240-300 s record's peak scatters by up to 6 %: the record, not the model.
    assert np.abs(measured / expected - 1).max() < 0.10
    # the response's size: the linear theory's for these very components (measured -4.9, +5.1, -6.1 %;
    # the linear superposition's own 240 s record differs from its line sum by as much)
    want = np.sqrt(H.line_variances(sea, state))
    got = record[:, 2:5].std(axis=0)
    assert np.abs(got / want - 1).max() < 0.15
    # sample by sample, the record's first 15 s is the linear superposition of the same components
    # (later the free sway and yaw wander moves the phases; measured 0.07, 0.10, 0.10 at 5-15 s)
    lin = H.linear_record(sea, state, np.arange(record.shape[0]) * H.PERIOD)
    w = slice(int(5.0 / H.PERIOD), int(15.0 / H.PERIOD))
    r, l_ = record[w, 2:5] - record[w, 2:5].mean(axis=0), lin[w] - lin[w].mean(axis=0)
    rel = np.sqrt(((r - l_) ** 2).mean(axis=0)) / l_.std(axis=0)
    assert rel.max() < 0.2
    # flat water gives none: the same hull without the sea (measured PSD ratio ~1e-30)
    _, psd_flat, _ = H.welch_peaks(H.run(H.plant(), None, SEA["segment"]), SEA["segment"])
    assert (psd_flat.max(axis=1) < 1e-20 * psd.max(axis=1)).all()


def test_a_scenario_sea_builds_over_a_mixed_fleet_and_drives_force6():
    """The "waves" kind builds one sea for a planar box hull and the Otter (a box around its strips).
    (CyberShip II's box is fresh water, 1000 kg/m^3, the Otter's 1025: one sea refuses the pair, so
    the box here is CyberShip II's in salt water.)"""
    import dataclasses
    from types import SimpleNamespace

    from usv_mj import vessels
    from usv_mj.environment.waves import WavesSpec, _build

    cs2 = vessels.get("cybership2")
    hulls = [SimpleNamespace(waves=dataclasses.replace(cs2.waves, rho=HULL.rho)), SimpleNamespace(waves=HULL)]
    sea = _build(WavesSpec(hs=0.1, tp=1.5), n=2, rng=np.random.default_rng(3), hulls=hulls)
    assert sea.hulls[1].L == HULL.x_fore - HULL.x_aft and sea.hulls[1].B == pytest.approx(0.79 + 0.1875)
    f = Waves6(sea, HULL).force6(1.0, _pose())
    assert f.shape == (1, 6) and np.abs(f).max() > 0


@pytest.mark.parametrize("line, key", [("x_fore = -2.0", "waves.x_fore"), ("beams = [-0.1]", "waves.beams"),
                                       ("n_strips = 0", "waves.n_strips")])
def test_a_bad_waves_table_is_refused_naming_the_key(tmp_path, line, key):
    import shutil

    from usv_mj import vessels

    folder = tmp_path / "otter"
    shutil.copytree(H.OTTER.folder, folder)
    text = (folder / "vessel.toml").read_text()
    name = line.split(" = ")[0]
    text = "\n".join(line if ln.startswith(name + " ") and "[waves]" in text[:text.index(ln)] else ln
                     for ln in text.splitlines())
    (folder / "vessel.toml").write_text(text)
    with pytest.raises(SpecError, match=key.replace(".", r"\.")):
        vessels.load(folder)
