"""The paper's figure layouts (Li et al. 2023, Figs. 3-15) drawn from logged arrays.

``results``: run name (e.g. ``ftfism+ftdo``: controller and observer) -> dict with ``t`` (T,),
``eta``, ``nu``, ``eta_d``, ``eta_d_dot``, ``tau``, ``delta``, ``delta_hat`` (T, n, 3). For every
vessel j: the x-y track against the reference (Figs. 7, 10, 13), position and velocity per axis
against the reference (Figs. 8-9, 11-12; velocity in the world frame, eta' = R nu), the observer
estimate against the true lumped disturbance (Figs. 3, 5) and the norms of the tracking and
estimation errors (Figs. 4, 6). For a fleet: every track on one plot (Fig. 13), every vessel's
position against its slot (Fig. 14: the leader and both followers) and every vessel's velocity
(Fig. 15: the three USVs' velocities).

Every legend sits outside the axes (right of them), every axis has its unit, every legend entry
names the vessel and the run (controller+observer), and track plots take the aspect of the track
(equal scales, the figure sized to the data so a long straight track is not a thin line).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from usv_mj.hydrodynamics import rotation

__all__ = ["paper_figures"]

_AXES = ("x [m]", "y [m]", "psi [rad]")
_VEL = ("x' [m/s]", "y' [m/s]", "psi' [rad/s]")
_DIST = ("Delta_x [m/s^2]", "Delta_y [m/s^2]", "Delta_psi [rad/s^2]")
_LEGEND = dict(loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0, fontsize="small")


def paper_figures(results: dict, out_dir, names=None) -> list[Path]:
    """PNG figures of ``results`` (see the module doc) into ``out_dir``; ``names`` the vessels'
    names (default usv0, usv1, ...); returns the paths written."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    runs = {name: {k: np.asarray(v) for k, v in r.items()} for name, r in results.items()}
    n = max(r["eta"].shape[1] for r in runs.values())
    names = list(names) if names is not None else [f"usv{j}" for j in range(n)]
    paths: list[Path] = []

    def save(fig, name):
        path = out / f"{name}.png"
        fig.savefig(path, dpi=110, bbox_inches="tight")
        plt.close(fig)
        paths.append(path)

    # More than 10 lines on one axes: 20 colours, so no two runs share one.
    colours = plt.get_cmap("tab20" if max(len(runs), n) > 10 else "tab10").colors
    with plt.rc_context({"axes.prop_cycle": matplotlib.cycler(color=colours)}):
        for j in range(n):
            for draw in (_track, _tracking("position", _AXES), _tracking("velocity", _VEL), _observer, _errors):
                draw(plt, runs, j, names[j], save)
        if n > 1:
            for name, r in runs.items():
                suffix = f"_{name}" if len(runs) > 1 else ""
                _fleet(plt, name, r, names, save, f"fleet_track{suffix}")
                _fleet_axes(plt, name, r, names, "position", save, f"fleet_position{suffix}")
                _fleet_axes(plt, name, r, names, "velocity", save, f"fleet_velocity{suffix}")
    return paths


def _track_figure(plt, xy: np.ndarray):
    """A figure whose axes box has the aspect of the data ``xy`` (..., 2), within 1:4 .. 4:1."""
    span = np.ptp(xy.reshape(-1, 2), axis=0) + 1e-9
    ratio = float(np.clip(span[0] / span[1], 0.25, 4.0))
    width = 7.0 if ratio >= 1 else max(3.0, 7.0 * ratio)
    fig, ax = plt.subplots(figsize=(width + 2.5, max(2.5, width / ratio)))  # +2.5 in: the legend
    ax.set_aspect("equal", adjustable="datalim")
    return fig, ax


def _track(plt, runs, j, vessel, save):
    first = next(iter(runs.values()))
    fig, ax = _track_figure(plt, np.concatenate([r["eta"][:, j, :2] for r in runs.values()]))
    ax.plot(first["eta_d"][:, j, 0], first["eta_d"][:, j, 1], "k--", label=f"{vessel}: reference")
    for name, r in runs.items():
        ax.plot(r["eta"][:, j, 0], r["eta"][:, j, 1], label=f"{vessel}: {name}")
    ax.set(xlabel="x [m]", ylabel="y [m]", title=f"{vessel}: trajectory")
    ax.legend(**_LEGEND)
    save(fig, f"usv{j}_track")


def _tracking(kind, labels):
    def draw(plt, runs, j, vessel, save):
        first = next(iter(runs.values()))
        fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
        for i, a in enumerate(axes):
            a.plot(first["t"], first["eta_d" if kind == "position" else "eta_d_dot"][:, j, i], "k--",
                   label=f"{vessel}: reference")
            for name, r in runs.items():
                a.plot(r["t"], _signal(kind, r, j)[:, i], label=f"{vessel}: {name}")
            a.set_ylabel(labels[i])
        axes[0].legend(**_LEGEND)
        axes[-1].set_xlabel("t [s]")
        axes[0].set_title(f"{vessel}: {kind} tracking")
        save(fig, f"usv{j}_{kind}")
    return draw


def _signal(kind, r, j) -> np.ndarray:
    """eta (position) or eta' = R(psi) nu (velocity, world frame) of vessel j, (T, 3)."""
    if kind == "position":
        return r["eta"][:, j]
    return np.einsum("tij,tj->ti", rotation(r["eta"][:, j, 2]), r["nu"][:, j])


def _observer(plt, runs, j, vessel, save):
    first = next(iter(runs.values()))
    fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    for i, a in enumerate(axes):
        a.plot(first["t"], first["delta"][:, j, i], "k", label=f"{vessel}: Delta (true)")
        for name, r in runs.items():
            a.plot(r["t"], r["delta_hat"][:, j, i], label=f"{vessel}: Delta_hat, {name}")
        a.set_ylabel(_DIST[i])
    axes[0].legend(**_LEGEND)
    axes[-1].set_xlabel("t [s]")
    axes[0].set_title(f"{vessel}: observer estimate")
    save(fig, f"usv{j}_observer")


def _errors(plt, runs, j, vessel, save):
    fig, axes = plt.subplots(2, 1, figsize=(9, 5), sharex=True)
    for name, r in runs.items():
        pos = np.linalg.norm(r["eta"][:, j, :2] - r["eta_d"][:, j, :2], axis=-1)
        axes[0].semilogy(r["t"], pos + 1e-12, label=f"{vessel}: {name}")
        axes[1].semilogy(r["t"], np.linalg.norm(r["delta"][:, j] - r["delta_hat"][:, j], axis=-1) + 1e-12,
                         label=f"{vessel}: {name}")
    axes[0].set_ylabel("|p - p_d| [m]")
    axes[1].set_ylabel("|Delta - Delta_hat|\n[m/s^2, rad/s^2]")
    axes[1].set_xlabel("t [s]")
    axes[0].legend(**_LEGEND)
    axes[0].set_title(f"{vessel}: error norms")
    save(fig, f"usv{j}_errors")


def _fleet(plt, name, r, names, save, filename):
    """The fleet on one plot (the paper's Fig. 13), hull positions marked every 10 s."""
    fig, ax = _track_figure(plt, r["eta"][:, :, :2])
    marks = np.minimum(np.searchsorted(r["t"], np.arange(0.0, r["t"][-1] + 1e-9, 10.0)), len(r["t"]) - 1)
    n = r["eta"].shape[1]
    for j in range(n):
        line, = ax.plot(r["eta"][:, j, 0], r["eta"][:, j, 1], label=f"{names[j]}: {name}")
        ax.plot(r["eta_d"][:, j, 0], r["eta_d"][:, j, 1], "--", color=line.get_color(), lw=0.8,
                label=f"{names[j]}: reference")
        ax.plot(r["eta"][marks, j, 0], r["eta"][marks, j, 1], "o", color=line.get_color(), ms=3)
    if n <= 10:
        ring = list(range(n)) + [0]
        ax.plot(r["eta"][marks][:, ring, 0].T, r["eta"][marks][:, ring, 1].T, "k-", lw=0.4)
        ax.legend(**_LEGEND)
    ax.set(xlabel="x [m]", ylabel="y [m]", title=f"{name}: fleet (dots and lines: every 10 s)")
    save(fig, filename)


def _fleet_axes(plt, name, r, names, kind, save, filename):
    """Every vessel's position (Fig. 14) or world-frame velocity (Fig. 15) against its
    reference (the leader's trajectory, the followers' slots), per axis."""
    n = r["eta"].shape[1]
    labels = _AXES if kind == "position" else _VEL
    fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    for j in range(min(n, 10)):
        ref = r["eta_d" if kind == "position" else "eta_d_dot"][:, j]
        sig = _signal(kind, r, j)
        for i, a in enumerate(axes):
            line, = a.plot(r["t"], sig[:, i], label=f"{names[j]}: {name}")
            a.plot(r["t"], ref[:, i], "--", color=line.get_color(), lw=0.8, label=f"{names[j]}: reference")
    for a, label in zip(axes, labels):
        a.set_ylabel(label)
    axes[0].legend(**_LEGEND)
    axes[-1].set_xlabel("t [s]")
    fig_no = "Fig. 14" if kind == "position" else "Fig. 15"
    axes[0].set_title(f"{name}: every vessel's {kind} ({fig_no})")
    save(fig, filename)
