"""Behaviour is unchanged by refactors: every bundled scenario's logged state, a sweep's first
runs, a comparison's variants and every suite task hash to the digests recorded before the
architecture refactor (tests/data/digests.json, written by ``python tests/digest.py --write``)."""
import json

import pytest

import digest

_RECORDED = json.loads(digest.PATH.read_text())


@pytest.mark.parametrize("name", [n for n in _RECORDED if ":" not in n and n != "suite"])
def test_scenario_digest(name):
    assert digest.bundled().count(name) == 1
    assert digest.digest(name) == _RECORDED[name]


def test_every_bundled_scenario_has_a_digest():
    assert {n for n in digest.bundled() if not n.startswith("sweep_")} <= set(_RECORDED)


def test_sweep_digest():
    assert digest.sweep_digest("sweep_paper_single") == _RECORDED["sweep:sweep_paper_single"]


def test_compare_digest():
    assert digest.compare_digest("paper_fig10_12_tsm") == _RECORDED["compare:paper_fig10_12_tsm"]


def test_suite_digest():
    assert digest.suite_digest() == _RECORDED["suite"]
