"""Two measurements behind the README's "The traverse recipe" (issue 14).

    python scripts/traverse-diagnose.py failures ppo:sweeps/traverse/runs/.../model.zip \
        --episode rough-0.3-2 --episode hill_ditch-0
    python scripts/traverse-diagnose.py features-dfs --profiles 15
    python scripts/traverse-diagnose.py torques ppo:RUN/model.zip --episode rough-0.3-0
    python scripts/traverse-diagnose.py rough-train ppo:RUN/model.zip --difficulty 0.3 --profiles 12

``failures``: for each traverse-test-v0 episode named, the policy's end (failure, x, speed) and
its speed and DFS's at that x and 10 and 20 m before it: whether a failure DFS avoids comes
from going faster than DFS there.

``features-dfs``: the share of ``features`` training profiles (train seeds 500,000 on) that the
DFS planner crosses, at each difficulty 0.1, 0.3, 0.5 and 0.7.

``torques``: along a traverse-test-v0 episode as the policy drives it, every third step its
torque and, in the same state, the torque of the episode's DFS plan (what a clone of DFS was
taught there), with the speed and the wheels on the ground.

``rough-train``: the policy's successes and DFS's on rough training profiles (train seeds
500,000 on) at one difficulty: whether a failure on the suite is one of generalization.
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


def torques(policy: str, episode_id: str) -> None:
    from rough_terrain_gym.envs.traverse.env import OBS_BODY_VX, OBS_CONTACT, OBS_GOAL_DISTANCE
    from rough_terrain_gym.planners.traverse_policies import DFSReplayPolicy

    suite = load_suite("traverse-test-v0")
    ep = {e.id: e for e in suite.episodes}[episode_id]
    env = gym.make(ENV, **{**suite.env_kwargs, **sensing_kwargs(suite.env, policy)})
    driver = make_policy(policy, env)
    obs, _ = env.reset(seed=ep.seed, options=ep.reset_options())
    if hasattr(driver, "on_reset"):  # a planning reference plans for the episode
        driver.on_reset(env, ep.seed)
    plan = DFSReplayPolicy.plan_for(env)
    goal, step, done, info = env.unwrapped.profile.goal_x, 0, False, {}
    while not done:
        action, _ = driver.predict(obs, deterministic=True)
        if step % 3 == 0:
            x = goal - float(obs[OBS_GOAL_DISTANCE])
            print(
                f"x {x:6.1f} m  {float(obs[OBS_BODY_VX]):5.1f} m/s  policy {float(action[0]):5.2f}  "
                f"DFS {float(plan.predict(obs)[0][0]):5.2f}  wheels down {int(obs[OBS_CONTACT].sum())}"
            )
        obs, _, terminated, truncated, info = env.step(action)
        done, step = terminated or truncated, step + 1
    print(f"{episode_id}: {'success' if info.get('success') else info.get('failure')}")


def rough_train(policy: str, difficulty: float, profiles: int) -> None:
    crossed = {policy: 0, "dfs": 0}
    for k in range(profiles):
        for name in crossed:
            kwargs = {"terrain": f"rough:{500_000 + k}:{difficulty}", "time_weight": 1.0}
            env = gym.make(ENV, **kwargs, **sensing_kwargs("HighSpeedTraverse-v0", name))
            crossed[name] += run_episode(env, make_policy(name, env), seed=0).success
    print(f"rough {difficulty} training profiles: " + ", ".join(f"{n} {c} of {profiles}" for n, c in crossed.items()))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("failures")
    p.add_argument("policy", help="ALGO:PATH (a trained bundle) or a reference's name")
    p.add_argument("--episode", action="append", required=True, help="a traverse-test-v0 episode id (repeatable)")
    p = sub.add_parser("features-dfs")
    p.add_argument("--profiles", type=int, default=15, help="profiles per difficulty (default 15)")
    p = sub.add_parser("torques")
    p.add_argument("policy", help="ALGO:PATH (a trained bundle) or a reference's name")
    p.add_argument("--episode", required=True, help="a traverse-test-v0 episode id")
    p = sub.add_parser("rough-train")
    p.add_argument("policy", help="ALGO:PATH (a trained bundle) or a reference's name")
    p.add_argument("--difficulty", type=float, default=0.3)
    p.add_argument("--profiles", type=int, default=12)
    args = parser.parse_args()
    if args.command == "failures":
        failures(args.policy, args.episode)
    elif args.command == "torques":
        torques(args.policy, args.episode)
    elif args.command == "rough-train":
        rough_train(args.policy, args.difficulty, args.profiles)
    else:
        features_dfs(args.profiles)


if __name__ == "__main__":
    main()
