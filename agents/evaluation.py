"""Multi-episode evaluation of any policy with stable-baselines3's ``predict`` on held-out terrain."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np

import envs  # noqa: F401  (registers the ids)

PolicyFactory = Callable[[gym.Env], Any]


def _policy_factories() -> dict[str, PolicyFactory]:
    from planners.policies import CGReconfigPolicy, FixedConfigurationPolicy
    from planners.traverse_policies import (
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
        "dfs": DFSReplayPolicy.plan_for,
        "point_mass": SpeedTrackPolicy.point_mass_for,
    }


POLICIES_BY_ENV = {
    "SRRReconfig-v0": ("fixed", "cg"),
    "HighSpeedTraverse-v0": ("zero", "full_throttle", "speed_hold", "dfs", "point_mass"),
}
"""The reference policies that each environment offers."""


def make_policy(name: str, env: gym.Env) -> Any:
    """A policy by name for ``env``: one of :data:`POLICIES_BY_ENV` for its id."""
    env_id = env.spec.id if env.spec is not None else None
    allowed = POLICIES_BY_ENV.get(env_id, ())
    if name not in allowed:
        raise ValueError(f"unknown policy {name!r} for {env_id}; choose from {list(allowed)}")
    return _policy_factories()[name](env)


@dataclasses.dataclass
class EpisodeResult:
    """One episode: its return, length, failure, success, duration (s) and, for the SRR, the
    per-step minimum stability angles (deg)."""

    episode_return: float
    length: int
    failure: str | None
    min_stability_deg: list[float]
    success: bool = False
    duration_s: float = 0.0


def run_episode(env: gym.Env, policy: Any, seed: int) -> EpisodeResult:
    """Roll out one deterministic episode from ``reset(seed=seed)``."""
    obs, info = env.reset(seed=seed)
    total = 0.0
    stability = []
    length = 0
    while True:
        action, _ = policy.predict(obs, deterministic=True)
        obs, reward, terminated, truncated, info = env.step(action)
        total += float(reward)
        length += 1
        if "min_stability_deg" in info:
            stability.append(float(info["min_stability_deg"]))
        if terminated or truncated:
            return EpisodeResult(
                total,
                length,
                info.get("failure"),
                stability,
                bool(info.get("success", False)),
                float(info.get("t", 0.0)),
            )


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
    return {"mean_return": float(returns.mean()), "std_return": float(returns.std()), "metrics": metrics}


def evaluate(
    env_id: str,
    policies: list[str],
    episodes: int,
    seed: int = 0,
    env_kwargs: dict[str, Any] | None = None,
    progress: Callable[[int], None] | None = None,
) -> dict[str, Any]:
    """Evaluate each policy on the same ``episodes`` held-out episodes (seeds ``seed + k``).

    :return: ``{"env", "episodes", "seed", "env_kwargs", "policies": {name: {"mean_return", "metrics"}}}``.
    """
    if episodes < 1:
        raise ValueError(f"episodes must be at least 1, got {episodes}")
    kwargs = dict(env_kwargs or {})
    kwargs.setdefault("terrain_split", "test")  # held-out seeds wherever terrain is random
    out: dict[str, Any] = {"env": env_id, "episodes": episodes, "seed": seed, "env_kwargs": kwargs, "policies": {}}
    for name in policies:
        env = gym.make(env_id, **kwargs)
        policy = make_policy(name, env)
        results = []
        for k in range(episodes):
            results.append(run_episode(env, policy, seed + k))
            if progress is not None:
                progress(1)
        env.close()
        out["policies"][name] = summarize(results)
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
