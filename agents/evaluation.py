"""Multi-episode evaluation of any policy with stable-baselines3's ``predict`` on held-out terrain."""

from __future__ import annotations

import dataclasses
import math
import os
import re
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from rough_terrain_gym import envs  # registers the ids

PolicyFactory = Callable[[gym.Env], Any]


def _replanning(plan: Callable[[gym.Env], Any]) -> PolicyFactory:
    from rough_terrain_gym.planners.traverse_policies import ReplanEachEpisode

    return lambda env: ReplanEachEpisode(lambda episode_env, seed: plan(episode_env))


def _policy_factories() -> dict[str, PolicyFactory]:
    from rough_terrain_gym.planners.oracle import plan_oracle
    from rough_terrain_gym.planners.policies import CGReconfigPolicy, FixedConfigurationPolicy
    from rough_terrain_gym.planners.traverse_policies import (
        DFSReplayPolicy,
        FullThrottlePolicy,
        SpeedHoldPolicy,
        SpeedTrackPolicy,
        ZeroTorquePolicy,
    )

    return {
        "fixed": FixedConfigurationPolicy.from_env,
        "cg": CGReconfigPolicy.from_env,
        "zero": ZeroTorquePolicy.from_env,
        "full_throttle": FullThrottlePolicy.from_env,
        "speed_hold": SpeedHoldPolicy.from_env,
        # The planners plan for each episode's own terrain and start state.
        "dfs": _replanning(DFSReplayPolicy.plan_for),
        # The same with both refinements of the thesis's rules on (planners.dfs: full torque in
        # flight, graded rescues).
        "dfs_refined": _replanning(lambda env: DFSReplayPolicy.plan_for(env, flight_torque="level", rescue="graded")),
        "point_mass": _replanning(SpeedTrackPolicy.point_mass_for),
        # The exact model's receding-horizon search, per episode: slow (seconds an episode).
        "oracle": _replanning(plan_oracle),
    }


POLICIES_BY_ENV = {
    "SRRReconfig-v0": ("fixed", "cg", "ppo"),
    "HighSpeedTraverse-v0": ("zero", "full_throttle", "speed_hold", "dfs", "dfs_refined", "point_mass", "ppo"),
}
"""The policies that each environment offers: its references and ``ppo`` (the shipped model;
``ppo:PATH`` loads a model bundle or run folder of ``rtg train``)."""
OPT_IN_POLICIES = {"SRRReconfig-v0": ("oracle",), "HighSpeedTraverse-v0": ("oracle",)}
"""Policies that are named, never run by default: the oracle searches for seconds an episode."""


VIDEO_INSTALL_HINT = "pip install 'rough-terrain-gym[video]'"
"""How to get what :func:`check_video_support` finds missing."""


def check_video_support(what: str = "video_dir") -> None:
    """Raise ImportError, in one line that names what to install, unless videos can be made:
    the envs draw their ``rgb_array`` frames with pygame, and gymnasium's ``RecordVideo`` writes
    them with moviepy (it checks for moviepy only once it is built, after episodes have run)."""
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")  # pygame prints a greeting on stdout otherwise
    try:
        import moviepy  # noqa: F401
    except ImportError:
        raise ImportError(
            f"{what} needs moviepy (gymnasium's RecordVideo writes the videos with it): {VIDEO_INSTALL_HINT}"
        ) from None
    try:
        import pygame  # noqa: F401
    except ImportError:
        raise ImportError(
            f"{what} needs pygame (the envs draw their frames with it): pip install 'rough-terrain-gym[render]'"
        ) from None


def video_folder_names(policies: list[str]) -> dict[str, str]:
    """Per policy the name of its video folder: the name itself, or for ``ppo:PATH`` the name with
    every run of characters outside ``[A-Za-z0-9._-]`` made one ``_`` (``ppo_runs_RUN``);
    ``-2``, ``-3``, ... make names that would coincide distinct."""
    names: dict[str, str] = {}
    for name in policies:
        base = re.sub(r"[^A-Za-z0-9._-]+", "_", name).strip("._") or "policy"
        folder, n = base, 1
        while folder in names.values():
            n += 1
            folder = f"{base}-{n}"
        names[name] = folder
    return names


def _recording(env: gym.Env, folder: str, episodes: int) -> gym.Env:
    """``env`` in gymnasium's RecordVideo: its first ``episodes`` episodes, one mp4 each, as
    ``folder/NAME-episode-K.mp4`` (NAME the folder's own name)."""
    from gymnasium.wrappers import RecordVideo

    with warnings.catch_warnings():  # a second run into the same folder replaces its videos
        warnings.filterwarnings("ignore", message=".*Overwriting existing videos")
        return RecordVideo(
            env,
            folder,
            episode_trigger=lambda k: k < episodes,
            name_prefix=os.path.basename(folder),
            disable_logger=True,
        )


def learned_prefix(name: str) -> str | None:
    """``ALGO`` of a policy named ``ALGO:PATH`` (a trained bundle of that algorithm), else None."""
    from rough_terrain_gym.agents.algorithms import ALGOS

    prefix, colon, _ = name.partition(":")
    return prefix if colon and prefix in ALGOS else None


def check_policy_name(name: str, env_id: str | None) -> None:
    """Raise ValueError unless ``name`` is a policy of ``env_id`` (or ``ppo:PATH``, ``sac:PATH``,
    ``td3:PATH``: a bundle that ``rtg train`` wrote for that algorithm)."""
    allowed = (*POLICIES_BY_ENV.get(env_id, ()), *OPT_IN_POLICIES.get(env_id, ()))
    prefix = learned_prefix(name)
    if prefix is None and name not in allowed:
        raise ValueError(f"unknown policy {name!r} for {env_id}; choose from {list(allowed)} or ppo:PATH (sac:, td3:)")
    if prefix is not None and not name[len(prefix) + 1 :]:
        raise ValueError(f"{prefix}: needs a path, e.g. {prefix}:runs/RUN/model.zip")


def sensing_kwargs(env_id: str, policy: Any) -> dict[str, Any]:
    """The env kwargs a trained ``policy`` observes through (:data:`envs.SENSING_KWARGS`, from
    its sidecar), to make its evaluation env with; {} for a reference or a policy trained on the
    defaults. ``policy`` is a name (``ppo``, ``ALGO:PATH``) or a loaded agent."""
    from rough_terrain_gym.agents import artifacts

    keys = envs.SENSING_KWARGS.get(envs.registered_id(env_id), ())
    sidecar = getattr(policy, "sidecar", None)
    if isinstance(policy, str) and keys:
        prefix = learned_prefix(policy)
        if policy == "ppo":
            from rough_terrain_gym.agents.shipped import SHIPPED

            entry = SHIPPED.get(envs.registered_id(env_id))
            path = entry.model_path if entry is not None else None
        else:
            path = Path(policy[len(prefix) + 1 :]) if prefix is not None else None
        if path is not None:
            path = path / "model.zip" if path.is_dir() else path
            json_path = artifacts.bundle_paths(artifacts.stem_of(path))[2]
            sidecar = artifacts.read_sidecar(json_path) if json_path.is_file() else None
    if not isinstance(sidecar, dict) or not isinstance(sidecar.get("env_kwargs"), dict):
        return {}  # nothing to carry; loading the policy refuses a broken bundle in its own words
    return {key: sidecar["env_kwargs"][key] for key in keys if key in sidecar["env_kwargs"]}


def make_policy(name: str, env: gym.Env) -> Any:
    """A policy by name for ``env``: one of :data:`POLICIES_BY_ENV` for its id, or ``ALGO:PATH``
    (the bundle must be of that algorithm)."""
    env_id = env.spec.id if env.spec is not None else None
    check_policy_name(name, env_id)
    if name == "ppo":
        from rough_terrain_gym.agents.shipped import load_shipped

        return load_shipped(env_id, env)
    prefix = learned_prefix(name)
    if prefix is not None:
        from rough_terrain_gym.agents.training import load_agent

        return load_agent(name[len(prefix) + 1 :], env, algo=prefix)
    return _policy_factories()[name](env)


@dataclasses.dataclass
class EpisodeResult:
    """One episode: its return, length, failure, success, duration (s), and per step the
    minimum stability angle (deg, SRR), the joints' motion (deg, SRR: the mean over the five
    joints of each one's change in the step), the body's x (m) and forward speed (m/s, traverse)."""

    episode_return: float
    length: int
    failure: str | None
    min_stability_deg: list[float]
    success: bool = False
    duration_s: float = 0.0
    x: list[float] = dataclasses.field(default_factory=list)
    vx: list[float] = dataclasses.field(default_factory=list)
    joint_change_deg: list[float] = dataclasses.field(default_factory=list)


def run_episode(env: gym.Env, policy: Any, seed: int, *, options: dict[str, Any] | None = None) -> EpisodeResult:
    """Roll out one deterministic episode from ``reset(seed=seed, options=options)``; a policy
    with an ``on_reset(env, seed)`` method (the planners) is told of the new episode first.

    :param options: the reset's options, e.g. ``{"terrain": ...}`` (an evaluation suite's episode).
    """
    obs, info = env.reset(seed=seed, options=options)
    if hasattr(policy, "on_reset"):
        policy.on_reset(env, seed)
    total = 0.0
    stability: list[float] = []
    xs: list[float] = []
    vxs: list[float] = []
    joint_change: list[float] = []
    joints = info.get("joints")
    length = 0
    while True:
        action, _ = policy.predict(obs, deterministic=True)
        obs, reward, terminated, truncated, info = env.step(action)
        total += float(reward)
        length += 1
        if "min_stability_deg" in info:
            stability.append(float(info["min_stability_deg"]))
        if "vx" in info:
            xs.append(float(info["x"]))
            vxs.append(float(info["vx"]))
        if joints is not None:
            joint_change.append(math.degrees(float(np.mean(np.abs(info["joints"] - joints)))))
            joints = info["joints"]
        if terminated or truncated:
            return EpisodeResult(
                total,
                length,
                info.get("failure"),
                stability,
                bool(info.get("success", False)),
                float(info.get("t", 0.0)),
                xs,
                vxs,
                joint_change,
            )


BOOTSTRAP_RESAMPLES = 2000


def interval_stats(values: Any, seed: int = 0) -> dict[str, float | int | None]:
    """Mean, interquartile mean and a 95 % percentile-bootstrap interval of the mean.

    The bootstrap draws from its own seeded generator, so a report is reproducible.
    """
    from scipy.stats import trim_mean

    x = np.asarray(values, dtype=np.float64)
    if x.size == 0:
        return {"n": 0, "mean": None, "iqm": None, "ci95_low": None, "ci95_high": None}
    rng = np.random.default_rng(seed)
    means = x[rng.integers(0, x.size, size=(BOOTSTRAP_RESAMPLES, x.size))].mean(axis=1)
    low, high = np.percentile(means, [2.5, 97.5])
    return {
        "n": int(x.size),
        "mean": float(x.mean()),
        "iqm": float(trim_mean(x, 0.25)),
        "ci95_low": float(low),
        "ci95_high": float(high),
    }


def per_episode_metrics(results: list[EpisodeResult]) -> dict[str, list[float]]:
    """The per-episode values that the report's statistics are taken over."""
    out: dict[str, list[float]] = {"return": [r.episode_return for r in results]}
    if any(r.min_stability_deg for r in results):
        out["mean_stability_deg"] = [float(np.mean(r.min_stability_deg)) for r in results]
        out["episode_min_stability_deg"] = [float(np.min(r.min_stability_deg)) for r in results]
        out["tipover"] = [float(r.failure == "tipover") for r in results]
    else:
        out["success"] = [float(r.success) for r in results]
        out["time_s"] = [r.duration_s for r in results if r.success]
    return out


def summarize(results: list[EpisodeResult]) -> dict[str, Any]:
    """Aggregate metrics over episodes (what ``rtg evaluate`` reports)."""
    returns = np.array([r.episode_return for r in results])
    failures: dict[str, int] = {}
    for r in results:
        if r.failure is not None:
            failures[r.failure] = failures.get(r.failure, 0) + 1
    metrics: dict[str, Any] = {
        "mean_length": float(np.mean([r.length for r in results])),
        "failures": failures,
    }
    per_step = [s for r in results for s in r.min_stability_deg]
    if per_step:
        metrics["mean_stability_deg"] = float(np.mean([np.mean(r.min_stability_deg) for r in results]))
        metrics["min_stability_deg"] = float(np.min(per_step))
        metrics["tipovers"] = failures.get("tipover", 0)
    else:
        times = [r.duration_s for r in results if r.success]
        metrics["success_rate"] = float(np.mean([r.success for r in results]))
        metrics["mean_time_s"] = float(np.mean(times)) if times else None
        for name in ("pitch", "rearward", "stall", "body_contact", "numerical"):
            metrics[f"failures_{name}"] = failures.get(name, 0)
    stats = {name: interval_stats(values) for name, values in per_episode_metrics(results).items()}
    episodes = [
        {"return": r.episode_return, "failure": r.failure, "success": r.success, "time_s": r.duration_s}
        for r in results
    ]
    return {
        "mean_return": float(returns.mean()),
        "std_return": float(returns.std()),
        "metrics": metrics,
        "stats": stats,
        "episodes": episodes,
    }


def evaluate(
    env_id: str,
    policies: list[str],
    episodes: int,
    seed: int = 0,
    env_kwargs: dict[str, Any] | None = None,
    progress: Callable[[int], None] | None = None,
    traces: int = 0,
    policy_factories: dict[str, PolicyFactory] | None = None,
    video_dir: str | os.PathLike[str] | None = None,
    video_episodes: int = 1,
) -> dict[str, Any]:
    """Evaluate each policy on the same ``episodes`` held-out episodes (seeds ``seed + k``).

    :param traces: keep the per-step traces of this many first episodes (for plots) under
        ``report["traces"][name]``.
    :param policy_factories: policies by name that are built by these instead of by name.
    :param video_dir: record the first ``video_episodes`` episodes of each policy with
        gymnasium's ``RecordVideo`` on an ``rgb_array`` env, one mp4 an episode, as
        ``video_dir/FOLDER/FOLDER-episode-K.mp4`` (FOLDER from :func:`video_folder_names`;
        episode K is the one of seed ``seed + K``); their paths go under ``report["videos"][name]``.
        Rendering changes no episode: the scores are those of a run without videos.
    :return: ``{"env", "episodes", "seed", "env_kwargs", "policies": {name: {"mean_return",
        "metrics", "stats"}}}``; ``stats`` holds per metric the mean, IQM and 95 % interval.
    """
    if episodes < 1:
        raise ValueError(f"episodes must be at least 1, got {episodes}")
    kwargs = dict(env_kwargs or {})
    kwargs.setdefault("terrain_split", "test")  # held-out seeds wherever terrain is random
    if video_dir is not None:
        if video_episodes < 1:
            raise ValueError(f"video_episodes must be at least 1, got {video_episodes}")
        if kwargs.get("render_mode", "rgb_array") != "rgb_array":
            raise ValueError(f"videos are recorded from rgb_array frames, not render_mode {kwargs['render_mode']!r}")
        check_video_support("video_dir")
        folders = video_folder_names(policies)
    out: dict[str, Any] = {"env": env_id, "episodes": episodes, "seed": seed, "env_kwargs": kwargs, "policies": {}}
    factories = policy_factories or {}
    for name in policies:
        own = {**kwargs, **sensing_kwargs(env_id, name)}  # a trained policy observes as it was trained to
        env = gym.make(env_id, **({**own, "render_mode": "rgb_array"} if video_dir is not None else own))
        results = []
        try:
            policy = factories[name](env) if name in factories else make_policy(name, env)
            if video_dir is not None:
                folder = os.path.join(os.fspath(video_dir), folders[name])
                env = _recording(env, folder, video_episodes)
            for k in range(episodes):
                results.append(run_episode(env, policy, seed + k))
                if progress is not None:
                    progress(1)
        finally:
            env.close()  # RecordVideo writes an episode's video at the next reset, the last one here
        out["policies"][name] = summarize(results)
        if video_dir is not None:
            videos = [
                os.path.join(folder, f"{folders[name]}-episode-{k}.mp4") for k in range(min(video_episodes, episodes))
            ]
            out.setdefault("videos", {})[name] = [v for v in videos if os.path.isfile(v)]
        if traces:
            out.setdefault("traces", {})[name] = [dataclasses.asdict(r) for r in results[:traces]]
    return out


def markdown_table(report: dict[str, Any]) -> str:
    """The evaluation report as a markdown table, one row per policy."""
    metric_names: list[str] = []
    for entry in report["policies"].values():
        for key, value in entry["metrics"].items():
            if not isinstance(value, dict) and key not in metric_names:
                metric_names.append(key)
    header = ["policy", "mean_return", *metric_names, "failures"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for name, entry in report["policies"].items():
        row = [name, f"{entry['mean_return']:.1f}"]
        for key in metric_names:
            value = entry["metrics"].get(key, math.nan)
            row.append(f"{value:.2f}" if isinstance(value, float) else ("-" if value is None else str(value)))
        fails = entry["metrics"].get("failures", {})
        row.append(", ".join(f"{k}: {v}" for k, v in sorted(fails.items())) or "none")
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines)


def stats_table(report: dict[str, Any]) -> str:
    """Per policy and metric: the mean, the interquartile mean and the 95 % bootstrap interval."""
    lines = ["| policy | metric | n | mean | IQM | 95% CI |", "|---|---|---|---|---|---|"]
    for name, entry in report["policies"].items():
        for metric, st in entry.get("stats", {}).items():
            if st["n"] == 0:
                lines.append(f"| {name} | {metric} | 0 | - | - | - |")
                continue
            lines.append(
                f"| {name} | {metric} | {st['n']} | {st['mean']:.2f} | {st['iqm']:.2f} | "
                f"[{st['ci95_low']:.2f}, {st['ci95_high']:.2f}] |"
            )
    return "\n".join(lines)
