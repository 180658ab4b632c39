"""Formation geometry (usv_mj/formation/): shapes, slot references and their derivatives, the
measured-leader reference, the formation error. Pure numpy: no MuJoCo."""
import numpy as np
import pytest
from scipy.spatial.distance import pdist

from usv_mj import formation as fm
from usv_mj.formation_metrics import formation_error
from usv_mj import scenario as sc
from usv_mj.guidance import Circle, Lemniscate, Line, Offset
from kinds import formation_of, references_of
from usv_mj.specs import SpecError

NAMED = [s for s in fm.SHAPES if s != "custom"]
SIZES = (1, 2, 3, 4, 7, 24, 99)
_RTOL_SPACING = 1e-12      # shape lattices are closed forms: only rounding
_H = 1e-4                  # s, central-difference step
_ATOL_FD = 1e-6            # central differences err by h^2/6 |eta'''| ~ 2e-9 m/s here; 1e-6 leaves room
_ATOL_EXACT = 1e-12        # two closed forms of the same expression


def _turning():
    """Leaders whose heading turns: a circle (constant r) and a lemniscate (r and r' vary)."""
    return [Circle(radius=8.0, speed=0.7, center=(1.0, -2.0), phase=0.3), Lemniscate(size=12.0, period=40.0)]


@pytest.mark.parametrize("shape", NAMED)
@pytest.mark.parametrize("n", SIZES)
def test_shape_spacing_is_the_smallest_distance(shape, n):
    spacing = 3.7
    slots = fm.shape_offsets(shape, n, spacing)
    assert slots.shape == (n, 2)
    points = np.vstack([[0.0, 0.0], slots])  # the leader at the origin
    np.testing.assert_allclose(pdist(points).min(), spacing, rtol=_RTOL_SPACING)
    assert np.all(slots[:, 0] <= 1e-12), "every slot is abeam of or behind the leader"


def test_named_shapes_small_cases():
    s = 2.0
    np.testing.assert_allclose(fm.shape_offsets("triangle", 2, s), [[-np.sqrt(3), 1.0], [-np.sqrt(3), -1.0]])
    np.testing.assert_allclose(fm.shape_offsets("diamond", 3, s),
                               [[-np.sqrt(2), np.sqrt(2)], [-np.sqrt(2), -np.sqrt(2)], [-2 * np.sqrt(2), 0.0]])
    np.testing.assert_allclose(fm.shape_offsets("column", 2, s), [[-2.0, 0.0], [-4.0, 0.0]])
    np.testing.assert_allclose(fm.shape_offsets("line_abreast", 3, s), [[0.0, 2.0], [0.0, -2.0], [0.0, 4.0]])
    grid = fm.shape_offsets("grid", 99, s)
    assert len(np.unique(grid.round(9), axis=0)) == 99
    np.testing.assert_allclose(np.ptp(grid, axis=0), [18.0, 18.0])  # 10 x 10 with the leader


@pytest.mark.parametrize("bad, match", [(0.0, "spacing = 0.0"), (-1.0, "spacing = -1.0"), (np.nan, "spacing")])
def test_bad_spacing(bad, match):
    with pytest.raises(ValueError, match=match):
        fm.shape_offsets("v", 3, bad)


def test_unknown_shape():
    with pytest.raises(ValueError, match="formation.shape = 'star'"):
        fm.shape_offsets("star", 3, 1.0)


@pytest.mark.parametrize("frame", fm.FRAMES)
@pytest.mark.parametrize("shape", NAMED)
def test_slot_derivatives_match_finite_differences(shape, frame):
    """eta_d' and eta_d'' of every slot against central differences of eta_d and eta_d'."""
    offsets = fm.shape_offsets(shape, 7, 4.0)
    t = np.linspace(0.5, 35.0, 23)
    for leader in _turning():
        ref = fm.FormationReference(leader, offsets, frame)
        out, plus, minus = ref.sample(t), ref.sample(t + _H), ref.sample(t - _H)
        assert out.shape == (len(t), 7, 3, 3)
        np.testing.assert_allclose(out[..., 1, :], (plus[..., 0, :] - minus[..., 0, :]) / (2 * _H), atol=_ATOL_FD)
        np.testing.assert_allclose(out[..., 2, :], (plus[..., 1, :] - minus[..., 1, :]) / (2 * _H), atol=_ATOL_FD)


@pytest.mark.parametrize("frame, guidance_frame", [("world", "world"), ("leader", "heading")])
def test_slots_match_guidance_offset(frame, guidance_frame):
    """Cross-check against the colleague's independent scalar implementation (guidance.Offset)."""
    offsets = fm.shape_offsets("diamond", 5, 3.0)
    t = np.linspace(0.0, 40.0, 17)
    for leader in _turning():
        ref = fm.FormationReference(leader, offsets, frame).sample(t)
        for j, o in enumerate(offsets):
            np.testing.assert_allclose(ref[:, j], Offset(leader, o, guidance_frame).sample(t), atol=_ATOL_EXACT)


def test_leader_frame_slots_turn_with_the_heading():
    leader = Circle(radius=10.0, speed=1.0)
    ref = fm.FormationReference(leader, [[-2.0, 1.0]], "leader")
    for t in (0.0, 3.0, 11.0):
        lead, slot = leader.sample(t), ref.sample(t)[0]
        psi = lead[0, 2]
        expected = lead[0, :2] + [-2 * np.cos(psi) - np.sin(psi), -2 * np.sin(psi) + np.cos(psi)]
        np.testing.assert_allclose(slot[0, :2], expected, atol=_ATOL_EXACT)
        assert slot[0, 2] == psi  # followers take the leader's heading
    # a world-frame slot keeps the leader's velocity and acceleration
    world = fm.FormationReference(leader, [[-2.0, 1.0]], "world").sample(5.0)[0]
    np.testing.assert_array_equal(world[1:], leader.sample(5.0)[1:])


def test_scalar_sample_is_one_row_of_the_vectorized_one():
    ref = fm.FormationReference(Lemniscate(size=5.0), fm.shape_offsets("v", 4, 2.0), "leader")
    t = np.array([0.0, 1.5, 7.25])
    np.testing.assert_array_equal(ref.sample(t)[1], ref.sample(1.5))


# --- scenarios -> formations ------------------------------------------------------------------

def _scenario(formation: str, n_followers=2, leader_ref='{ kind = "line", heading = 1.5, speed = 1.0 }'):
    vessels = f'[[vessels]]\nname = "usv0"\nreference = {leader_ref}\ncontroller = {{ kind = "ftfism" }}\n'
    for i in range(1, n_followers + 1):
        vessels += f'[[vessels]]\nname = "usv{i}"\ncontroller = {{ kind = "ftfism" }}\n'
    return sc.parse(f"[formation]\n{formation}\n{vessels}", "test.toml")


def test_world_frame_named_shape_faces_the_initial_heading():
    s = _scenario('leader = "usv0"\nshape = "triangle"\nspacing = 4.0')
    f = formation_of(s)
    psi0 = 1.5
    c, si = np.cos(psi0), np.sin(psi0)
    body = fm.shape_offsets("triangle", 2, 4.0)
    np.testing.assert_allclose(f.offsets, body @ np.array([[c, si], [-si, c]]), atol=_ATOL_EXACT)
    np.testing.assert_array_equal(f.followers, [1, 2])


def test_custom_offsets_are_taken_as_given():
    s = _scenario('leader = "usv0"\nshape = "custom"\noffsets = { usv1 = [-5.0, -5.0], usv2 = [5.0, -5.0] }')
    f = formation_of(s)
    np.testing.assert_array_equal(f.offsets, [[-5.0, -5.0], [5.0, -5.0]])
    pairs = references_of(s)
    assert [index.tolist() for _, index in pairs] == [[0], [1], [2]]
    lead = Line(heading=1.5, speed=1.0).sample(2.0)
    for (ref, _), o in zip(pairs[1:], [[-5.0, -5.0], [5.0, -5.0]]):
        assert ref.sample(2.0).shape == (3, 3)
        np.testing.assert_allclose(ref.sample(2.0)[0, :2], lead[0, :2] + o)
        np.testing.assert_allclose(ref.sample(np.array([2.0, 2.0]))[1], ref.sample(2.0))


def test_measured_slots_share_one_observed_leader():
    s = _scenario('leader = "usv0"\nshape = "column"\nspacing = 3.0\nsource = "measured"\nframe = "leader"')
    pairs = references_of(s)
    observers = [ref for ref, _ in pairs if hasattr(ref, "observe")]
    assert len(observers) == 1 and not any(getattr(ref, "precomputable", True) for ref, _ in pairs[1:])
    eta, nu = np.array([[1.0, 2.0, 0.5], [0, 0, 0], [0, 0, 0]]), np.zeros((3, 3))
    before = pairs[2][0].sample(0.0)
    observers[0].observe(0.0, eta, nu)
    after = pairs[2][0].sample(0.0)  # the observation invalidates the shared cache
    assert not np.allclose(before, after)
    np.testing.assert_allclose(after[0], [1.0 - 6 * np.cos(0.5), 2.0 - 6 * np.sin(0.5), 0.5])


@pytest.mark.parametrize("formation, match", [
    ('leader = "usv0"\nshape = "custom"\noffsets = { usv1 = [1.0, 2.0] }', "no offset for 'usv2'"),
    ('leader = "usv0"\nshape = "custom"\noffsets = { usv1 = [1.0, 2.0], usv2 = [1.0, 1.0], usv9 = [0, 0] }',
     "offsets.usv9: not a follower"),
    ('leader = "usv0"\nshape = "custom"\noffsets = { usv1 = [1.0, 2.0], usv2 = [1.0] }', r"offsets.usv2 = \[1.0\]"),
    ('leader = "usv0"\nshape = "v"\nframe = "body"', "formation.frame = 'body'"),
    ('leader = "usv0"\nshape = "v"\nsource = "radio"', "formation.source = 'radio'"),
    ('leader = "usv0"\nshape = "v"\nspcing = 3.0', "formation.spcing: unknown key"),
    ('leader = "usv0"\nshape = "v"\noffsets = { usv1 = [1.0, 2.0] }', "only used with shape = 'custom'"),
    ('leader = "usv0"\nshape = "v"\nspacing = "3"', "formation.spacing = '3'"),
])
def test_formation_errors_name_the_key(formation, match):
    with pytest.raises(sc.ScenarioError, match=match):  # refused at load, before anything is built
        _scenario(formation)


def test_leader_without_reference_is_an_error():
    with pytest.raises(sc.ScenarioError, match="formation.leader = 'usv1': expected a vessel with a reference"):
        _scenario('leader = "usv1"\nshape = "v"')


def test_too_many_followers():
    with pytest.raises(sc.ScenarioError, match="formation: 101 followers; expected at most 100"):
        _scenario('leader = "usv0"\nshape = "grid"', n_followers=101)


# --- measured leader ----------------------------------------------------------------------------

def _feed(leader_ref, measured, t_end, dt, **extra):
    for t in np.arange(0.0, t_end + dt / 2, dt):
        s = leader_ref.sample(t)
        psi = s[0, 2]
        c, si = np.cos(psi), np.sin(psi)
        nu = np.array([c * s[1, 0] + si * s[1, 1], -si * s[1, 0] + c * s[1, 1], s[1, 2]])
        kwargs = {k: v(t, s) for k, v in extra.items()}
        measured.observe(t, s[0][None], nu[None], **kwargs)
    return t


def test_measured_leader_reproduces_a_measured_trajectory():
    """Fed the exact state of a circle, the pose and velocity are exact at the observation time
    and the filtered backward-difference eta'' lags the true one by ~T_f |eta'''|."""
    truth = Circle(radius=5.0, speed=0.5)
    filter_time = 0.05
    m = fm.MeasuredLeader(0, truth.sample(0.0)[0], [0.5, 0.0, 0.0], filter_time=filter_time)
    t = _feed(truth, m, 10.0, 0.001)
    np.testing.assert_allclose(m.sample(t)[:2], truth.sample(t)[:2], atol=1e-12)
    jerk = 0.5 * (0.5 / 5.0) ** 2  # |eta'''| of the circle = v w^2
    np.testing.assert_allclose(m.sample(t)[2], truth.sample(t)[2], atol=1.5 * filter_time * jerk + 1e-6)
    # between observations: second-order extrapolation, continuous and consistent
    h = 0.0004
    ahead = m.sample(t + h)
    np.testing.assert_allclose(ahead[0], m.eta + m.eta_dot * h + 0.5 * m.eta_ddot * h * h, atol=1e-15)


def test_measured_leader_uses_the_model_based_estimate():
    """With tau and Delta_hat, a_raw = R M^-1 tau + Delta_hat (a constant here: the filter converges to it)."""
    truth = Line(heading=0.4, speed=0.3)
    mass = np.diag([25.8, 33.8, 2.76])
    m = fm.MeasuredLeader(0, truth.sample(0.0)[0], [0.3, 0.0, 0.0], mass=mass, filter_time=0.05)
    tau = np.array([[2.0, -1.0, 0.3]])
    delta_hat = np.array([[0.1, 0.2, -0.05]])
    _feed(truth, m, 2.0, 0.001, tau=lambda t, s: tau, delta_hat=lambda t, s: delta_hat)
    psi = 0.4
    rot = np.array([[np.cos(psi), -np.sin(psi), 0], [np.sin(psi), np.cos(psi), 0], [0, 0, 1]])
    np.testing.assert_allclose(m.eta_ddot, rot @ np.linalg.solve(mass, tau[0]) + delta_hat[0], atol=1e-12)


def test_measured_leader_not_observed_raises():
    m = fm.MeasuredLeader(0, [0, 0, 0], [0, 0, 0])
    m.sample(0.5)
    with pytest.raises(RuntimeError, match="last observed at t = 0.000 s and is sampled at t = 1.500 s"):
        m.sample(1.5)  # never observed
    m.observe(0.0, np.zeros((1, 3)), np.zeros((1, 3)))
    m.sample(0.9)
    with pytest.raises(RuntimeError, match="must call observe"):
        m.sample(1.5)


def test_measured_source_builds_a_measured_leader():
    s = _scenario('leader = "usv0"\nshape = "column"\nspacing = 3.0\nsource = "measured"\nframe = "leader"')
    f = formation_of(s)
    assert isinstance(f.reference.leader, fm.MeasuredLeader) and f.source == "measured"
    np.testing.assert_array_equal(f.reference.sample(0.0)[:, 0, :2], [[-3.0, 0.0], [-6.0, 0.0]])


# --- formation error ------------------------------------------------------------------------------

@pytest.mark.parametrize("frame", fm.FRAMES)
def test_formation_error_against_the_actual_leader(frame):
    leader = Lemniscate(size=6.0, period=30.0)
    offsets = fm.shape_offsets("triangle", 2, 3.0)
    slots = fm.FormationReference(leader, offsets, frame)
    t = np.linspace(0.0, 20.0, 50)
    lead = leader.sample(t)[:, 0]
    lead = lead + [0.3, -0.2, 0.1]  # the leader off its own reference: the slots follow the actual leader
    moved = fm.FormationReference(_Fixed(t, lead), offsets, frame).sample(t)[:, :, 0]
    eta = np.concatenate([lead[:, None], moved], axis=1)
    f = fm.Formation(0, np.array([1, 2]), slots, "reference")
    np.testing.assert_allclose(formation_error(eta, f), 0.0, atol=1e-12)
    eta[:, 2, :2] += [0.3, 0.4]
    np.testing.assert_allclose(formation_error(eta, f), [[0.0, 0.5]] * len(t), atol=1e-12)


class _Fixed:
    """A logged trajectory as a 'reference' with only poses (for the error test)."""

    def __init__(self, t, eta):
        self.t, self.eta = t, eta

    def sample(self, t):
        out = np.zeros(np.shape(t) + (3, 3))
        out[..., 0, :] = self.eta
        return out
