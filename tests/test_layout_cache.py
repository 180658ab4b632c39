"""usv_mj.layout_cache: the mjData offsets from the disk cache are the measured ones."""
from __future__ import annotations

import json

from usv_mj import coupling, layout_cache

NAMES = ("qpos", "qvel", "qacc", "qfrc_passive", "ctrl", "time", "ncon")


def test_the_cached_offsets_are_the_measured_ones(tmp_path, monkeypatch):
    monkeypatch.setenv("USV_MJ_CACHE", str(tmp_path))
    measured = coupling._discover_offsets()
    calls = []

    def measure():
        calls.append(1)
        return coupling._discover_offsets()
    measure.__module__ = coupling.__name__  # keyed on coupling's source, as coupling's own call is
    first = layout_cache.offsets(measure, NAMES)
    second = layout_cache.offsets(measure, NAMES)
    assert calls == [1]  # the second came from the disk
    assert first == second == measured and list(second) == list(measured)  # same values, same order
    assert coupling._OFFSETS == measured  # what this process's coupling uses


def test_a_malformed_entry_is_measured_again(tmp_path, monkeypatch):
    monkeypatch.setenv("USV_MJ_CACHE", str(tmp_path))
    path = layout_cache.cache_dir() / f"{layout_cache.key(coupling._discover_offsets)}.json"
    path.parent.mkdir(parents=True)
    for bad in ("{", json.dumps([1, 2]), json.dumps({n: -1 for n in NAMES}), json.dumps({"qpos": 8})):
        path.write_text(bad)
        assert layout_cache.offsets(coupling._discover_offsets, NAMES) == coupling._discover_offsets()
        assert json.loads(path.read_text()) == coupling._discover_offsets()  # rewritten


def test_the_key_changes_with_the_measuring_source():
    a = layout_cache.key(coupling._discover_offsets)

    def other():
        return {}
    assert a.startswith("mjdata_offsets_") and layout_cache.key(other) != a  # this test module's bytes, not coupling's
