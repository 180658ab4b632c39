"""Every controller and observer kind: its typed spec (units, bounds, docs), its builder, the same
numbers as the pre-refactor preset path, and bad tables refused with the whole key path."""
import dataclasses
import json
import re
import typing

import numpy as np
import pytest

import law_presets
from closed_loop import fleet
from usv_mj.controllers import FTFISM, FTFISMSpec, OpenLoopSpec, TSMSpec
from kinds import make_controller
from usv_mj.observers import FTDOGains, FTDOOracleSpec, FTDOPaperSpec, FTDOSpec
from kinds import make_observer
from usv_mj.observers.ftdo import TABLE2
from usv_mj.registry import CONTROLLERS, OBSERVERS
from usv_mj.specs import SpecError, parse, to_table

_RECORDED = json.loads(law_presets.PATH.read_text())
_FAMILIES = {"controllers": (CONTROLLERS, law_presets.CONTROLLER_CASES, law_presets.run_controller),
             "observers": (OBSERVERS, law_presets.OBSERVER_CASES, law_presets.run_observer)}
_CONTEXT = dict(dt=law_presets.DT, params=fleet(law_presets.N), n=law_presets.N)
_OPEN_LOOP_TAU = (9.0, -0.5, 0.2)  # the recorded open_loop case (its spec has no default tau)


_MANEUVER = {"surge_force": 2.0, "yaw_moment": 0.1, "zigzag_deg": 10.0}  # the recorded maneuver case (no default X)
# Kinds newer than the pre-refactor presets (no recorded case; tests/test_otter_run.py checks them).
_NEW = {"heading_autopilot": {"headings": ((0.0, 30.0),)}}


def _default_spec(family: str, kind: str):
    cls = _FAMILIES[family][0].get(kind).spec
    if kind == "maneuver":
        return cls(**_MANEUVER)
    if kind in _NEW:
        return cls(**_NEW[kind])
    return cls(tau=_OPEN_LOOP_TAU) if cls is OpenLoopSpec else cls()


def _assert_recorded(family: str, case: dict, outputs: dict) -> None:
    recorded = _RECORDED[family][law_presets.case_id(case)]
    assert law_presets.encode(outputs) == recorded  # float.hex of every element: bit for bit


def test_the_registries_hold_exactly_the_built_in_kinds():
    assert CONTROLLERS.names() == ["autopilot", "backstepping", "ftfism", "heading_autopilot", "maneuver", "open_loop",
                                   "pid", "tsm"]
    assert OBSERVERS.names() == ["eso", "ftdo", "ftdo_oracle", "ftdo_paper", "none"]


@pytest.mark.parametrize("family, kind", [(f, k) for f, (reg, _, _) in _FAMILIES.items() for k in reg.names()
                                          if k not in _NEW])
def test_default_spec_builds_the_law_of_the_old_preset(family, kind):
    """``build(Spec())`` gives, bit for bit, what ``make_*({"kind": kind})`` gave before the
    refactor (tests/data/law_presets.json) on seeded random states, reset included."""
    registry, _, run = _FAMILIES[family]
    law = registry.build(_default_spec(family, kind), **_CONTEXT)
    case = ({"kind": kind, "tau": list(_OPEN_LOOP_TAU)} if kind == "open_loop" else
            {"kind": kind, **_MANEUVER} if kind == "maneuver" else {"kind": kind})
    _assert_recorded(family, case, run(law))
    assert law.name == kind


@pytest.mark.parametrize("family, case", [(f, c) for f, (_, cases, _) in _FAMILIES.items() for c in cases],
                         ids=law_presets.case_id)
def test_parsed_tables_build_the_law_of_the_old_override_path(family, case):
    """Non-default tables (limits, anti-windup, ints for floats, per-vessel phi_tilde0, ...)
    parsed to specs build the recorded numbers, and so does the ``make_*`` shim."""
    registry, _, run = _FAMILIES[family]
    _assert_recorded(family, case, run(registry.build(registry.parse(case, "vessels[0].law"), **_CONTEXT)))
    shim = make_controller if family == "controllers" else make_observer
    _assert_recorded(family, case, run(shim(case, **_CONTEXT)))


@pytest.mark.parametrize("family", _FAMILIES)
def test_every_registered_kind_has_a_recorded_case(family):
    registry, cases, _ = _FAMILIES[family]
    assert {c["kind"] for c in cases} == set(registry.names()) - set(_NEW)


def _spec_fields(cls):
    hints = typing.get_type_hints(cls)
    return [(f, hints[f.name]) for f in dataclasses.fields(cls)]


@pytest.mark.parametrize("family, kind", [(f, k) for f, (reg, _, _) in _FAMILIES.items() for k in reg.names()])
def test_every_field_has_a_doc_a_unit_and_round_trips(family, kind):
    """Docs on every field, a unit on every field but flags and choices; ``to_table`` -> ``parse``
    gives the same spec."""
    spec = _default_spec(family, kind)
    for f, hint in _spec_fields(type(spec)):
        meta = f.metadata["spec"]
        assert meta["doc"], f"{kind}.{f.name} has no doc"
        unitless = hint is bool or typing.get_origin(hint) is typing.Literal  # flags and choices
        assert meta["unit"] or unitless, f"{kind}.{f.name} has no unit"
    table = {k: v for k, v in to_table(spec).items() if v is not None}
    assert table["kind"] == kind
    assert _FAMILIES[family][0].parse(table, "x") == spec


def test_presets_quote_their_sources():
    g = FTFISMSpec.paper()
    assert g == FTFISMSpec() and g.tau_max is None and g.wrap_heading
    table2 = (1, 4, 4, 0.3, 1.3, 0.1, 0.7, 0.5, 5, 7)  # Li et al. (2023), Table 2
    assert (g.k_s, g.a1, g.b3, g.theta1, g.theta2, g.l0, g.l1, g.l2, g.m, g.n) == table2
    assert FTDOSpec.default() == FTDOSpec() and FTDOGains is FTDOSpec
    paper = FTDOPaperSpec()
    assert FTDOSpec.paper() == paper
    assert {k: getattr(paper, k) for k in TABLE2} == TABLE2
    assert {k: getattr(FTDOOracleSpec(), k) for k in TABLE2} == TABLE2
    assert (FTDOSpec().alpha3, FTDOSpec().gamma3) == (40.0, 400.0)  # (s + 20)^2


_BAD_CONTROLLERS = [
    ({"kind": "ftfism", "k_s": -1.0}, "k_s = -1.0: expected a number > 0"),
    ({"kind": "ftfism", "a1": "4"}, "a1 = '4': expected a number > 0"),
    ({"kind": "ftfism", "b2": True}, "b2 = True: expected a number > 0"),
    ({"kind": "ftfism", "k_s": float("inf")}, "k_s = inf: expected a number > 0"),
    ({"kind": "ftfism", "k_s": float("nan")}, "k_s = nan: expected a number > 0"),
    ({"kind": "ftfism", "l0": -0.1}, "l0 = -0.1: expected a number >= 0"),
    ({"kind": "ftfism", "tau_max": [1.0, 2.0]}, "tau_max = [1.0, 2.0]: expected a list of 3 numbers > 0"),
    ({"kind": "ftfism", "tau_max": "none"}, "tau_max = 'none': expected a list of 3 numbers > 0"),
    ({"kind": "pid", "tau_max": [1.0, -1.0, 1.0]}, "tau_max[1] = -1.0: expected a number > 0"),
    ({"kind": "ftfism", "tau_max": [1.0, 2.0, float("inf")]}, "tau_max[2] = inf: expected a number > 0"),
    ({"kind": "ftfism", "m": 4}, "m = 4: expected an odd integer > 0"),
    ({"kind": "ftfism", "m": -3}, "m = -3: expected an odd integer > 0"),
    ({"kind": "ftfism", "n": 5.0}, "n = 5.0: expected an odd integer > 0"),
    ({"kind": "ftfism", "m": 9}, "m = 9: expected an odd integer < n = 7"),
    ({"kind": "ftfism", "m": 7}, "m = 7: expected an odd integer < n = 7"),
    ({"kind": "ftfism", "theta1": 1.0}, "theta1 = 1.0: expected a number > 0 and < 1"),
    ({"kind": "ftfism", "theta2": 0.9}, "theta2 = 0.9: expected a number > 1 and < 2"),
    ({"kind": "ftfism", "theta4": 2.0}, "theta4 = 2.0: expected a number > 1 and < 2"),
    ({"kind": "ftfism", "integral_init": "slide"}, "integral_init = 'slide': expected one of 'zero', 'sliding'"),
    ({"kind": "ftfism", "anti_windup": True}, "anti_windup = True: expected one of 'none', 'conditional'"),
    ({"kind": "ftfism", "gain": 1.0}, "gain: unknown key; expected one of tau_max, wrap_heading, k_s, a1, a2, a3, "
                                      "b1, b2, b3, theta1, theta2, theta3, theta4, l0, l1, l2, m, n, integral_init, "
                                      "anti_windup"),
    ({"kind": "backstepping", "k1": 0.0}, "k1 = 0.0: expected a number > 0"),
    ({"kind": "tsm", "p": 7}, "p = 7: expected an odd integer < 2 q = 6 (p/q < 2)"),
    ({"kind": "tsm", "q": 5}, "q = 5: expected an odd integer < p = 5 (p/q > 1)"),
    ({"kind": "tsm", "p": 4}, "p = 4: expected an odd integer > 0"),
    ({"kind": "tsm", "k_sw": -0.5}, "k_sw = -0.5: expected a number >= 0"),
    ({"kind": "pid", "feedforward": "yes"}, "feedforward = 'yes': expected true or false"),
    ({"kind": "pid", "wrap_heading": 1}, "wrap_heading = 1: expected true or false"),
    ({"kind": "open_loop"}, "tau: missing; expected a list of 3 finite numbers, or propeller_speed = [[t, n_1, ...], ...]"),
    ({"kind": "open_loop", "tau": [1, 2]}, "tau = [1, 2]: expected a list of 3 finite numbers"),
    ({"kind": "open_loop", "tau": [1, 2, 3], "wrap_heading": True},
     "wrap_heading: unknown key; expected one of tau_max, tau, propeller_speed"),
    ({"kind": "lqr"}, "kind = 'lqr': unknown controller kind; expected one of autopilot, backstepping, ftfism, "
                      "heading_autopilot, maneuver, open_loop, pid, tsm"),
    ({}, "kind: missing; expected one of autopilot, backstepping, ftfism, heading_autopilot, maneuver, open_loop, pid, "
         "tsm"),
]
_BAD_OBSERVERS = [
    ({"kind": "kalman"}, "kind = 'kalman': unknown observer kind; expected one of eso, ftdo, ftdo_oracle, ftdo_paper, "
                         "none"),
    ({"kind": "ftdo", "beta1": 1.2}, "beta1 = 1.2: expected a number > 0.5 and < 1"),
    ({"kind": "ftdo", "beta1": 0.5}, "beta1 = 0.5: expected a number > 0.5 and < 1"),
    ({"kind": "ftdo", "beta2": 1.0}, "beta2 = 1.0: expected a number > 1"),
    ({"kind": "ftdo_paper", "alpha1": -0.1}, "alpha1 = -0.1: expected a number > 0"),
    ({"kind": "ftdo", "gamma3": -1.0}, "gamma3 = -1.0: expected a number >= 0"),
    ({"kind": "ftdo_oracle", "lam": -1}, "lam = -1: expected a number > 0"),
    ({"kind": "ftdo", "alpha": 1.0}, "alpha: unknown key; expected one of lam, alpha1, alpha2, alpha3, beta1, beta2, "
                                     "gamma1, gamma2, gamma3, phi_tilde0"),
    *[({"kind": "ftdo", "phi_tilde0": bad}, f"phi_tilde0 = {bad!r}: expected a finite number or a list of at least 1 "
                                            f"finite numbers or a list of at least 1 lists of 3 finite numbers")
      for bad in ("big", [], [[0.1, 0.2]], [0.1, float("nan")])],
    ({"kind": "eso", "omega0": 0.0}, "omega0 = 0.0: expected a number > 0"),
    ({"kind": "eso", "omega0": "fast"}, "omega0 = 'fast': expected a number > 0"),
    ({"kind": "none", "lam": 1.0}, "lam: unknown key; expected one of (none)"),
]


@pytest.mark.parametrize("family, where, table, message", [
    pytest.param(family, where, t, m, id=f"{t.get('kind')}-{m.split(':')[0]}")
    for family, where, bad in (("controllers", "vessels[1].controller", _BAD_CONTROLLERS),
                               ("observers", "vessels[0].observer", _BAD_OBSERVERS))
    for t, m in bad])
def test_bad_tables_name_the_whole_key_path(family, where, table, message):
    with pytest.raises(SpecError, match=re.escape(f"{where}.{message}") + "$"):
        _FAMILIES[family][0].parse(table, where)


def test_a_law_table_that_is_not_a_table_lists_the_kinds():
    with pytest.raises(SpecError, match=re.escape("vessels[2].controller = 'ftfism': expected a table with a 'kind' "
                                                  "(one of autopilot, backstepping, ftfism, heading_autopilot, maneuver, open_loop, pid, "
                                                  "tsm)")):
        CONTROLLERS.parse("ftfism", "vessels[2].controller")


@pytest.mark.parametrize("make, message", [
    (lambda: FTFISMSpec(m=9), "m = 9: expected an odd integer < n = 7"),
    (lambda: FTFISMSpec(theta3=0.0), "theta3 = 0.0: expected a number > 0 and < 1"),
    (lambda: FTFISMSpec(anti_windup="always"), "anti_windup = 'always': expected one of 'none', 'conditional'"),
    (lambda: TSMSpec(p=5, q=5), "q = 5: expected an odd integer < p = 5 (p/q > 1)"),
    (lambda: FTDOSpec(phi_tilde0=(0.0, float("inf"))), "phi_tilde0[1] = inf: expected a finite number"),
])
def test_specs_built_in_python_run_the_same_checks(make, message):
    with pytest.raises(SpecError, match=re.escape(message) + "$"):
        make()


@pytest.mark.parametrize("phi_tilde0", [(0.1, 0.2), ((0.1, 0.2, 0.3),) * 2, ((0.1, 0.2),) * 3])
def test_phi_tilde0_that_fits_no_fleet_of_n_is_refused_by_the_builder(phi_tilde0):
    spec = FTDOSpec(phi_tilde0=phi_tilde0)
    with pytest.raises(SpecError, match=re.escape(f"phi_tilde0 = {phi_tilde0!r}: expected one number, 3 numbers")):
        OBSERVERS.build(spec, **_CONTEXT)


def test_a_law_takes_its_spec_whole():
    """The spec carries tau_max and wrap_heading too: one object configures the law."""
    spec = parse(FTFISMSpec, {"tau_max": [5.0, 3.0, 1.0], "wrap_heading": False, "anti_windup": "conditional"})
    law = FTFISM(spec, **_CONTEXT)
    assert law.gains is spec and not law.wrap_heading
    np.testing.assert_array_equal(law.tau_max, [5.0, 3.0, 1.0])
    assert law.kernel_spec()[1][0][3:5].tolist() == [0.0, 1.0]  # packed flags: wrap off, hold on
