"""A seeded fuzz campaign over ``usv-mj run``: mutants of the bundled scenarios, in process.

For every mutant: exit 0 with finite outputs, or exit 2 with one line naming the key, or exit
3 with the divergence named; never a traceback, a hang, or a wrong type silently accepted.
"""
from __future__ import annotations

import datetime
import json
import math
import re
import signal
import tomllib
from pathlib import Path

import numpy as np
import pytest

from usv_mj import cli, recording

ROOT = Path(__file__).resolve().parents[1]
SEED = 14
N_MUTANTS = 320
# Small, fast scenarios (the fleets of 25 and 100 vessels cost seconds to build each).
BASES = ["open_loop_turn", "paper_fig03_06_observer", "paper_fig07_09_backstepping", "paper_fig10_12_tsm",
         "station_keeping_storm", "head_on", "harbour_obstacles", "paper_fig13_15_formation"]
# A hang detector, not a speed test: a mutant whose laws form a new pair of groups compiles its plant
# block first (the open-loop + FTFISM pair of mutant 49: ~31 s on this machine with a fresh cache).
HANG_S = 120
HOSTILE = ["abc", "", -1, 0, -1.0, 0.0, 1e300, -1e300, math.nan, math.inf, -math.inf, True, False, [], {},
           [1.0], [1.0, 2.0], {"x": 1}, datetime.date(2020, 1, 1), 10 ** 12, 1e-12, [[1.0]], "nobody"]


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
    if isinstance(v, (int, datetime.date)):
        return str(v) if not isinstance(v, datetime.date) else v.isoformat()
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return "{" + ", ".join(f"{json.dumps(k)} = {_toml_value(x)}" for k, x in v.items()) + "}"


def dumps(doc: dict) -> str:
    """TOML text of ``doc``: every top-level key one line, tables inline (valid TOML 1.0)."""
    return "\n".join(f"{json.dumps(k)} = {_toml_value(v)}" for k, v in doc.items()) + "\n"


def _leaves(node, path=()):
    """Every (path, value) of the document, tables and lists included."""
    if isinstance(node, dict):
        for k, v in node.items():
            yield path + (k,), v
            yield from _leaves(v, path + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield path + (i,), v
            yield from _leaves(v, path + (i,))


def _kind(v) -> str:
    if isinstance(v, bool):
        return "bool"
    if isinstance(v, (int, float)):
        return "number"
    return {str: "string", list: "list", dict: "table"}.get(type(v), "date")


def _set(doc, path, value):
    node = doc
    for p in path[:-1]:
        node = node[p]
    if value is _DELETE:
        del node[path[-1]]
    else:
        node[path[-1]] = value


_DELETE = object()


def mutants():
    rng = np.random.default_rng(SEED)
    docs = {name: tomllib.loads((ROOT / "scenarios" / f"{name}.toml").read_text()) for name in BASES}
    for i in range(N_MUTANTS):
        name = BASES[i % len(BASES)]
        doc = json.loads(json.dumps(docs[name]))  # a deep copy (the bases hold no dates)
        leaves = [(p, v) for p, v in _leaves(doc) if p[0] != "name"]
        path, old = leaves[rng.integers(len(leaves))]
        r = rng.random()
        if r < 0.1 and isinstance(path[-1], str):
            value, what = _DELETE, "deleted"
        elif r < 0.15 and isinstance(old, dict):
            path, value, what = path + ("no_such_key",), 1.0, "unknown key"
        else:
            value = HOSTILE[rng.integers(len(HOSTILE))]
            # A table where a list of tables may stand (disturbance = [] for none) is no wrong type.
            empty = value in ([], {}) and {_kind(value), _kind(old)} == {"list", "table"}
            what = "wrong type" if _kind(value) != _kind(old) and not empty else "value"
        _set(doc, path, value)
        yield pytest.param(name, dumps(doc), path, what, id=f"{i}-{name}-{'.'.join(map(str, path))}-{what}")


def _on_alarm(signum, frame):
    raise TimeoutError(f"a mutant ran over {HANG_S} s")


@pytest.mark.parametrize("base,text,path,what", list(mutants()))
def test_mutant_is_run_refused_or_diverged(tmp_path, capfd, base, text, path, what):
    scenario = tmp_path / f"{base}.toml"
    scenario.write_text(text)
    out = tmp_path / "out"
    old = signal.signal(signal.SIGALRM, _on_alarm)
    signal.alarm(HANG_S)
    try:
        code = cli.main(["run", str(scenario), "--out", str(out), "--duration", "0.2", "--quiet"])
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
    stdout, stderr = capfd.readouterr()
    lines = stderr.strip().splitlines()
    if code == 2:
        assert len(lines) == 1 and lines[0].startswith("usv-mj: error: "), stderr
        named = [str(p) for p in path if isinstance(p, str)] + ["TOML"]
        # the mutated key, or the key whose cross-reference it broke (formation.leader = 'usv0')
        assert any(k in lines[0] for k in named) or re.search(r"\.toml: [\w\[\]\.]+( = |: )", lines[0]), \
            (path, lines[0])
        assert not (out / "run.mcap").exists() or what == "value"
        return
    assert what not in ("wrong type", "unknown key"), (path, what, code, stdout)
    if code == 3:
        assert "diverged at t = " in stdout, stdout
        end = recording.read_metadata(out / "run.mcap", recording.END_NAME)
        assert end["status"] == "diverged" and end["reason"], end
        _assert_finite(out / "run.mcap", path)  # the record where it diverged is not logged as null
        return
    assert code == 0, (code, stdout, stderr)
    report = json.loads((out / "metrics.json").read_text(), parse_constant=lambda c: pytest.fail(c))
    assert report["status"] == "ok"
    _assert_finite(out / "run.mcap", path)


_CORE = ("t", "eta", "nu", "tau", "tau_cmd", "eta_d", "eta_d_dot", "delta", "delta_hat", "ctrl")


def _assert_finite(log_path, path) -> None:
    log = recording.read(log_path)
    assert all(np.isfinite(v).all() for fields in log.values() for k, v in fields.items() if k in _CORE), path
