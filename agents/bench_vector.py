"""``rtg bench reconfig``'s vector part: the native vector SRRReconfig-v0 beside Gymnasium's
CartPole vector entry point at the same sizes, its memory per env, and where its time goes."""

from __future__ import annotations

import os
import time
from typing import Any

import gymnasium as gym
import numpy as np

from rough_terrain_gym import envs

VECTOR_SIZES = (1, 64, 256, 1024, 4096)
"""The numbers of envs the bench times, as issue 15 asks."""
WARMUP_STEPS = 30
"""Untimed vector steps first: by then random actions have ended and reset most episodes, so
the timed steps pay for resets at their steady rate."""


def _rss_bytes() -> int:
    """This process's resident memory now (Linux), bytes; 0 where /proc is missing."""
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        return 0


def _timed_steps(vec: Any, steps: int, seed: int) -> float:
    """Env steps per second of ``vec`` under random actions, resets included, after a warm-up."""
    vec.action_space.seed(seed)
    actions = [vec.action_space.sample() for _ in range(WARMUP_STEPS + steps)]
    for a in actions[:WARMUP_STEPS]:
        vec.step(a)
    start = time.perf_counter()
    for a in actions[WARMUP_STEPS:]:
        vec.step(a)
    return steps * vec.num_envs / (time.perf_counter() - start)


def _steps_for(n: int, env_steps: int) -> int:
    return max(10, env_steps // n)


def bench_vector(sizes: tuple[int, ...] = VECTOR_SIZES, env_steps: int = 40_000) -> dict[str, Any]:
    """Time the native vector env and CartPole's at each size, one thread, in one run.

    :param env_steps: env steps timed per size (at least 10 vector steps).
    :return: ``{"rows": [{"num_envs", "srr_env_steps_per_s", "cartpole_env_steps_per_s",
        "ratio_to_cartpole"}, ...], "memory_mb_per_1000_envs", "profile", ...}``.
    """
    rows = []
    memory = None
    for n in sizes:
        before = _rss_bytes()
        vec = gym.make_vec(envs.public_id("SRRReconfig-v0"), num_envs=n, vectorization_mode="vector_entry_point")
        vec.reset(seed=0)
        if n == max(sizes) and before:
            memory = (_rss_bytes() - before) / n * 1000 / 2**20
        srr = _timed_steps(vec, _steps_for(n, env_steps), 0)
        vec.close()
        del vec
        cartpole = gym.make_vec("CartPole-v1", num_envs=n, vectorization_mode="vector_entry_point")
        cartpole.reset(seed=0)
        reference = _timed_steps(cartpole, _steps_for(n, env_steps) * 20, 0)  # 20x: CartPole is fast
        cartpole.close()
        rows.append(
            {
                "num_envs": n,
                "srr_env_steps_per_s": round(srr, 1),
                "cartpole_env_steps_per_s": round(reference, 1),
                "ratio_to_cartpole": round(srr / reference, 5),
            }
        )
    return {
        "rows": rows,
        "memory_mb_per_1000_envs": None if memory is None else round(memory, 1),
        "memory_measured_at_num_envs": max(sizes),
        "profile": profile_vector(1024 if 1024 in sizes else max(sizes)),
        "threads": 1,
        "warmup_steps": WARMUP_STEPS,
    }


def profile_vector(n: int = 1024, steps: int = 20) -> dict[str, Any]:
    """Where a vector step's time goes at ``n`` envs: the rovers' physics (move, settle,
    stability, lookahead: one compiled call), the episodes' starts (terrain generation and the
    first settle), and the rest (actions, observations, rewards, infos)."""
    vec = gym.make_vec(envs.public_id("SRRReconfig-v0"), num_envs=n, vectorization_mode="vector_entry_point")
    vec.reset(seed=1)
    inner = vec.unwrapped
    timers = {"physics": 0.0, "starts": 0.0}
    starts = [0]
    sim_step, start_episodes = inner.sim.step, inner._start

    def timed_step(*args: Any, **kwargs: Any) -> Any:
        t = time.perf_counter()
        out = sim_step(*args, **kwargs)
        timers["physics"] += time.perf_counter() - t
        return out

    def timed_start(idx: np.ndarray, *args: Any, **kwargs: Any) -> Any:
        t = time.perf_counter()
        out = start_episodes(idx, *args, **kwargs)
        timers["starts"] += time.perf_counter() - t
        starts[0] += len(idx)
        return out

    vec.action_space.seed(1)
    actions = [vec.action_space.sample() for _ in range(WARMUP_STEPS + steps)]
    for a in actions[:WARMUP_STEPS]:
        vec.step(a)
    inner.sim.step, inner._start = timed_step, timed_start
    begin = time.perf_counter()
    for a in actions[WARMUP_STEPS:]:
        vec.step(a)
    total = time.perf_counter() - begin
    vec.close()
    env_steps = n * steps
    rest = total - timers["physics"] - timers["starts"]
    return {
        "num_envs": n,
        "us_per_env_step": round(total / env_steps * 1e6, 2),
        "physics_us_per_env_step": round(timers["physics"] / env_steps * 1e6, 2),
        "starts_us_per_env_step": round(timers["starts"] / env_steps * 1e6, 2),
        "rest_us_per_env_step": round(rest / env_steps * 1e6, 2),
        "episode_starts_per_env_step": round(starts[0] / env_steps, 4),
        "ms_per_episode_start": round(timers["starts"] / max(starts[0], 1) * 1e3, 3),
    }
