"""The paper's figure layouts (Li et al. 2023, Figs. 3-15) drawn from logged arrays.

``results``: run name -> dict with ``t`` (T,), ``eta``, ``nu``, ``eta_d``, ``eta_d_dot``, ``tau``,
``delta``, ``delta_hat`` (T, n, 3). For every vessel j: the x-y track against the reference
(Figs. 7, 10, 13), position and velocity per axis against the reference (Figs. 8-9, 11-12, 14-15;
velocity in the world frame, eta' = R nu), the observer estimate against the true lumped
disturbance (Figs. 3, 5) and the norms of the tracking and estimation errors (Figs. 4, 6); for a
fleet, every track on one plot (Fig. 13).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from usv_mj.hydrodynamics import rotation

__all__ = ["paper_figures"]

_AXES = ("x [m]", "y [m]", "psi [rad]")
_VEL = ("x' [m/s]", "y' [m/s]", "psi' [rad/s]")
_DIST = ("Delta_x [m/s^2]", "Delta_y [m/s^2]", "Delta_psi [rad/s^2]")


def paper_figures(results: dict, out_dir) -> list[Path]:
    """PNG figures of ``results`` (see the module doc) into ``out_dir``; returns the paths written."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    runs = {name: {k: np.asarray(v) for k, v in r.items()} for name, r in results.items()}
    paths: list[Path] = []

    def save(fig, name):
        path = out / f"{name}.png"
        fig.tight_layout()
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)

    for j in range(max(r["eta"].shape[1] for r in runs.values())):
        for draw in (_track, _tracking("position", _AXES), _tracking("velocity", _VEL), _observer, _errors):
            draw(plt, runs, j, save)
    if max(r["eta"].shape[1] for r in runs.values()) > 1:
        for name, r in runs.items():
            _fleet(plt, name, r, save, f"fleet_track_{name}" if len(runs) > 1 else "fleet_track")
    return paths


def _track(plt, runs, j, save):
    fig, ax = plt.subplots(figsize=(6, 5))
    first = next(iter(runs.values()))
    ax.plot(first["eta_d"][:, j, 0], first["eta_d"][:, j, 1], "k--", label="reference")
    for name, r in runs.items():
        ax.plot(r["eta"][:, j, 0], r["eta"][:, j, 1], label=name)
    ax.set(xlabel="x [m]", ylabel="y [m]", title=f"usv{j}: trajectory", aspect="equal")
    ax.legend()
    save(fig, f"usv{j}_track")


def _tracking(kind, labels):
    def draw(plt, runs, j, save):
        first = next(iter(runs.values()))
        fig, axes = plt.subplots(3, 1, figsize=(7, 7), sharex=True)
        for i, a in enumerate(axes):
            a.plot(first["t"], first["eta_d" if kind == "position" else "eta_d_dot"][:, j, i], "k--", label="reference")
            for name, r in runs.items():
                a.plot(r["t"], _signal(kind, r, j)[:, i], label=name)
            a.set_ylabel(labels[i])
        axes[0].legend()
        axes[-1].set_xlabel("t [s]")
        axes[0].set_title(f"usv{j}: {kind} tracking")
        save(fig, f"usv{j}_{kind}")
    return draw


def _signal(kind, r, j) -> np.ndarray:
    """eta (position) or eta' = R(psi) nu (velocity, world frame) of vessel j, (T, 3)."""
    if kind == "position":
        return r["eta"][:, j]
    return np.einsum("tij,tj->ti", rotation(r["eta"][:, j, 2]), r["nu"][:, j])


def _observer(plt, runs, j, save):
    first = next(iter(runs.values()))
    fig, axes = plt.subplots(3, 1, figsize=(7, 7), sharex=True)
    for i, a in enumerate(axes):
        a.plot(first["t"], first["delta"][:, j, i], "k", label="Delta (true)")
        for name, r in runs.items():
            a.plot(r["t"], r["delta_hat"][:, j, i], label=f"{name}: Delta_hat")
        a.set_ylabel(_DIST[i])
    axes[0].legend()
    axes[-1].set_xlabel("t [s]")
    axes[0].set_title(f"usv{j}: observer estimate")
    save(fig, f"usv{j}_observer")


def _errors(plt, runs, j, save):
    fig, axes = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    for name, r in runs.items():
        axes[0].semilogy(r["t"], np.linalg.norm(r["eta"][:, j] - r["eta_d"][:, j], axis=-1) + 1e-12, label=name)
        axes[1].semilogy(r["t"], np.linalg.norm(r["delta"][:, j] - r["delta_hat"][:, j], axis=-1) + 1e-12, label=name)
    axes[0].set_ylabel("|eta - eta_d|")
    axes[1].set_ylabel("|Delta - Delta_hat|")
    axes[1].set_xlabel("t [s]")
    axes[0].legend()
    axes[0].set_title(f"usv{j}: error norms")
    save(fig, f"usv{j}_errors")


def _fleet(plt, name, r, save, filename):
    """The fleet on one plot (the paper's Fig. 13), hull positions marked every 10 s."""
    fig, ax = plt.subplots(figsize=(7, 6))
    marks = np.searchsorted(r["t"], np.arange(0.0, r["t"][-1] + 1e-9, 10.0))
    n = r["eta"].shape[1]
    for j in range(n):
        line, = ax.plot(r["eta"][:, j, 0], r["eta"][:, j, 1], label=f"usv{j}")
        ax.plot(r["eta_d"][:, j, 0], r["eta_d"][:, j, 1], "--", color=line.get_color(), lw=0.8)
        ax.plot(r["eta"][marks, j, 0], r["eta"][marks, j, 1], "o", color=line.get_color(), ms=3)
    if n <= 10:
        ring = list(range(n)) + [0]
        ax.plot(r["eta"][marks][:, ring, 0].T, r["eta"][marks][:, ring, 1].T, "k-", lw=0.4)
        ax.legend()
    ax.set(xlabel="x [m]", ylabel="y [m]", title=f"{name}: fleet (dashed: references; dots: every 10 s)", aspect="equal")
    save(fig, filename)
