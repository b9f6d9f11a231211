"""Plots a person would rather look at than read (matplotlib, imported lazily)."""

from __future__ import annotations

from typing import Any

import numpy as np


def _pyplot():
    """matplotlib's pyplot on the file-only Agg backend (imported lazily: it is an extra)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Any, path: str) -> None:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    _pyplot().close(fig)


def plot_trajectories(profile: Any, max_traj: Any, min_traj: Any, path: str) -> None:
    """Figs 39–41: velocity against x for both trajectories over the terrain, the envelope
    between them shaded, airborne stretches marked, and the two actuation histories."""
    plt = _pyplot()
    fig, (ax_v, ax_q) = plt.subplots(2, 1, figsize=(11, 7), sharex=True, gridspec_kw={"height_ratios": [3, 2]})
    x_all = np.linspace(min(max_traj.x[0], min_traj.x[0]), profile.goal_x, 600)
    ground = ax_v.twinx()
    ground.fill_between(x_all, profile.height(x_all), np.min(profile.height(x_all)) - 1.0, color="0.85", zorder=0)
    ground.set_ylabel("terrain height (m)", color="0.4")
    ax_v.set_zorder(ground.get_zorder() + 1)
    ax_v.patch.set_visible(False)
    if max_traj.x and min_traj.x:
        lo = np.interp(x_all, min_traj.x, min_traj.v)
        hi = np.interp(x_all, max_traj.x, max_traj.v)
        span = x_all <= min(max_traj.x[-1], min_traj.x[-1])
        ax_v.fill_between(x_all[span], lo[span], hi[span], color="tab:green", alpha=0.15, label="envelope")
    for traj, colour, name in ((max_traj, "tab:red", "maximum"), (min_traj, "tab:blue", "minimum")):
        ax_v.plot(traj.x, traj.v, color=colour, lw=2, label=f"{name} velocity")
        flying = np.array(traj.airborne, dtype=bool)
        if flying.any():
            xs = np.array(traj.x[1:])[flying]
            vs = np.array(traj.v[1:])[flying]
            ax_v.plot(xs, vs, "o", color=colour, ms=3, label=f"{name}: a wheel airborne")
        ax_q.step(traj.x[:-1], traj.torque, where="post", color=colour, label=f"{name} actuation")
        if not traj.ok and traj.failed_x is not None:
            ax_v.axvline(traj.failed_x, color=colour, ls=":", label=f"{name} stopped: {traj.failure}")
    ax_v.set_ylabel("body speed along x (m/s)")
    ax_v.legend(loc="upper left", fontsize=8)
    ax_v.grid(alpha=0.3)
    ax_q.set_ylabel("wheel torque (N m)")
    ax_q.set_xlabel("x (m)")
    ax_q.legend(loc="lower left", fontsize=8)
    ax_q.grid(alpha=0.3)
    _save(fig, path)


def plot_point_mass(profile: Any, result: Any, path: str, overlays: dict | None = None) -> None:
    """Fig 44: the limit curves, the MVC and the time-optimal profile, over the terrain; with
    ``overlays`` ({label: trajectory}) the nine-DOF maximum trajectories beside it (Fig 45)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(11, 5))
    ground = ax.twinx()
    ground.fill_between(result.x, profile.height(result.x), np.min(profile.height(result.x)) - 1.0, color="0.85")
    ground.set_ylabel("terrain height (m)", color="0.4")
    ax.set_zorder(ground.get_zorder() + 1)
    ax.patch.set_visible(False)
    for name, curve in result.limits.items():
        ax.plot(result.x, curve, lw=1, ls="--", label=f"{name} limit")
    ax.plot(result.x, result.mvc, color="k", lw=1.5, label="maximum velocity curve")
    ax.plot(result.x, result.v, color="tab:red", lw=2.5, label=f"point-mass time-optimal ({result.t[-1]:.1f} s)")
    for (label, traj), colour in zip((overlays or {}).items(), ("tab:blue", "tab:purple")):
        ax.plot(traj.x, traj.v, color=colour, lw=2, label=label)
    top = max(float(result.v.max()) * 1.6, 5.0)
    ax.set_ylim(0, top)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("speed (m/s)")
    ax.legend(loc="upper left", fontsize=8)
    ax.grid(alpha=0.3)
    _save(fig, path)


def plot_island_scan(terrain: str, scan: dict, path: str) -> None:
    """Success or failure of the traverse against take-off speed, islands shaded."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(10, 3.2))
    speeds = np.array(scan["speed"])
    ok = np.array(scan["ok"])
    for band in scan["islands"]:
        ax.axvspan(band["from"] - 0.25, band["to"] + 0.25, color="tab:red", alpha=0.15)
    ax.scatter(speeds[ok], np.ones(ok.sum()), marker="o", color="tab:green", s=60, label="reaches the goal")
    ax.scatter(speeds[~ok], np.zeros((~ok).sum()), marker="x", color="tab:red", s=60, label="fails")
    for v, failure, good in zip(speeds, scan["failure"], ok):
        if not good:
            ax.annotate(
                failure, (v, 0.0), textcoords="offset points", xytext=(0, -14), ha="center", fontsize=6, rotation=90
            )
    ax.set_yticks([0, 1], ["fail", "success"])
    ax.set_ylim(-0.8, 1.4)
    ax.set_xlabel("take-off speed held (m/s)")
    ax.set_title(f"{terrain}: islands of inadmissibility (shaded) between successful speeds")
    ax.legend(loc="upper left", fontsize=8)
    ax.grid(alpha=0.3)
    _save(fig, path)


def plot_suspension_states(terrain: str, runs: list, path: str) -> None:
    """Fig 28: maximum trajectories from one body state and several suspension states."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(10, 4))
    for offset, traj in runs:
        ax.plot(traj.x, traj.v, lw=1.5, label=f"wheels {offset * 100:+.1f} cm, {offset * 30:+.2f} m/s")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("body speed along x (m/s)")
    ax.set_title(f"{terrain}: maximum velocity trajectories, same body state, different suspension states")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    _save(fig, path)
