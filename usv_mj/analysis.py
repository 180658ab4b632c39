"""Metrics of tracking runs, the paper's theoretical time bounds, and its figures.

Metrics take logged arrays (``t`` (T,), ``eta``/``eta_d``/``tau`` (T, n, 3)) and return per-vessel
arrays. Bounds take the gain dataclasses of :mod:`usv_mj.observers` and
:mod:`usv_mj.controllers` and return seconds; docs/paper.md derives each one.
"""
from __future__ import annotations


import numpy as np

__all__ = ["position_error", "tracking_metrics", "settling_time", "ftdo_bound_printed",
           "ftdo_bound_correct", "ftdo_settling_time", "ftdo_sup_without_alpha3",
           "ftdo_exceedance_threshold", "eq20_numbers", "gains_label", "bounds_rows", "bounds_report",
           "reaching_bound", "reaching_time", "theoretical_bounds", "SETTLING_BAND",
           "E0_SPLIT"]

SETTLING_BAND = 0.05  # [m] position-error band for the settling time (issue 3)


def _trapz(y, t, axis=0):
    return np.trapezoid(y, t, axis=axis)


def position_error(eta, eta_d) -> np.ndarray:
    """|p - p_d| [m], shape (T, n) (horizontal position only)."""
    d = np.asarray(eta)[..., :2] - np.asarray(eta_d)[..., :2]
    return np.linalg.norm(d, axis=-1)


def settling_time(t, err, band=SETTLING_BAND) -> np.ndarray:
    """First time after which ``err`` (T, n) stays below ``band``; ``inf`` if it never does
    (or is still outside at the last sample), ``t[0]`` if it always is."""
    t, err = np.asarray(t), np.asarray(err)
    out = np.full(err.shape[1:], np.inf)
    outside = err >= band
    for idx in np.ndindex(err.shape[1:]):
        col = outside[(slice(None),) + idx]
        if not col.any():
            out[idx] = t[0]
        elif not col[-1]:
            out[idx] = t[np.flatnonzero(col)[-1] + 1]
    return out


def tracking_metrics(t, eta, eta_d, tau, *, t0=0.0, band=SETTLING_BAND) -> dict[str, np.ndarray]:
    """IAE, ISE, ITAE of the position error e = |p - p_d| [m s, m^2 s, m s^2], its RMS after
    ``t0`` [m], the settling time to ``band`` [s], the peak |tau| per axis (n, 3), the control
    energy int tau^T tau dt [N^2 s, mixed units: sum over axes]. Chattering (the total
    variation of tau) is not computed here from log samples: the loop accumulates it at the
    control rate (``RunResult.total_variation``, usv_mj/fastloop.py)."""
    t, tau = np.asarray(t, float), np.asarray(tau, float)
    e = position_error(eta, eta_d)
    late = t >= t0
    return {
        "iae": _trapz(e, t),
        "ise": _trapz(e * e, t),
        "itae": _trapz(t[:, None] * e, t),
        "rms_after_t0": np.sqrt(np.mean(e[late] ** 2, axis=0)),
        "settling_time": settling_time(t, e, band),
        "peak_tau": np.abs(tau).max(axis=0),
        "control_energy": _trapz((tau * tau).sum(-1), t),
    }


# --- theoretical bounds ---------------------------------------------------------------------

def ftdo_bound_printed(g) -> float:
    """Theorem 1, eq. 20 as printed: 1/(2^((1+b1)/2) a1 (1-b1)) + 1/(2^((1+b2)/2) a2 (b2-1)).

    It drops the factor 2 that Lemma 3 gives for V' <= -c1 V^((1+b1)/2) - c2 V^((1+b2)/2)
    (1 - (1+b1)/2 = (1-b1)/2), so it is half the Lyapunov bound and is exceeded by the true
    settling time for the paper's gains (docs/paper.md).
    """
    return (1.0 / (2 ** ((1 + g.beta1) / 2) * g.alpha1 * (1 - g.beta1))
            + 1.0 / (2 ** ((1 + g.beta2) / 2) * g.alpha2 * (g.beta2 - 1)))


def ftdo_bound_correct(g) -> float:
    """A valid bound for the oracle FT-DO error, per axis: |e|' <= -a1 |e|^b1 - a2 |e|^b2, so
    (Lemma 3 on y = |e|, dropping a3) T <= 1/(a1 (1 - b1)) + 1/(a2 (b2 - 1))."""
    return 1.0 / (g.alpha1 * (1 - g.beta1)) + 1.0 / (g.alpha2 * (g.beta2 - 1))


def ftdo_settling_time(g, e0=np.inf, eps=0.0, *, with_alpha3=True) -> float:
    """Exact time for |e|' = -(a1 |e|^b1 + a2 |e|^b2 + a3 |e|) to go from e0 to eps (the oracle
    FT-DO's per-axis error, eq. 21); ``e0 = inf`` gives the supremum over initial errors.
    ``with_alpha3=False`` drops the a3 term: the system eq. 23's Lyapunov inequality (and so
    eq. 20) is derived for."""
    a3 = g.alpha3 if with_alpha3 else 0.0
    f = lambda e: 1.0 / (g.alpha1 * e ** g.beta1 + g.alpha2 * e ** g.beta2 + a3 * e)  # noqa: E731
    return _integral(f, eps, e0)


def ftdo_sup_without_alpha3(g) -> float:
    """Closed form of sup_e0 T(e0) for |e|' = -a1 |e|^b1 - a2 |e|^b2 (eq. 21 without a3, the
    system of eq. 23): with mu = 1 - b1, s = b2 - b1 (a Mellin integral, 0 < mu < s),

        int_0^inf de / (a1 e^b1 + a2 e^b2) = pi (a1/a2)^(mu/s) / (a1 s sin(pi mu/s)),

    which is pi / ((b2 - b1) sqrt(a1 a2)) when b1 + b2 = 2 and pi / ((b2 - b1) a1) if also
    a1 = a2 (Table 2: pi / (0.3 x 0.15) = 69.81 s)."""
    mu, s = 1.0 - g.beta1, g.beta2 - g.beta1
    return float(np.pi * (g.alpha1 / g.alpha2) ** (mu / s) / (g.alpha1 * s * np.sin(np.pi * mu / s)))


def ftdo_exceedance_threshold(g, bound=None, *, with_alpha3=True) -> float:
    """The initial error e0 [m/s] above which the exact time to e = 0 exceeds ``bound`` [s]
    (default: eq. 20 as printed, :func:`ftdo_bound_printed`); ``inf`` if the supremum does not.
    Table 2: ~19.56 without a3, ~1.568e4 with it (the printed bound holds below them)."""
    bound = ftdo_bound_printed(g) if bound is None else float(bound)
    if not bound > 0:
        raise ValueError(f"ftdo_exceedance_threshold: bound = {bound!r}: expected a time > 0 [s]")
    if ftdo_settling_time(g, with_alpha3=with_alpha3) <= bound:
        return np.inf
    excess = lambda u: ftdo_settling_time(g, np.exp(u), with_alpha3=with_alpha3) - bound  # noqa: E731
    lo, hi = 0.0, 1.0
    while excess(lo) > 0:
        lo -= 8.0
    while excess(hi) < 0:
        hi += 8.0
    from scipy.optimize import brentq  # noqa: PLC0415 - scipy is slow to import; runs never need it
    return float(np.exp(brentq(excess, lo, hi, xtol=1e-13, rtol=1e-13)))


_E_TINY = 1e-200  # below it the rate is a pure power law to double precision
_E_HUGE = (1e200, 1e100, 1e50)  # the largest whose f(e), f(2e) do not overflow is the upper cut


def _power_tail(f, e, sign) -> float:
    """int of f beyond e (sign -1: from 0 to e; +1: from e to inf) for f ~ c e^-k there, k
    measured over one octave: e f(e) / |1 - k|; inf if the integral diverges (k >= 1 towards
    0, k <= 1 towards inf: no finite time)."""
    k = np.log(f(e) / f(2.0 * e)) / np.log(2.0)
    if (1 - k) * sign >= 0:
        return np.inf
    return float(e * f(e) / abs(1 - k))


def _upper_tail(f):
    """(cut, tail beyond it) with the largest cut of _E_HUGE at which f is representable."""
    for e in _E_HUGE:
        try:
            return e, _power_tail(f, e, +1)
        except (OverflowError, ZeroDivisionError):
            continue
    raise ValueError("analysis: the rate overflows above 1e50; no supremum computed")


def _integral(f, lo, hi):
    """int_lo^hi f(e) de for a rate-reciprocal f: quad in log e (smooth over decades) between
    _E_TINY and the upper cut, the power-law tails beyond them in closed form."""
    from scipy.integrate import quad  # noqa: PLC0415 - see brentq above
    total = 0.0
    if lo == 0:
        total, lo = _power_tail(f, _E_TINY, -1), _E_TINY
    if np.isinf(hi):
        cut, tail = _upper_tail(f)
        total, hi = total + tail, max(cut, lo)
    if hi > lo:
        total += quad(lambda u: f(np.exp(u)) * np.exp(u), np.log(lo), np.log(hi), limit=400)[0]
    return total


def reaching_bound(g) -> float:
    """Eq. 36 / Lemma 2: T_S = B2 pi / (2 sqrt(A1 A2) (B2 - B1)), A1 = 2^((3n-m)/2n) l1,
    A2 = 2^((n+m)/2n) l2, B1 = n + m, B2 = 2n (drops l0). Per axis this equals
    n pi / (2 sqrt(l1 l2) (n - m)) and is valid: with Delta_hat = Delta each axis of S obeys
    S' = -l0 S - l1 sig^(2-m/n)(S) - l2 sig^(m/n)(S)."""
    m, n = g.m, g.n
    a1 = 2 ** ((3 * n - m) / (2 * n)) * g.l1
    a2 = 2 ** ((n + m) / (2 * n)) * g.l2
    b1, b2 = n + m, 2 * n
    return b2 * np.pi / (2 * np.sqrt(a1 * a2) * (b2 - b1))


def reaching_time(g, s0=np.inf, eps=0.0) -> float:
    """Exact per-axis time for |S| to fall from s0 to eps under the ideal reaching law (with l0)."""
    r = g.m / g.n
    f = lambda s: 1.0 / (g.l0 * s + g.l1 * s ** (2 - r) + g.l2 * s ** r)  # noqa: E731
    return _integral(f, eps, s0)


def theoretical_bounds(observer_gains=None, controller_gains=None) -> dict[str, float]:
    """Every bound for the configured gains [s] (paper defaults when None)."""
    from usv_mj.controllers.ftfism import FTFISMGains
    from usv_mj.observers import FTDOGains
    og = observer_gains or FTDOGains.paper()
    cg = controller_gains or FTFISMGains.paper()
    return {
        "ftdo_eq20_printed": ftdo_bound_printed(og),
        "ftdo_correct": ftdo_bound_correct(og),
        "ftdo_exact_sup": ftdo_settling_time(og),
        "reaching_eq36": reaching_bound(cg),
        "reaching_exact_sup": reaching_time(cg),
    }


E0_SPLIT = 1000.0  # [m/s] the largest initial error of issue 3's range [0.1, 1000]


def eq20_numbers(g=None) -> dict[str, float]:
    """Theorem 1's numbers for FT-DO gains ``g`` (Table 2 when None): times [s], thresholds
    [m/s] (units of the observer error Phi~_e). docs/paper.md, "Theorem 1's time bound"."""
    from usv_mj.observers import FTDOGains
    g = g or FTDOGains.paper()
    b = theoretical_bounds(g)
    return {
        "eq20_printed": b["ftdo_eq20_printed"],
        "lemma3_per_axis": b["ftdo_correct"],
        "sup_without_alpha3": ftdo_sup_without_alpha3(g),
        "sup_with_alpha3": b["ftdo_exact_sup"],
        "e0_exceeds_eq20_without_alpha3": ftdo_exceedance_threshold(g, with_alpha3=False),
        "e0_exceeds_eq20_with_alpha3": ftdo_exceedance_threshold(g),
        "time_above_e0_split_with_alpha3": ftdo_settling_time(g, np.inf, E0_SPLIT),
    }


_EQ20_ROWS = {  # eq20_numbers key -> (quantity, unit)
    "eq20_printed": ("eq. 20 as printed (Theorem 1)", "s"),
    "lemma3_per_axis": ("Lemma 3 per axis, a3 dropped (a valid bound)", "s"),
    "sup_without_alpha3": ("sup over e0 of the time to e = 0, a3 dropped (eq. 23's system, closed form)", "s"),
    "sup_with_alpha3": ("sup over e0 of the time to e = 0, with a3 (eq. 21)", "s"),
    "e0_exceeds_eq20_without_alpha3": ("e0 above which eq. 20 is exceeded, a3 dropped", "m/s"),
    "e0_exceeds_eq20_with_alpha3": ("e0 above which eq. 20 is exceeded, with a3", "m/s"),
    "time_above_e0_split_with_alpha3": (f"time spent above e0 = {E0_SPLIT:g} m/s, with a3", "s"),
}


def _values(g, names):
    return tuple(float(getattr(g, k)) for k in names)


_FTDO_KEYS = ("lam", "alpha1", "alpha2", "alpha3", "beta1", "beta2", "gamma1", "gamma2", "gamma3")
_FTFISM_KEYS = ("l0", "l1", "l2", "m", "n")


def gains_label(g) -> str:
    """Whose gains ``g`` (FT-DO or FTFISM) are, with the values the bounds use: "Table 2",
    "project `ftdo` default" or "configured"."""
    from usv_mj.controllers.ftfism import FTFISMGains
    from usv_mj.observers import FTDOGains
    if hasattr(g, "alpha1"):
        v = _values(g, _FTDO_KEYS)
        who = ("Table 2" if v == _values(FTDOGains.paper(), _FTDO_KEYS) else
               "project `ftdo` default" if v == _values(FTDOGains.default(), _FTDO_KEYS) else "configured FT-DO")
        text = f"{who} (alpha = {v[1]:g}, {v[2]:g}, {v[3]:g}; beta = {v[4]:g}, {v[5]:g}"
        if any(v[6:]):  # the buildable ftdo: its error is second order (docs/paper.md)
            text += f"; gamma = {v[6]:g}, {v[7]:g}, {v[8]:g} ignored: eq. 21 is first order"
        return text + ")"
    v = _values(g, _FTFISM_KEYS)
    who = "Table 2" if v == _values(FTFISMGains.paper(), _FTFISM_KEYS) else "configured FTFISM"
    return f"{who} (l0 = {v[0]:g}, l1 = {v[1]:g}, l2 = {v[2]:g}; m/n = {v[3]:g}/{v[4]:g})"


def _fmt_value(v, unit) -> str:
    if not np.isfinite(v):
        return "none (the supremum is below eq. 20)"
    if v >= 1e4:
        return f"{v:.4g} {unit}"
    return f"{v:.{max(0, 3 - int(np.floor(np.log10(v))))}f} {unit}"


def bounds_rows(observer_gains=None, controller_gains=None) -> list[tuple[str, str, str]]:
    """(quantity, gains label, value with unit) for FT-DO gains and FTFISM gains; a None is left out."""
    rows = []
    if observer_gains is not None:
        label = gains_label(observer_gains)
        for key, v in eq20_numbers(observer_gains).items():
            rows.append((_EQ20_ROWS[key][0], label, _fmt_value(v, _EQ20_ROWS[key][1])))
    if controller_gains is not None:
        label = gains_label(controller_gains)
        rows += [("eq. 36 reaching bound (Lemma 2, l0 dropped)", label, _fmt_value(reaching_bound(controller_gains), "s")),
                 ("sup over S(0) of the reaching time, with l0", label, _fmt_value(reaching_time(controller_gains), "s"))]
    return rows


def bounds_report(observer_gains=None, controller_gains=None) -> str:
    """Markdown table of the fixed-time bounds: always Table 2's, then those of the given gains
    where they differ from Table 2's. Every row names the gains it uses (:func:`gains_label`)."""
    from usv_mj.controllers.ftfism import FTFISMGains
    from usv_mj.observers import FTDOGains
    rows = bounds_rows(FTDOGains.paper(), FTFISMGains.paper())
    seen = {r[:2] for r in rows}
    rows += [r for r in bounds_rows(observer_gains, controller_gains) if r[:2] not in seen]
    lines = ["| quantity | gains | value |", "|---|---|---|"] + [f"| {q} | {g} | {v} |" for q, g, v in rows]
    if any("ignored" in g for _, g, _ in rows):
        lines += ["", "Gains with gamma (the buildable `ftdo`): the FT-DO rows are eq. 21's first-order error "
                  "dynamics at those alpha, beta; the buildable observer's error is second order and is not "
                  "bounded by them (docs/paper.md)."]
    return "\n".join(lines)


# --- figures ---------------------------------------------------------------------------------
