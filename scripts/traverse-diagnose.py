"""Two measurements behind the README's "The traverse recipe" (issue 14).

    python scripts/traverse-diagnose.py failures ppo:sweeps/traverse/runs/.../model.zip \
        --episode rough-0.3-2 --episode hill_ditch-0
    python scripts/traverse-diagnose.py features-dfs --profiles 15

``failures``: for each traverse-test-v0 episode named, the policy's end (failure, x, speed) and
its speed and DFS's at that x and 10 and 20 m before it: whether a failure DFS avoids comes
from going faster than DFS there.

``features-dfs``: the share of ``features`` training profiles (train seeds 500,000 on) that the
DFS planner crosses, at each difficulty 0.1, 0.3, 0.5 and 0.7.
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

from rough_terrain_gym.agents.evaluation import make_policy, run_episode, sensing_kwargs
from rough_terrain_gym.agents.suites import load_suite

ENV = "rough_terrain_gym:HighSpeedTraverse-v0"


def _speed_at(result, x: float) -> float:
    i = min(int(np.searchsorted(result.x, x)), len(result.x) - 1)
    return float(result.vx[i])


def failures(policy: str, episode_ids: list[str]) -> None:
    suite = load_suite("traverse-test-v0")
    episodes = {e.id: e for e in suite.episodes}
    for episode_id in episode_ids:
        ep = episodes[episode_id]
        runs = {}
        for name in (policy, "dfs"):
            env = gym.make(ENV, **{**suite.env_kwargs, **sensing_kwargs(suite.env, name)})
            runs[name] = run_episode(env, make_policy(name, env), ep.seed, options=ep.reset_options())
        mine, dfs = runs[policy], runs["dfs"]
        end = mine.x[-1]
        ahead = ", ".join(
            f"{d:g} m before: {_speed_at(mine, end - d):.1f} against {_speed_at(dfs, end - d):.1f}" for d in (10, 20)
        )
        print(
            f"{episode_id}: {'success' if mine.success else mine.failure} at x = {end:.1f} m, "
            f"{mine.vx[-1]:.1f} m/s (DFS {_speed_at(dfs, end):.1f} m/s there, "
            f"{'success' if dfs.success else dfs.failure}); {ahead}"
        )


def features_dfs(profiles: int) -> None:
    for difficulty in (0.1, 0.3, 0.5, 0.7):
        crossed = []
        for k in range(profiles):
            env = gym.make(ENV, terrain=f"features:{500_000 + k}:{difficulty}")
            crossed.append(run_episode(env, make_policy("dfs", env), seed=0).success)
        print(f"difficulty {difficulty}: DFS crosses {sum(crossed)} of {profiles} ({100 * np.mean(crossed):.0f} %)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("failures")
    p.add_argument("policy", help="ALGO:PATH (a trained bundle) or a reference's name")
    p.add_argument("--episode", action="append", required=True, help="a traverse-test-v0 episode id (repeatable)")
    p = sub.add_parser("features-dfs")
    p.add_argument("--profiles", type=int, default=15, help="profiles per difficulty (default 15)")
    args = parser.parse_args()
    if args.command == "failures":
        failures(args.policy, args.episode)
    else:
        features_dfs(args.profiles)


if __name__ == "__main__":
    main()
