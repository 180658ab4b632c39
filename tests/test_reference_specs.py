"""Typed reference and formation specs (usv_mj/guidance.py, usv_mj/formation/): every registered
reference kind builds the same Reference as the old dict path, bit for bit; the typed formation
builder reproduces the pre-refactor slots bit for bit (measured leader included); bad tables fail
with SpecError naming the whole key path; reference_tracks."""
import copy
import dataclasses
import hashlib
import pickle
import re

import numpy as np
import pytest

from usv_mj import guidance as gd
from usv_mj import scenario as sc
from usv_mj.formation import FormationSpec, MeasuredSlot, build_references, check_formation
from usv_mj.registry import REFERENCES
from usv_mj.specs import SpecError, parse, to_table

_T = np.concatenate([np.linspace(-1.0, 70.0, 143), [0.0, 10.0, 40.0]])  # s; before, inside, after waypoints

# Reference tables and the classes the old make_reference (the _KINDS dict) built from them, with
# the table's raw values (TOML ints and lists) passed straight to the constructor.
_WAYPOINTS = {"kind": "waypoints", "times": [0, 10, 20, 30, 40], "points": [[0, 0], [5, 0], [8, 4], [4, 8], [0, 5]]}
_OLD = {"paper_td1": gd.PaperTD1, "paper_td2": gd.PaperTD2, "circle": gd.Circle, "lemniscate": gd.Lemniscate,
        "line": gd.Line, "waypoints": gd.Waypoints}
TABLES = [
    {"kind": "paper_td1"}, {"kind": "paper_td2"}, {"kind": "circle"}, {"kind": "lemniscate"}, {"kind": "line"},
    {"kind": "circle", "radius": 3, "speed": -0.4, "center": [1, 2], "phase": 0.3},
    {"kind": "lemniscate", "size": 6, "period": 50.0, "center": [-1.5, 2]},
    {"kind": "line", "start": [1, -1], "heading": 1.5, "speed": 0},
    _WAYPOINTS,
    {**_WAYPOINTS, "headings": [0, 0.5, 1.5, 2.5, 3.0], "bc": "natural"},
    {**_WAYPOINTS, "bc": "not-a-knot"},
    {"kind": "offset", "reference": {"kind": "circle"}, "offset": [-2, 1.5], "frame": "heading"},
    {"kind": "offset", "reference": {"kind": "offset", "reference": {"kind": "paper_td1"}, "offset": [3, 0]},
     "offset": [0, -1]},
]


def _old_path(table):
    if table["kind"] == "offset":
        return gd.Offset(_old_path(table["reference"]), table["offset"], table.get("frame", "world"))
    return _OLD[table["kind"]](**{k: v for k, v in table.items() if k != "kind"})


def _label(table):
    return "-".join(f"{k}={v}" for k, v in table.items() if k in ("kind", "bc", "frame", "speed"))


_LOS_KINDS = {"los", "ilos", "alos"}  # guidance of the measured state: tests/test_los.py


def test_every_registered_kind_is_covered():
    assert REFERENCES.names() == sorted({t["kind"] for t in TABLES} | _LOS_KINDS)


@pytest.mark.parametrize("table", TABLES, ids=_label)
def test_spec_builds_the_old_reference_bit_for_bit(table):
    spec = REFERENCES.parse(table, "vessels[0].reference")
    assert type(spec) is REFERENCES.get(table["kind"]).spec and spec.kind == table["kind"]
    new, old = REFERENCES.build(spec), _old_path(table)
    assert type(new) is type(old)
    np.testing.assert_array_equal(new.sample(_T), old.sample(_T))
    for t in (0.0, 7.3, 55.0):
        np.testing.assert_array_equal(new.sample(t), old.sample(t))


@pytest.mark.parametrize("table", TABLES, ids=_label)
def test_specs_are_frozen_and_round_trip(table):
    spec = REFERENCES.parse(table, "reference")
    assert REFERENCES.parse(to_table(spec), "reference") == spec
    assert hash(spec) == hash(copy.deepcopy(spec)) and pickle.loads(pickle.dumps(spec)) == spec
    name = next((f.name for f in dataclasses.fields(spec)), None)
    if name is not None:
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(spec, name, None)


@pytest.mark.parametrize("cls", [REFERENCES.get(k).spec for k in REFERENCES.names()] + [FormationSpec],
                         ids=lambda c: c.__name__)
def test_every_field_has_a_doc_and_numbers_a_unit(cls):
    assert cls.__doc__
    for f in dataclasses.fields(cls):
        meta = f.metadata["spec"]
        assert meta["doc"], f"{cls.__name__}.{f.name} has no doc"
        if "float" in str(f.type):
            assert meta["unit"], f"{cls.__name__}.{f.name} has no unit"


def test_specs_built_in_python_check_themselves():
    with pytest.raises(SpecError, match=r"^radius = -1.0: expected a number > 0"):
        gd.CircleSpec(radius=-1.0)
    with pytest.raises(SpecError, match=r"^reference = \{'kind': 'circle'\}: expected a reference spec"):
        gd.OffsetSpec(reference={"kind": "circle"}, offset=(1.0, 0.0))
    built = REFERENCES.build(gd.OffsetSpec(reference=gd.LineSpec(heading=0.5), offset=(1.0, 0.0)))
    np.testing.assert_array_equal(built.sample(_T), gd.Offset(gd.Line(heading=0.5), (1.0, 0.0)).sample(_T))


# --- bad tables: SpecError with the whole key path ---------------------------------------------------

_V = "vessels[1].reference"
_VR = re.escape(_V)
BAD_REFERENCES = [
    ({"kind": "circle", "radius": "big"}, rf"^{_VR}\.radius = 'big': expected a number > 0$"),
    ({"kind": "circle", "radius": 0}, rf"^{_VR}\.radius = 0: expected a number > 0$"),
    ({"kind": "circle", "center": {"x": 1}}, rf"^{_VR}\.center = \{{'x': 1\}}: expected a list of 2 finite numbers$"),
    ({"kind": "circle", "speed": 0.0}, rf"^{_VR}\.speed = 0.0: expected a non-zero number"),
    ({"kind": "circle", "speed": float("inf")}, rf"^{_VR}\.speed = inf: expected a finite number$"),
    ({"kind": "circle", "sped": 1.0}, rf"^{_VR}\.sped: unknown key; expected one of radius, speed, center, phase$"),
    ({"kind": "line", "heading": [True]}, rf"^{_VR}\.heading = \[True\]: expected a finite number$"),
    ({"kind": "line", "heading": float("nan")}, rf"^{_VR}\.heading = nan: expected a finite number$"),
    ({"kind": "lemniscate", "period": -1.0}, rf"^{_VR}\.period = -1.0: expected a number > 0$"),
    ({"kind": "waypoints", "times": [0, 1]}, rf"^{_VR}\.points: missing; expected a list of at least 2 lists of 2"),
    ({"kind": "waypoints", "times": [0, 1], "points": []}, rf"^{_VR}\.points = \[\]: expected a list of at least 2"),
    ({"kind": "waypoints", "times": [0, 2, 1], "points": [[0, 0], [1, 0], [2, 0]]},
     rf"^{_VR}\.times = \(0.0, 2.0, 1.0\): expected strictly increasing times"),
    ({"kind": "waypoints", "times": [0, 1, 2], "points": [[0, 0], [1, 0]]}, rf"^{_VR}\.points = .*: expected 3 \[x, y\]"),
    ({"kind": "waypoints", "times": [0, 1], "points": [[0, 0], [1, 0, 2]]},
     rf"^{_VR}\.points\[1\] = \[1, 0, 2\]: expected a list of 2 finite numbers$"),
    ({**_WAYPOINTS, "headings": [0.0]}, rf"^{_VR}\.headings = \(0.0,\): expected 5 headings"),
    ({**_WAYPOINTS, "bc": "periodic"}, rf"^{_VR}\.bc = 'periodic': expected one of 'clamped', 'natural', 'not-a-knot'$"),
    ({"kind": "spiral"}, rf"^{_VR}\.kind = 'spiral': unknown reference kind; expected one of alos, circle, ilos, "
                         rf"lemniscate, line, los, offset, paper_td1, paper_td2, waypoints$"),
    ({"radius": 2.0}, rf"^{_VR}\.kind: missing; expected one of alos, circle, ilos, lemniscate"),
    ("circle", rf"^{_VR} = 'circle': expected a table with a 'kind'"),
    ({"kind": "offset", "reference": {"kind": "nope"}, "offset": [1, 0]}, rf"^{_VR}\.reference\.kind = 'nope': unknown"),
    ({"kind": "offset", "reference": {"kind": "circle", "radius": -2}, "offset": [1, 0]},
     rf"^{_VR}\.reference\.radius = -2: expected a number > 0$"),
    ({"kind": "offset", "reference": {"kind": "line"}, "offset": [1, 0], "frame": "body"},
     rf"^{_VR}\.frame = 'body': expected one of 'world', 'heading'$"),
    ({"kind": "offset", "reference": {"kind": "line"}}, rf"^{_VR}\.offset: missing; expected a list of 2 finite numbers"),
]


@pytest.mark.parametrize("table, match", BAD_REFERENCES, ids=[m[:60] for _, m in BAD_REFERENCES])
def test_bad_reference_tables_name_the_key_path(table, match):
    with pytest.raises(SpecError, match=match):
        REFERENCES.parse(table, _V)


_NAMES = ["usv0", "usv1", "usv2"]
BAD_FORMATIONS = [
    ({"spacing": -1.0}, r"^formation\.spacing = -1.0: expected a number > 0$"),
    ({"spacing": 0}, r"^formation\.spacing = 0: expected a number > 0$"),
    ({"spacing": "x"}, r"^formation\.spacing = 'x': expected a number > 0$"),
    ({"spacing": float("nan")}, r"^formation\.spacing = nan: expected a number > 0$"),
    ({"filter_time": -1}, r"^formation\.filter_time = -1: expected a number > 0$"),
    ({"shape": "star"}, r"^formation\.shape = 'star': expected one of 'triangle', 'line_abreast', 'column', 'v', "
                        r"'diamond', 'grid', 'custom'$"),
    ({"frame": "body"}, r"^formation\.frame = 'body': expected one of 'world', 'leader'$"),
    ({"source": "radio"}, r"^formation\.source = 'radio': expected one of 'reference', 'measured'$"),
    ({"spcing": 3.0}, r"^formation\.spcing: unknown key; expected one of leader, shape, spacing, frame, source, "
                      r"offsets, filter_time$"),
    ({"shape": "custom"}, r"^formation\.offsets: missing; shape = 'custom' needs a table"),
    ({"offsets": {"usv1": [1, 2]}}, r"^formation\.offsets = \{'usv1': \(1.0, 2.0\)\}: expected no offsets: only used "
                                    r"with shape = 'custom' \(shape = 'triangle'\)$"),
    ({"shape": "custom", "offsets": [[1, 2], [3, 4]]}, r"^formation\.offsets = \[\[1, 2\], \[3, 4\]\]: expected a table"),
    ({"shape": "custom", "offsets": {"usv1": [1, 2], "usv2": [1]}},
     r"^formation\.offsets\.usv2 = \[1\]: expected a list of 2 finite numbers$"),
]


@pytest.mark.parametrize("table, match", BAD_FORMATIONS, ids=[m[:60] for _, m in BAD_FORMATIONS])
def test_bad_formation_tables_name_the_key_path(table, match):
    with pytest.raises(SpecError, match=match):
        parse(FormationSpec, {"leader": "usv0", **table}, "formation")


def test_formation_leader_is_required():
    with pytest.raises(SpecError, match=r"^formation\.leader: missing; expected a string$"):
        parse(FormationSpec, {"shape": "v"}, "formation")
    with pytest.raises(SpecError, match=r"^formation = 'usv0': expected a table$"):
        parse(FormationSpec, "usv0", "formation")


CUSTOM = {"leader": "usv0", "shape": "custom", "offsets": {"usv1": [1, 2], "usv2": [3, 4]}}
BAD_FLEETS = [
    ({"leader": "usv9"}, None, r"^formation\.leader = 'usv9': expected one of the vessel names usv0, usv1, usv2$"),
    ({"leader": "usv9"}, [True, False, False], r"^formation\.leader = 'usv9': expected one of the vessel names"),
    ({"leader": "usv1"}, [True, False, False], r"^formation\.leader = 'usv1': expected a vessel with a reference"),
    ({**CUSTOM, "offsets": {"usv1": [1, 2], "usv9": [0, 0]}}, None, r"^formation\.offsets\.usv9: not a follower; "
                                                                    r"expected one of usv1, usv2$"),
    ({**CUSTOM, "offsets": {"usv0": [1, 2]}}, None, r"^formation\.offsets\.usv0: not a follower"),
    ({**CUSTOM, "offsets": {"usv1": [1, 2], "usv2": [3, 4]}}, [True, False, True],
     r"^formation\.offsets\.usv2: not a follower; expected one of usv1$"),
    ({**CUSTOM, "offsets": {"usv1": [1, 2]}}, [True, False, False],
     r"^formation\.offsets: no offset for 'usv2'; expected one \[dx, dy\] per follower$"),
]


@pytest.mark.parametrize("table, has_reference, match", BAD_FLEETS, ids=[m[:60] for *_, m in BAD_FLEETS])
def test_fleet_checks_name_the_key_path(table, has_reference, match):
    spec = parse(FormationSpec, table, "formation")
    with pytest.raises(SpecError, match=match):
        check_formation(spec, _NAMES, has_reference)


def test_fleet_checks_pass_and_count_followers():
    check_formation(parse(FormationSpec, CUSTOM, "formation"), _NAMES, [True, False, False])
    check_formation(parse(FormationSpec, {"leader": "usv0"}, "formation"), _NAMES)
    names = [f"usv{i}" for i in range(102)]
    spec = parse(FormationSpec, {"leader": "usv0", "shape": "grid"}, "formation")
    with pytest.raises(SpecError, match=r"^formation: 101 followers; expected at most 100$"):
        check_formation(spec, names, [True] + [False] * 101)
    check_formation(spec, names, [True, True] + [False] * 100)


def test_formation_spec_defaults_offsets_and_round_trip():
    spec = parse(FormationSpec, {"leader": "usv0"}, "formation")
    assert (spec.shape, spec.spacing, spec.frame, spec.source, spec.offsets, spec.filter_time) == \
        ("triangle", 5.0, "world", "reference", None, 0.05)
    custom = parse(FormationSpec, CUSTOM, "formation")
    assert custom.offsets == {"usv1": (1.0, 2.0), "usv2": (3.0, 4.0)}
    assert parse(FormationSpec, to_table(custom), "formation") == custom
    assert hash(custom) == hash(copy.deepcopy(custom)) and pickle.loads(pickle.dumps(custom)) == custom
    with pytest.raises(TypeError):
        custom.offsets["usv1"] = (0.0, 0.0)


# --- the typed formation builder against the pre-refactor one ------------------------------------------

_MEASURED = ("source = \"reference\"  # the paper: slots from the leader's desired trajectory", "source = \"measured\"")
# sha256 of _slots_digest computed with the pre-refactor usv_mj/formation.py + guidance.py (commit fb7b23c,
# build_references(scenario, make_reference)); the typed path must reproduce them bit for bit. Four of
# them (fleet_v25, harbour_obstacles, paper_measured_leader[:tau]) re-recorded from the tree of
# 6485142 with numpy's X86_V3 kernels (tests/conftest.py): the AVX-512 kernels gave other bits.
_RECORDED = {
    "paper_fig13_15_formation": "e842ddb990b845a04ae61b4d137f496b65ec172371752fad0014ae07d1567eb5",
    "fleet_v25": "ee8ec7770569b57847ff3d1074bd41ba9c5ee96c331edb2b3d8b74c49c66c9a8",
    "harbour_obstacles": "deb040ea6fe2c4917d2ee36604889f36a051df44cb77e3425ccd797f6f4580a9",
    "fleet_grid100": "0f0e862fc759ff4e3627b7d67789dfa716499d43dd51e01bd6e87cbd091ffbcf",
    "paper_measured_world": "7aae73902d25d298e706327da35cb835909711c818b94cce859c3088e0177ab0",
    "paper_measured_world:tau": "cc6f2d49f8c69678a57434fd64ce179635889ec464e005b1d420f04a06a9e252",
    "paper_measured_leader": "0cfa3be890221b28a4e3c13f2a2ba3220bd5053f2f37fdb7c877b9a8086d5841",
    "paper_measured_leader:tau": "fdecc392a718d17d0d9a410aa6cdf42f11326b8096524e00af5e77b7d30cb778",
}


def _scenario(name):
    if not name.startswith("paper_measured"):
        return sc.load(name)
    text = sc.load("paper_fig13_15_formation_saturated").text  # recorded with the 1000 N limit
    assert _MEASURED[0] in text
    text = text.replace(*_MEASURED)
    if name == "paper_measured_leader":
        text = text.replace('frame = "world"', 'frame = "leader"\nfilter_time = 0.2')
    return sc.parse(text, f"{name}.toml")


def _typed_pairs(s):
    refs = [None if v.reference is None else REFERENCES.build(v.reference) for v in s.vessels]
    return build_references(s.formation, s.vessel_names, refs, eta0=[v.eta0 for v in s.vessels],
                            nu0=[v.nu0 for v in s.vessels], hulls=[v.hull for v in s.vessels])


def _slots_digest(pairs, n, use_tau):
    """Hash of every pair's indices and samples: on a grid, at a few single times, then (with a
    measured leader) through 200 observed control periods."""
    h = hashlib.sha256()
    for ref, index in pairs:
        h.update(np.asarray(index, np.int64).tobytes())
        if getattr(ref, "precomputable", True):
            h.update(np.ascontiguousarray(ref.sample(np.linspace(0.0, 30.0, 301))).tobytes())
    for t in (0.0, 0.5, 0.9):
        for ref, _ in pairs:
            h.update(np.ascontiguousarray(ref.sample(t)).tobytes())
    observers = [r for r, _ in pairs if hasattr(r, "observe")]
    for k in range(200 if observers else 0):
        t = 0.01 * k
        eta = np.stack([np.array([np.sin(0.3 * t + i), np.cos(0.2 * t) * i, 0.1 * t + 0.2 * i]) for i in range(n)])
        nu = np.stack([np.array([0.5 + 0.1 * np.sin(t), 0.05 * i, 0.02 * np.cos(t)]) for i in range(n)])
        tau = np.stack([np.array([1.0 + t, -0.5, 0.1 * i]) for i in range(n)]) if use_tau else None
        for r in observers:
            r.observe(t, eta, nu, tau, np.full((n, 3), 0.01 * t) if use_tau else None)
        for times in (t + 0.004, np.array([t, t + 0.002])):
            for ref, _ in pairs:
                h.update(np.ascontiguousarray(ref.sample(times)).tobytes())
    return h.hexdigest()


@pytest.mark.parametrize("case", sorted(_RECORDED))
def test_typed_formation_builder_reproduces_the_old_slots(case):
    name, _, tau = case.partition(":")
    s = _scenario(name)
    pairs = _typed_pairs(s)
    assert _slots_digest(pairs, len(s.vessels), bool(tau)) == _RECORDED[case]


def test_measured_formation_has_one_observing_slot_and_needs_the_initial_state():
    s = _scenario("paper_measured_world")
    pairs = _typed_pairs(s)
    assert [type(r) for r, _ in pairs].count(MeasuredSlot) == 1
    refs = [REFERENCES.build(v.reference) if v.reference else None for v in s.vessels]
    with pytest.raises(ValueError, match="needs eta0, nu0 and hulls"):
        build_references(s.formation, s.vessel_names, refs)


def test_no_formation_gives_the_vessels_own_references():
    line = gd.Line(heading=0.3)
    pairs = build_references(None, ["a", "b", "c"], [line, None, gd.PaperTD1()])
    assert [r for r, _ in pairs][0] is line and [i.tolist() for _, i in pairs] == [[0], [2]]


# --- reference_tracks -------------------------------------------------------------------------------

def test_reference_tracks_sample_every_precomputable_reference():
    s = _scenario("paper_measured_world")
    measured = _typed_pairs(s)
    tracks = gd.reference_tracks(measured, s.vessel_names, 12.0, samples=50)
    assert list(tracks) == ["usv0"]  # the followers' slots follow the measured leader: left out
    t = np.linspace(0.0, 12.0, 50)
    np.testing.assert_array_equal(tracks["usv0"], np.stack([measured[0][0].sample(x)[0, :2] for x in t]))
    world = _typed_pairs(sc.load("paper_fig13_15_formation"))
    tracks = gd.reference_tracks(world, s.vessel_names, 12.0, samples=50)
    assert list(tracks) == ["usv0", "usv1", "usv2"] and all(v.shape == (50, 2) for v in tracks.values())
    for ref, (i,) in world:  # vectorized in t, identical to sampling one time at a time
        np.testing.assert_array_equal(tracks[s.vessel_names[i]], np.stack([ref.sample(x)[0, :2] for x in t]))


def test_reference_tracks_of_a_multi_vessel_reference_and_a_plain_wrapper():
    from usv_mj.formation import FormationReference

    class Shifted:  # like sweep's time-shifted wrapper: no precomputable attribute
        def __init__(self, inner):
            self.inner = inner

        def sample(self, t):
            return self.inner.sample(np.asarray(t) + 1.0)

    circle = gd.Circle(radius=4.0)
    slots = FormationReference(circle, [[-1.0, 0.0], [0.0, 2.0]], "leader")
    tracks = gd.reference_tracks([(Shifted(circle), np.array([0])), (slots, np.array([1, 2]))], ["a", "b", "c"], 9.0)
    t = np.linspace(0.0, 9.0, 400)
    np.testing.assert_array_equal(tracks["a"], circle.sample(t + 1.0)[:, 0, :2])
    np.testing.assert_array_equal(tracks["c"], slots.sample(t)[:, 1, 0, :2])
