"""Behaviour is unchanged by refactors: every bundled scenario's logged state, a sweep's first
runs, a comparison's variants and every suite task hash to the digests recorded before the
architecture refactor (tests/data/digests.json, written by ``python tests/digest.py --write``)."""
import json

import pytest

import digest

_RECORDED = json.loads(digest.PATH.read_text())


@pytest.fixture(autouse=True)
def _numpy_kernels_as_recorded():
    """The digests hold for numpy's X86_V3 kernels (tests/conftest.py turns off the AVX-512 ones)."""
    from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__
    on = [f for f in ("X86_V4", "AVX512_ICL", "AVX512_SPR") if f in __cpu_dispatch__ and __cpu_features__.get(f)]
    if on:
        pytest.fail(f"numpy's {', '.join(on)} kernels are on: the digests are recorded without them "
                    "(set NPY_DISABLE_CPU_FEATURES before numpy is imported, see tests/conftest.py)")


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
