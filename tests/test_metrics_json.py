"""metrics.json keeps meaningful digits: simulated times to 1 ns, wall time to 1 ms, the rest to
6 significant digits; the in-memory report (what compare, sweeps and the console use) is exact."""
import json
import math

import pytest

from usv_mj import metrics, run
from usv_mj.cli.common import load


def _floats(value, key=""):
    if isinstance(value, dict):
        for k, v in value.items():
            yield from _floats(v, k)
    elif isinstance(value, list):
        for v in value:
            yield from _floats(v, key)
    elif isinstance(value, float):
        yield key, value


def _significant(x: float) -> int:
    """Digits of the shortest repr that round-trips (what json writes)."""
    return len(repr(x).split("e")[0].replace("-", "").replace(".", "").strip("0")) if x else 0


def test_rounded_rules_by_key():
    report = {"duration": 80.00000000001793, "wall_time": 12.3456789, "settling_time": 4.180000000000001,
              "t": -1e-13, "vessels": {"usv0": {"rms_position_error": 0.012345678912, "peak_tau": [2.0, 1 / 3]}},
              "seed": 7, "status": "ok", "stop_reason": None, "fleet": {"collisions": 0, "min_separation": math.inf}}
    out = metrics.rounded(report)
    assert out["duration"] == 80.0 and out["settling_time"] == 4.18 and out["wall_time"] == 12.346
    assert out["t"] == 0.0 and math.copysign(1, out["t"]) == 1.0  # no "-0.0"
    assert out["vessels"]["usv0"] == {"rms_position_error": 0.0123457, "peak_tau": [2.0, 0.333333]}
    assert out["seed"] == 7 and out["status"] == "ok" and out["stop_reason"] is None
    assert out["fleet"] == {"collisions": 0, "min_separation": math.inf}


def test_metrics_json_of_a_run_has_no_float_noise(tmp_path):
    scenario = load("head_on", duration=2.0)
    _, report = run.simulate(scenario, tmp_path)
    assert report["duration"] != 2.0  # measured: 1.9999999999998905 (2000 steps of 1 ms summed)
    text = (tmp_path / "metrics.json").read_text()
    written = json.loads(text)
    assert written["duration"] == 2.0 and "99999999" not in text and "00000000" not in text
    exact = dict(_floats(report))
    for key, value in _floats(written):
        if key in metrics._SIM_TIMES or key.endswith("_time") and key != "wall_time":
            assert value == round(value, metrics.TIME_DECIMALS), (key, value)
        elif key != "wall_time":
            assert _significant(value) <= metrics.SIGNIFICANT_DIGITS, (key, value)
    for name, m in written["vessels"].items():  # the same numbers as the exact report, to 6 digits
        for key, value in m.items():
            expected = report["vessels"][name][key]
            if expected is None:
                assert value is None, (name, key)
            else:
                assert value == pytest.approx(expected, rel=5e-6, abs=1e-12), (name, key)
    assert exact  # the report had floats to compare
