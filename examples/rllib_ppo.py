"""RLlib's PPO on both rough-terrain-gym ids, a few iterations on a local Ray, scored on the
frozen suites: the same held-out episodes, and the same records, as ``rtg evaluate --suite``.

    pip install ".[ray]" "ray[rllib]"     # RLlib pins gymnasium==1.2.2; the project runs on it
    python examples/rllib_ppo.py --iterations 3

RLlib makes the envs from their registered ids (``gymnasium.make``), so nothing is wrapped or
re-registered: the ``rough_terrain_gym:`` prefix imports the package in every env runner.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from typing import Any

import numpy as np

SUITES = {"SRRReconfig-v0": "srr-test-v0", "HighSpeedTraverse-v0": "traverse-test-v0"}


class RLlibPolicy:
    """An RLlib RLModule behind stable-baselines3's ``predict``, which ``run_suite`` calls."""

    def __init__(self, module: Any, action_space: Any) -> None:
        self.module = module
        self.low, self.high = action_space.low, action_space.high
        self.distribution = module.get_inference_action_dist_cls()

    def predict(self, obs: np.ndarray, deterministic: bool = True) -> tuple[np.ndarray, None]:
        import torch

        with torch.no_grad():
            out = self.module.forward_inference({"obs": torch.as_tensor(np.asarray(obs, np.float32)[None])})
            dist = self.distribution.from_logits(out["action_dist_inputs"])
            action = (dist.to_deterministic() if deterministic else dist).sample()[0].numpy()
        return np.clip(action, self.low, self.high).astype(np.float32), None


def train_and_score(env_id: str, iterations: int, seed: int = 0, episodes: int | None = None) -> dict[str, Any]:
    """Train RLlib PPO for ``iterations`` on ``env_id`` and score it on the env's suite (its
    first ``episodes`` episodes, or all)."""
    import gymnasium as gym
    from ray.rllib.algorithms.ppo import PPOConfig

    from rough_terrain_gym.agents.suites import load_suite, run_suite

    suite = load_suite(SUITES[env_id])
    if episodes is not None:
        suite = dataclasses.replace(suite, episodes=suite.episodes[:episodes])
    config = (
        PPOConfig()
        .environment(f"rough_terrain_gym:{env_id}", env_config=dict(suite.env_kwargs))
        .env_runners(num_env_runners=0, rollout_fragment_length=256)
        .learners(num_learners=0)
        .training(train_batch_size_per_learner=512, minibatch_size=128, num_epochs=3, lr=3e-4)
        .debugging(seed=seed)
    )
    algo = config.build_algo()
    try:
        returns = []
        for _ in range(iterations):
            result = algo.train()
            returns.append(float(result["env_runners"].get("episode_return_mean", float("nan"))))
        action_space = gym.make(f"rough_terrain_gym:{env_id}").action_space
        records = run_suite(suite, RLlibPolicy(algo.get_module(), action_space))
    finally:
        algo.stop()
    return {
        "env": env_id,
        "suite": suite.name,
        "iterations": iterations,
        "train_episode_return_mean": returns,
        "episodes": records,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, default=3)
    parser.add_argument("--episodes", type=int, help="score on the suite's first N episodes only")
    parser.add_argument("--env", choices=sorted(SUITES), action="append", help="default: both")
    args = parser.parse_args()
    import ray

    ray.init(include_dashboard=False, log_to_driver=False)
    try:
        for env_id in args.env or sorted(SUITES):
            report = train_and_score(env_id, args.iterations, episodes=args.episodes)
            returns = [e["return"] for e in report["episodes"]]
            summary = {k: v for k, v in report.items() if k != "episodes"}
            print(json.dumps({**summary, "suite_return_mean": float(np.mean(returns))}))
    finally:
        ray.shutdown()


if __name__ == "__main__":
    main()
