"""Per-call cost of every tracking law and observer at n = 1, 3, 100 vessels.

    PYTHONPATH=. python bench/bench_laws.py [--numpy]

Prints the median over repeats of the cost of one ``compute`` / ``update`` call [us], and with
``--numpy`` the plain-numpy reference (``compute_numpy`` / ``update_numpy``) for the ratio.
The first call (numba compilation or cache load) is excluded.
"""
from __future__ import annotations

import argparse
import sys
import timeit
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from closed_loop import fleet  # noqa: E402

from usv_mj.registry import CONTROLLERS, OBSERVERS  # noqa: E402

_CONTROLLERS = [{"kind": "ftfism"}, {"kind": "ftfism", "tau_max": [3.9, 0.17, 0.6], "anti_windup": "conditional"},
                {"kind": "backstepping"}, {"kind": "tsm"}, {"kind": "pid"}, {"kind": "open_loop", "tau": [1, 0, 0]}]
_OBSERVERS = [{"kind": "ftdo"}, {"kind": "ftdo_oracle"}, {"kind": "eso"}, {"kind": "none"}]


def _per_call(fn, number):
    fn()
    return 1e6 * min(timeit.repeat(fn, number=number, repeat=7)) / number


def _label(spec):
    return "+".join([spec["kind"]] + (["sat"] if "tau_max" in spec else []))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--numpy", action="store_true", help="also time the numpy reference")
    ap.add_argument("--sizes", type=int, nargs="+", default=[1, 3, 100])
    args = ap.parse_args(argv)
    rng = np.random.default_rng(0)
    print(f"{'law':<16}" + "".join(f"{'n=' + str(n):>12}" for n in args.sizes) + "   [us per call]")
    rows = [(_label(s), s, True) for s in _CONTROLLERS] + [(s["kind"], s, False) for s in _OBSERVERS]
    for label, spec, is_ctrl in rows:
        fast, ref = [], []
        for n in args.sizes:
            p = fleet(n)
            eta, nu, dh, tau = (rng.normal(size=(n, 3)) for _ in range(4))
            refs = rng.normal(size=(n, 3, 3))
            number = max(200, 20000 // n)
            if is_ctrl:
                law = CONTROLLERS.build(CONTROLLERS.parse(spec, 'controller'), dt=1e-3, params=p, n=n)
                law.reset(0.0, eta, nu, refs)
                fast.append(_per_call(lambda: law.compute(0.0, eta, nu, refs, dh), number))
                if args.numpy and hasattr(law, "compute_numpy"):
                    ref.append(_per_call(lambda: law.compute_numpy(0.0, eta, nu, refs, dh), number))
            else:
                law = OBSERVERS.build(OBSERVERS.parse(spec, 'observer'), dt=1e-3, params=p, n=n)
                law.reset(0.0, eta, nu)

                def call(law=law):
                    if hasattr(law, "set_truth"):
                        law.set_truth(dh)
                    return law.update(0.0, eta, nu, tau)
                fast.append(_per_call(call, number))
                if args.numpy and hasattr(law, "update_numpy"):
                    def call_np(law=law):
                        if hasattr(law, "set_truth"):
                            law.set_truth(dh)
                        return law.update_numpy(0.0, eta, nu, tau)
                    ref.append(_per_call(call_np, number))
        print(f"{label:<16}" + "".join(f"{v:12.2f}" for v in fast))
        if ref:
            print(f"{'  numpy':<16}" + "".join(f"{v:12.2f}" for v in ref)
                  + "   (x" + "/".join(f"{r / f:.0f}" for r, f in zip(ref, fast)) + ")")


if __name__ == "__main__":
    main()
