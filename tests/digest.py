"""Digests of every bundled scenario's logged state: the refactor guard (issue 11).

``python tests/digest.py --write`` records them (tests/data/digests.json); ``tests/test_digests.py``
recomputes them and asserts every one is identical, bit for bit.
"""
from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import numpy as np

DURATION = 5.0  # s of each scenario (shorter scenarios run whole)
PATH = Path(__file__).resolve().parent / "data" / "digests.json"


def bundled() -> list[str]:
    from usv_mj.scenario import SCENARIOS_DIR
    return sorted(p.stem for p in SCENARIOS_DIR.glob("*.toml"))


def digest(name: str, *, compiled: bool = True) -> dict[str, str]:
    """sha256 of each logged field's float64 bytes (and one over all of them)."""
    from usv_mj import scenario, sim
    sc = scenario.load(name)
    result = sim.Simulation(sc, compiled=compiled).run(duration=min(DURATION, sc.simulation.duration))
    return _hash_arrays(result.arrays)


def _hash_arrays(arrays) -> dict[str, str]:
    out, total = {}, hashlib.sha256()
    for key in sorted(arrays):
        raw = np.ascontiguousarray(arrays[key], dtype=np.float64).tobytes()
        out[key] = hashlib.sha256(raw).hexdigest()
        total.update(key.encode() + raw)
    out["*"] = total.hexdigest()
    return out


def sweep_digest(name: str, rows: int = 4) -> dict[str, str]:
    """The first ``rows`` runs of a bundled sweep (law-side model errors, per-run seeds), 2 s each."""
    from usv_mj import sweep
    from usv_mj.scenario import SCENARIOS_DIR
    spec = sweep.load_sweep(SCENARIOS_DIR / f"{name}.toml")
    out = {}
    for item in sweep.plan(spec)[:rows]:
        sim = sweep.build_simulation(spec, item, sweep.draw(spec, item.seed))
        out[item.run_id(spec)] = _hash_arrays(sim.run(duration=2.0).arrays)["*"]
    return out


def compare_digest(name: str, controllers=("ftfism", "backstepping", "tsm"),
                   observers=("ftdo", "none")) -> dict[str, str]:
    """Each controller x observer variant of a scenario, as ``usv-mj compare`` builds it, 2 s each."""
    from usv_mj import compare, scenario, sim
    sc = scenario.load(name)
    return {f"{c}+{o}": _hash_arrays(sim.Simulation(compare.variant(sc, c, o)).run(duration=2.0).arrays)["*"]
            for c in controllers for o in observers}


def suite_digest(steps: int = 50) -> dict[str, str]:
    """Every suite task: ``steps`` steps of a fixed action sequence from reset (random = 0)."""
    from usv_mj import suite
    out = {}
    for domain, task in suite.ALL_TASKS:
        env = suite.load(domain, task, task_kwargs={"random": 0})
        spec = env.action_spec()
        actions = np.random.default_rng(0).uniform(spec.minimum, spec.maximum, (steps, *spec.shape))
        obs, rewards = [], []
        ts = env.reset()
        for a in actions:
            obs.append(np.concatenate([np.ravel(v) for v in ts.observation.values()]))
            ts = env.step(a)
            rewards.append(ts.reward)
        out[f"{domain}.{task}"] = _hash_arrays({"obs": np.stack(obs), "reward": np.asarray(rewards),
                                                "qpos": env.physics.data.qpos.copy()})["*"]
    return out


def everything() -> dict:
    out = {name: digest(name) for name in bundled() if not name.startswith("sweep_")}
    out["sweep:sweep_paper_single"] = sweep_digest("sweep_paper_single")
    out["compare:paper_fig10_12_tsm"] = compare_digest("paper_fig10_12_tsm")
    out["suite"] = suite_digest()
    return out


if __name__ == "__main__":
    digests = everything()
    if "--write" in sys.argv:
        PATH.write_text(json.dumps(digests, indent=1, sort_keys=True) + "\n")
    print(json.dumps({k: v.get("*", v) for k, v in digests.items()}, indent=1))
