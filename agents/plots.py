"""Plots a person would rather look at than read (matplotlib, imported lazily)."""

from __future__ import annotations

import os
from typing import Any

import numpy as np

PLOT_FORMATS = ("png", "pdf", "svg")
"""The file types a plot may be written as (by its name's extension): the ones matplotlib writes
with no extra software (``pgf`` needs LaTeX, ``avif`` a Pillow plugin)."""


def plot_path(path: str | os.PathLike) -> str:
    """The file that a plot written to ``path`` lands in: as matplotlib does, a name without an
    extension gets ``.png`` (``plots/run`` -> ``plots/run.png``)."""
    path = os.fspath(path)
    if os.path.splitext(path)[1][1:]:
        return path
    return path.rstrip(".") + ".png"


def _pyplot():
    """matplotlib's pyplot on the file-only Agg backend (imported lazily: it is an extra)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Any, path: str) -> str:
    """Write ``fig`` to :func:`plot_path` of ``path`` and close it; returns the path written."""
    written = plot_path(path)
    fig.tight_layout()
    fig.savefig(written, dpi=110)
    _pyplot().close(fig)
    return written


def _ground_behind(ax: Any, profile: Any, xs: np.ndarray, colour: str = "0.85") -> Any:
    """The terrain profile shaded behind ``ax`` on its own y axis (returned)."""
    ground = ax.twinx()
    heights = profile.height(xs)
    ground.fill_between(xs, heights, np.min(heights) - 1.0, color=colour, zorder=0)
    ax.set_zorder(ground.get_zorder() + 1)
    ax.patch.set_visible(False)
    return ground


def _envelope(ax: Any, xs: np.ndarray, min_traj: Any, max_traj: Any, label: str) -> None:
    """Shade between the minimum and maximum velocity trajectories where both reach."""
    span = xs <= min(max_traj.x[-1], min_traj.x[-1])
    lo = np.interp(xs[span], min_traj.x, min_traj.v)
    hi = np.interp(xs[span], max_traj.x, max_traj.v)
    ax.fill_between(xs[span], lo, hi, color="tab:green", alpha=0.15, label=label)


def plot_trajectories(profile: Any, max_traj: Any, min_traj: Any, path: str) -> str:
    """Figs 39–41: velocity against x for both trajectories over the terrain, the envelope
    between them shaded, airborne stretches marked, and the two actuation histories."""
    plt = _pyplot()
    fig, (ax_v, ax_q) = plt.subplots(2, 1, figsize=(11, 7), sharex=True, gridspec_kw={"height_ratios": [3, 2]})
    x_all = np.linspace(min(max_traj.x[0], min_traj.x[0]), profile.goal_x, 600)
    _ground_behind(ax_v, profile, x_all).set_ylabel("terrain height (m)", color="0.4")
    if max_traj.x and min_traj.x:
        _envelope(ax_v, x_all, min_traj, max_traj, "envelope")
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
    return _save(fig, path)


def plot_point_mass(profile: Any, result: Any, path: str, overlays: dict | None = None) -> str:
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
    return _save(fig, path)


def plot_island_scan(terrain: str, scan: dict, path: str) -> str:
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
    return _save(fig, path)


def plot_suspension_states(terrain: str, runs: list, path: str) -> str:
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
    return _save(fig, path)


BAR_METRICS = {
    "SRRReconfig-v0": (
        ("mean_stability_deg", "mean stability (deg)"),
        ("episode_min_stability_deg", "an episode's minimum stability (deg)"),
    ),
    "HighSpeedTraverse-v0": (("success", "success rate"), ("time_s", "time to goal, successes (s)")),
}


def plot_evaluation(report: dict, plot_dir: str, envelope: bool = True) -> list[str]:
    """``rtg evaluate``'s plots: a bar chart of the key metrics with their 95 % intervals, and
    per-step traces (stability against distance for the SRR; speed against x over the DFS
    envelope for the traverse). Returns the paths written."""
    from pathlib import Path

    out = Path(plot_dir)
    out.mkdir(parents=True, exist_ok=True)
    env_id = report["env"]
    stem = env_id.split("-")[0].lower()
    paths = [str(out / f"{stem}_bars.png")]
    _plot_bars(report, BAR_METRICS.get(env_id, ()), paths[0])
    if report.get("traces"):
        paths.append(str(out / f"{stem}_traces.png"))
        if env_id == "SRRReconfig-v0":
            _plot_stability_traces(report, paths[1])
        else:
            _plot_speed_traces(report, paths[1], envelope)
    return paths


def _plot_bars(report: dict, metrics: tuple, path: str) -> str:
    plt = _pyplot()
    names = list(report["policies"])
    fig, axes = plt.subplots(1, len(metrics), figsize=(5 * len(metrics), 4), squeeze=False)
    for ax, (key, label) in zip(axes[0], metrics):
        means, lows, highs = [], [], []
        for name in names:
            st = report["policies"][name]["stats"].get(key, {"n": 0})
            ok = st["n"] > 0
            means.append(st["mean"] if ok else 0.0)
            lows.append(st["mean"] - st["ci95_low"] if ok else 0.0)
            highs.append(st["ci95_high"] - st["mean"] if ok else 0.0)
        colours = ["tab:orange" if n.startswith("ppo") else "tab:blue" for n in names]
        ax.bar(names, means, yerr=[lows, highs], capsize=5, color=colours, alpha=0.85)
        for i, name in enumerate(names):
            st = report["policies"][name]["stats"].get(key, {"n": 0})
            if st["n"]:
                ax.plot(i, st["iqm"], "D", color="white", mec="black", ms=7)
        ax.set_title(f"{label}\nbar: mean, whiskers: 95% bootstrap CI, diamond: IQM", fontsize=9)
        ax.tick_params(axis="x", rotation=20)
        ax.grid(axis="y", alpha=0.3)
    fig.suptitle(f"{report['env']}: {report['episodes']} held-out episodes from seed {report['seed']}", fontsize=10)
    return _save(fig, path)


def _plot_stability_traces(report: dict, path: str) -> str:
    plt = _pyplot()
    episodes = max(len(v) for v in report["traces"].values())
    fig, axes = plt.subplots(episodes, 1, figsize=(10, 2.6 * episodes), sharex=True, squeeze=False)
    colours = {"fixed": "tab:gray", "cg": "tab:blue"}
    for k, ax in enumerate(axes[:, 0]):
        for name, runs in report["traces"].items():
            if k >= len(runs):
                continue
            s = runs[k]["min_stability_deg"]
            dist = 0.1 * np.arange(1, len(s) + 1)  # the env drives 10 cm a step
            ax.plot(dist, s, lw=1.6, color=colours.get(name, "tab:orange"), label=name)
        ax.axhline(0.0, color="tab:red", lw=1, ls=":")
        ax.set_ylabel("min stability (deg)")
        ax.set_title(f"episode seed {report['seed'] + k}", fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="lower right")
    axes[-1, 0].set_xlabel("distance driven (m)")
    return _save(fig, path)


def _plot_speed_traces(report: dict, path: str, envelope: bool) -> str:
    import gymnasium as gym
    from rough_terrain_gym.planners.dfs import DepthFirstPlanner

    from rough_terrain_gym import envs  # noqa: F401

    plt = _pyplot()
    episodes = max(len(v) for v in report["traces"].values())
    fig, axes = plt.subplots(episodes, 1, figsize=(10, 3.2 * episodes), sharex=False, squeeze=False)
    env = gym.make(report["env"], **report["env_kwargs"])
    colours = {"full_throttle": "tab:gray", "speed_hold": "tab:olive", "dfs": "tab:red", "point_mass": "tab:purple"}
    for k, ax in enumerate(axes[:, 0]):
        env.reset(seed=report["seed"] + k)
        base = env.unwrapped
        if envelope:
            # From the episode's own start and at the env's control interval, so that the upper
            # edge is the trajectory the dfs policy replays; the lower edge's crawl is planned
            # on a coarser grid (it is hundreds of physics steps a segment).
            start = base.sim.get_state()
            common = {"dt": base.dt, "initial_state": start, "control_steps": base.substeps}
            hi = DepthFirstPlanner(base.params, base.profile, 600, 80, **common).plan("max")
            lo = DepthFirstPlanner(base.params, base.profile, 300, 40, **common).plan("min")
            _envelope(ax, np.linspace(0.0, base.profile.goal_x, 400), lo, hi, "DFS envelope (min to max)")
        for name, runs in report["traces"].items():
            if k < len(runs):
                run = runs[k]
                end = "goal" if run["success"] else run["failure"]
                ax.plot(run["x"], run["vx"], lw=1.5, color=colours.get(name, "tab:orange"), label=f"{name} ({end})")
        _ground_behind(ax, base.profile, np.linspace(0.0, base.profile.goal_x, 600), "0.88").set_yticks([])
        ax.set_ylabel("speed along x (m/s)")
        ax.set_title(f"{base.profile.name} (episode seed {report['seed'] + k})", fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper left", ncol=2)
    axes[-1, 0].set_xlabel("x (m)")
    env.close()
    return _save(fig, path)


def plot_robustness(robustness: dict, path: str) -> str:
    """Success rate with its 95 % interval, PPO beside the open-loop DFS replay, per perturbation."""
    plt = _pyplot()
    cases = list(robustness)
    names = list(robustness[cases[0]])
    width = 0.8 / len(names)
    fig, ax = plt.subplots(figsize=(10, 4))
    colours = {"ppo": "tab:orange", "dfs_open_loop": "tab:red"}
    for j, name in enumerate(names):
        xs = np.arange(len(cases)) + (j - (len(names) - 1) / 2) * width
        rates = np.array([robustness[c][name]["success_rate"] for c in cases])
        lows = rates - np.array([robustness[c][name]["success_ci95"][0] for c in cases])
        highs = np.array([robustness[c][name]["success_ci95"][1] for c in cases]) - rates
        ax.bar(xs, rates, width, yerr=[lows, highs], capsize=4, label=name, color=colours.get(name), alpha=0.85)
    ax.set_xticks(np.arange(len(cases)), cases, fontsize=8)
    ax.set_ylabel("success rate")
    ax.set_ylim(0, 1.05)
    ax.set_title("HighSpeedTraverse-v0, held-out rough profiles: closed-loop PPO against the open-loop DFS plan")
    ax.legend(fontsize=8)
    ax.grid(axis="y", alpha=0.3)
    return _save(fig, path)
