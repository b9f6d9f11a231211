"""Speed benchmarks behind ``rtg bench`` (timed here, never in unit tests)."""

from __future__ import annotations

import time
from typing import Any

import gymnasium as gym
import numpy as np

from rough_terrain_gym import envs  # noqa: F401  (registers the ids)
from rough_terrain_gym.envs.srr.env import OBS_CONTACT_ANGLES, OBS_DELTA, OBS_JOINTS, OBS_PITCH, OBS_ROLL


def env_steps_per_second(env_id: str, steps: int, **kwargs: Any) -> float:
    """Steps per second of ``gym.make(env_id)`` under random actions, resets included."""
    env = gym.make(env_id, **kwargs)
    env.action_space.seed(0)
    env.reset(seed=0)
    actions = [env.action_space.sample() for _ in range(steps)]
    start = time.perf_counter()
    for action in actions:
        _obs, _r, terminated, truncated, _info = env.step(action)
        if terminated or truncated:
            env.reset()
    rate = steps / (time.perf_counter() - start)
    env.close()
    return rate


def measured_poses(count: int, seed: int = 0, difficulty: float = 1.0) -> dict[str, np.ndarray]:
    """Poses the rover really meets: random reconfigurations over held-out rough terrain."""
    env = gym.make("SRRReconfig-v0", difficulty=difficulty, terrain_split="test")
    env.action_space.seed(seed)
    obs, _ = env.reset(seed=seed)
    rows = []
    while len(rows) < count:
        obs, _r, terminated, truncated, _info = env.step(0.3 * env.action_space.sample())
        rows.append(obs.astype(np.float64))
        if terminated or truncated:
            obs, _ = env.reset()
    env.close()
    o = np.array(rows)
    return {
        "joints": o[:, OBS_JOINTS].copy(),
        "roll": o[:, OBS_ROLL].copy(),
        "pitch": o[:, OBS_PITCH].copy(),
        "delta": o[:, OBS_DELTA].copy(),
        "contact_angles": o[:, OBS_CONTACT_ANGLES].copy(),
    }


def _fastest(run: Any, repeats: int, warmup_s: float = 0.5) -> float:
    """The fastest of ``repeats`` timed calls of ``run()``, in s, after ``warmup_s`` of untimed
    calls: these machines are noisy, and the first calls after a compile run slower."""
    start = time.perf_counter()
    while time.perf_counter() - start < warmup_s:
        run()
    times = []
    for _repeat in range(repeats):
        start = time.perf_counter()
        run()
        times.append(time.perf_counter() - start)
    return min(times)


def bench_reconfig(mode: str = "both", poses: int = 1024, env_steps: int = 5000) -> dict[str, Any]:
    """Time one CG optimization, a batched one, and the env.

    :return: ``{"cg_single_us", "cg_batched_us_per_pose", "env_steps_per_s"}`` plus the settings
        and the mean CG iterations a pose took (``cg_iterations_mean``).
    """
    if poses < 1:
        raise ValueError(f"poses must be at least 1, got {poses}")
    from rough_terrain_gym.envs.srr.rover import RoverParams
    from rough_terrain_gym.planners.reconfig import LANES, PoseOptimizer

    params = RoverParams.from_yaml()
    env = gym.make("SRRReconfig-v0", reconfigure=mode)
    optimizer = PoseOptimizer(params, mode, max_step=env.unwrapped.max_step)
    force = np.array([0.0, 0.0, -params.weight])
    env.close()
    data = measured_poses(poses)
    args = [data[k] for k in ("joints", "roll", "pitch", "delta", "contact_angles")]
    _joints, _phi, iterations = optimizer.optimize_batch(*args, force, return_iterations=True)
    rows = [[a[k] for a in args] for k in range(min(poses, 256))]

    def singles() -> None:
        for row in rows:
            optimizer.optimize(*row, force)

    single = _fastest(singles, 3) / len(rows)
    batched = _fastest(lambda: optimizer.optimize_batch(*args, force), 5) / poses
    steps_per_s = env_steps_per_second("SRRReconfig-v0", env_steps, reconfigure=mode)
    return {
        "cg_single_us": round(single * 1e6, 2),
        "cg_batched_us_per_pose": round(batched * 1e6, 2),
        "env_steps_per_s": round(steps_per_s, 1),
        "cg_iterations_mean": round(float(np.mean(iterations)), 2),
        "mode": mode,
        "poses": poses,
        "lanes": LANES,
        "env_steps": env_steps,
    }


def bench_traverse(env_steps: int = 2000, physics_steps: int = 20000) -> dict[str, Any]:
    """Time the vehicle's physics step and ``HighSpeedTraverse-v0`` at its default 20 Hz control,
    with Gymnasium's ``Pendulum-v1`` timed in the same run for the ratio."""
    from rough_terrain_gym.envs.traverse.terrain import make_profile
    from rough_terrain_gym.envs.traverse.vehicle import VehicleParams, VehicleSim

    sim = VehicleSim(VehicleParams.load("passenger"), make_profile("flat"))
    sim.place(20.0)
    torque = np.array([100.0, 100.0])
    sim.advance(torque, 10)
    start = time.perf_counter()
    sim.advance(torque, physics_steps)
    physics_rate = physics_steps / (time.perf_counter() - start)

    traverse = env_steps_per_second("HighSpeedTraverse-v0", env_steps)
    reference = env_steps_per_second("Pendulum-v1", env_steps)
    return {
        "physics_steps_per_s": round(physics_rate, 1),
        "env_steps_per_s": round(traverse, 1),
        "reference_env": "Pendulum-v1",
        "reference_env_steps_per_s": round(reference, 1),
        "ratio_to_reference": round(traverse / reference, 4),
        "control_hz": 20.0,
        "dt": sim.dt,
    }


TRAIN_BENCH_ENVS = ("Pendulum-v1", "SRRReconfig-v0", "HighSpeedTraverse-v0")
"""What ``rtg bench train`` times: Gymnasium's Pendulum as the yardstick, then ours."""


def bench_train(
    env_ids: tuple[str, ...] = TRAIN_BENCH_ENVS, n_envs: int = 8, n_steps: int = 256, rollouts: int = 4
) -> dict[str, Any]:
    """PPO's training rate and the env's own rate through the same ``DummyVecEnv``.

    stable-baselines3 PPO (``MlpPolicy``, ``n_envs`` envs, ``n_steps`` per env, 5 epochs, one
    torch thread) learns ``rollouts`` rollouts after one untimed rollout; the env alone is then
    stepped as many times with a fixed action (half of each action bound). The env's share of
    training time is ``training rate / env rate``: what faster physics can buy.

    :return: ``{"envs": {id: {"ppo_steps_per_s", "env_steps_per_s", "env_share"}}, ...settings}``
    """
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env

    from rough_terrain_gym.agents.training import qualified_id

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    rows: dict[str, Any] = {}
    try:
        for env_id in env_ids:
            name = env_id if env_id.startswith("Pendulum") else qualified_id(env_id)
            venv = make_vec_env(name, n_envs=n_envs, seed=0)
            per_rollout = n_envs * n_steps
            batch = min(64, per_rollout)  # stable-baselines3's default, or one batch of a small rollout
            model = PPO("MlpPolicy", venv, n_steps=n_steps, batch_size=batch, n_epochs=5, seed=0, device="cpu")
            model.learn(per_rollout)  # untimed: first-call set-up and numba compiles
            start = time.perf_counter()
            model.learn(rollouts * per_rollout, reset_num_timesteps=False)
            ppo_rate = rollouts * per_rollout / (time.perf_counter() - start)
            space = venv.action_space
            action = np.clip(0.5 * space.high, space.low, space.high).astype(space.dtype)
            actions = np.repeat(action[None], n_envs, axis=0)
            venv.reset()
            start = time.perf_counter()
            for _ in range(rollouts * n_steps):
                venv.step(actions)
            env_rate = rollouts * per_rollout / (time.perf_counter() - start)
            venv.close()
            rows[env_id] = {
                "ppo_steps_per_s": round(ppo_rate, 1),
                "env_steps_per_s": round(env_rate, 1),
                "env_share": round(ppo_rate / env_rate, 3),
            }
    finally:
        torch.set_num_threads(threads)
    return {
        "envs": rows,
        "n_envs": n_envs,
        "n_steps": n_steps,
        "n_epochs": 5,
        "timed_steps": rollouts * n_envs * n_steps,
    }


def bench_sweep(jobs: int = 20) -> dict[str, Any]:
    """A sweep of ``jobs`` no-op jobs on a local Ray: the scheduling overhead beyond Ray's start
    (each job still goes through a task, a worker, the results file and its atomic rewrite)."""
    import tempfile

    import yaml

    from rough_terrain_gym.agents.sweep import noop_job, run_sweep

    with tempfile.TemporaryDirectory() as folder:
        path = f"{folder}/noop.yml"
        sweep = {"name": "noop", "seeds": list(range(jobs)), "envs": {"SRRReconfig-v0": {"suites": ["srr-test-v0"]}}}
        with open(path, "w") as f:
            yaml.safe_dump(sweep, f)
        summary = run_sweep(path, f"{folder}/out", runner=noop_job)
    return {
        "jobs": summary.done,
        "ray_start_s": summary.ray_start_s,
        "dispatch_s": summary.dispatch_s,
        "wall_time_s": summary.wall_time_s,
    }


def bench_refined_dfs(difficulty: float = 0.5, repeats: int = 3) -> dict[str, Any]:
    """The thesis's DFS against its refined options (``flight_torque="level"``,
    ``rescue="graded"``) on each DFS-feasible rough profile of ``traverse-test-v0`` at
    ``difficulty``: planned times beside the best-known, and planning wall times (the fastest of
    ``repeats``)."""
    from rough_terrain_gym.agents.best_known import best_times
    from rough_terrain_gym.agents.suites import load_suite
    from rough_terrain_gym.planners.dfs import DepthFirstPlanner

    suite = load_suite("traverse-test-v0")
    best = best_times(suite.name)
    rows = []
    for ep in suite.episodes:
        if ep.feature != "rough" or ep.difficulty != difficulty or not ep.dfs.feasible:
            continue
        env = suite.make_env()
        env.reset(seed=ep.seed, options=ep.reset_options())
        row: dict[str, Any] = {"episode": ep.id, "best_known_s": best.get(ep.id)}
        for name, options in (("dfs", {}), ("refined", {"flight_torque": "level", "rescue": "graded"})):
            times = []
            for _ in range(repeats):
                start = time.perf_counter()
                trajectory = DepthFirstPlanner.from_env(env, **options).plan("max")
                times.append(time.perf_counter() - start)
            row[f"{name}_time_s"] = trajectory.time_s
            row[f"{name}_plan_s"] = round(min(times), 4)
        env.close()
        rows.append(row)
    total = {name: sum(r[f"{name}_plan_s"] for r in rows) for name in ("dfs", "refined")}
    return {
        "episodes": rows,
        "plan_time_ratio": round(total["refined"] / total["dfs"], 3) if total["dfs"] else None,
        "worst_refined_over_best": max(
            (r["refined_time_s"] / r["best_known_s"] for r in rows if r["best_known_s"] and r["refined_time_s"]),
            default=None,
        ),
    }


def bench_plan(segments: int = 600, torques: int = 80) -> dict[str, Any]:
    """Both trajectories of the default single-hill scenario (§3.4: n = 600, m = 80)."""
    from rough_terrain_gym.envs.traverse.terrain import make_profile
    from rough_terrain_gym.envs.traverse.vehicle import VehicleParams
    from rough_terrain_gym.planners.dfs import plan_both

    result = plan_both(VehicleParams.load("passenger"), make_profile("single_hill"), segments, torques)
    return {
        "wall_time_s": round(result["wall_time_s"], 3),
        "segment_sims": result["segment_sims"],
        "physics_steps": result["physics_steps"],
        "max_ok": result["max"].ok,
        "min_ok": result["min"].ok,
    }
