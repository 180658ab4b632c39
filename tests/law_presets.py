"""Outputs of every controller and observer kind on seeded random states, recorded through the
pre-refactor preset path (``make_controller`` / ``make_observer`` with a dict, commit fb7b23c).

``python tests/law_presets.py --write`` records them (tests/data/law_presets.json, floats as
``float.hex`` so the comparison is bit for bit); ``tests/test_law_specs.py`` rebuilds each law from
its typed spec and asserts the same numbers. Only ``make_controller``/``make_observer`` are used
here, so the recorder runs unchanged on the old and the new tree.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

PATH = Path(__file__).resolve().parent / "data" / "law_presets.json"
N, STEPS, DT = 3, 6, 0.01
_LIMIT = [5.0, 3.0, 1.0]  # [N, N, N m]: random states saturate some axes

CONTROLLER_CASES = [
    {"kind": "ftfism"},
    {"kind": "ftfism", "tau_max": _LIMIT, "anti_windup": "conditional", "integral_init": "sliding", "k_s": 2},
    {"kind": "backstepping"},
    {"kind": "backstepping", "k1": 0.5, "wrap_heading": False},
    {"kind": "tsm"},
    {"kind": "tsm", "p": 7, "q": 5, "phi": 0.1, "tau_max": _LIMIT},
    {"kind": "pid"},
    {"kind": "pid", "feedforward": False, "ki": 0},
    {"kind": "open_loop", "tau": [9.0, -0.5, 0.2]},
    {"kind": "open_loop", "tau": [9.0, -0.5, 0.2], "tau_max": _LIMIT},
    {"kind": "autopilot"},
    {"kind": "autopilot", "reference_model": False, "integral": False, "speed": 0.4, "layout": "full"},
    {"kind": "maneuver", "surge_force": 2.0, "yaw_moment": 0.1, "zigzag_deg": 10.0},
]
OBSERVER_CASES = [
    {"kind": "ftdo"},
    {"kind": "ftdo", "phi_tilde0": [0.1, -0.2, 0.3], "alpha1": 1, "gamma3": 4.0},
    {"kind": "ftdo_paper"},
    {"kind": "ftdo_paper", "phi_tilde0": 0.5},
    {"kind": "ftdo_oracle"},
    {"kind": "ftdo_oracle", "phi_tilde0": [[0.1, 0.2, 0.3], [0.0, -0.1, 0.0], [1.0, 0.0, -1.0]]},
    {"kind": "eso"},
    {"kind": "eso", "omega0": 5},
    {"kind": "none"},
]


def case_id(table: dict) -> str:
    return json.dumps(table, sort_keys=True)


def _inputs(seed: int):
    """eta, nu (STEPS, N, 3) with headings up to ~ +-30 rad, ref (STEPS, N, 3, 3), a (STEPS, N, 3)."""
    rng = np.random.default_rng(seed)
    eta = rng.normal(size=(STEPS, N, 3)) * [3.0, 3.0, 10.0]
    nu = rng.normal(size=(STEPS, N, 3))
    ref = rng.normal(size=(STEPS, N, 3, 3))
    return eta, nu, ref, rng.normal(size=(STEPS, N, 3))


def run_controller(law) -> dict[str, np.ndarray]:
    """tau of STEPS ``compute`` calls after ``reset`` and the law's final internals."""
    eta, nu, ref, delta_hat = _inputs(11)
    law.reset(0.0, eta[0], nu[0], ref[0])
    tau = np.array([law.compute(DT * k, eta[k], nu[k], ref[k], delta_hat[k]).copy() for k in range(STEPS)])
    return {"out": tau, **{k: np.array(v) for k, v in law.internals.items()}}


def run_observer(law) -> dict[str, np.ndarray]:
    """Delta_hat of STEPS ``update`` calls after ``reset`` (the oracle given a random truth) and
    the observer's final internals."""
    eta, nu, _, tau = _inputs(12)
    truth = 0.1 * _inputs(13)[3]
    law.reset(0.0, eta[0], nu[0])
    out = []
    for k in range(STEPS):
        if hasattr(law, "set_truth"):
            law.set_truth(truth[k])
        out.append(law.update(DT * (k + 1), eta[k], nu[k], 20.0 * tau[k]).copy())
    return {"out": np.array(out), **{k: np.array(v) for k, v in law.internals.items()}}


def encode(arrays: dict[str, np.ndarray]) -> dict[str, str]:
    """Each array's elements (C order) as space-separated ``float.hex`` (exact)."""
    return {k: " ".join(float(x).hex() for x in np.ravel(v)) for k, v in arrays.items()}


def record() -> dict:
    from kinds import CS2, make_controller
    from usv_mj.hydrodynamics import FleetParams, HullParams
    from kinds import make_observer
    params = FleetParams((CS2.hull,) * N)
    kw = dict(dt=DT, params=params, n=N)
    return {"controllers": {case_id(c): encode(run_controller(make_controller(c, **kw))) for c in CONTROLLER_CASES},
            "observers": {case_id(o): encode(run_observer(make_observer(o, **kw))) for o in OBSERVER_CASES}}


if __name__ == "__main__":
    if sys.argv[1:] != ["--write"]:
        sys.exit("usage: python tests/law_presets.py --write")
    PATH.write_text(json.dumps(record(), indent=1, sort_keys=True) + "\n")
    print(f"wrote {PATH}")
