"""Measurements behind the README's "The traverse recipe" (issue 14).

    python scripts/traverse-diagnose.py failures ppo:sweeps/traverse/runs/.../model.zip \
        --episode rough-0.3-2 --episode hill_ditch-0
    python scripts/traverse-diagnose.py features-dfs --profiles 15
    python scripts/traverse-diagnose.py features-dfs --generator ledges --big-ledges 20
    python scripts/traverse-diagnose.py torques ppo:RUN/model.zip --episode rough-0.3-0
    python scripts/traverse-diagnose.py rough-train ppo:RUN/model.zip --difficulty 0.3 --profiles 12
    python scripts/traverse-diagnose.py fit ppo:RUN/model.zip --samples 20000 --seed 7
    python scripts/traverse-diagnose.py crash-price --gamma 0.99 --gamma 0.999
    python scripts/traverse-diagnose.py climbs ppo:RUN/model.zip --angle 20 --run 20 --run 45 --run 60
    python scripts/traverse-diagnose.py time-loss sweeps/traverse-ledges-look40-mix --top 12

``failures``: for each traverse-test-v0 episode named, the policy's end (failure, x, speed) and
its speed and DFS's at that x and 10 and 20 m before it: whether a failure DFS avoids comes
from going faster than DFS there.

``features-dfs``: the share of ``features`` (or ``--generator ledges`` or ``ledges_long_climbs``)
training profiles (train seeds 500,000 on) that the DFS planner crosses, at each difficulty 0.1,
0.3, 0.5 and 0.7. With
``--big-ledges N``, instead: of the first N ``ledges`` profiles at difficulty 0.1 that hold a big
ledge and ditch, those DFS crosses, each with its ledge's sizes, beside ``hill_ditch``.

``torques``: along a traverse-test-v0 episode as the policy drives it, every third step its
torque and, in the same state, the torque of the episode's DFS plan (what a clone of DFS was
taught there), with the speed and the wheels on the ground.

``rough-train``: the policy's successes and DFS's on rough training profiles (train seeds
500,000 on) at one difficulty: whether a failure on the suite is one of generalization.

``fit``: how a DFS clone fits DFS's torque in fresh states collected as its run collected its
own (the run's ``pretrain`` settings, another seed): per tenth of the torque range, the clone's
mean torque and its root-mean-square error there, and of the states DFS drives at full torque
(0.8 or more), the share the clone drives below 0.5, and how many of those lie within 10 steps
of a state where DFS's torque is below 0.8, against all full-torque states: whether the clone
errs where DFS's choice changes.

``climbs``: whether the policy crosses straight climbs at ``--angle`` deg of each ``--run`` m
(built as the ``features`` and ``ledges`` climbs are, whose runs are 10-30 m, and
``ledges_long_climbs``' 10-60 m, on a 100 m profile after 10 m of flat, the goal 10 m before
its end), the library's ``incline`` at that angle, and that incline going on past its goal
to 100 m (:func:`incline_going_on`): whether a climb is missed for its length, past the
training climbs', or for the incline's ending at the goal. Past a profile's end the lookahead
reads level ground, so that at the foot of the library's incline, 50 m from its end, a
policy that sees 40 m ahead sees its top come into view 10 m up the slope.

``time-loss``: where a sweep's runs lose time to DFS: per traverse-test-v0 profile that both
cross, the runs crossing it, their mean time and DFS's, and the seconds over DFS's summed over
those runs, largest first; read from the sweep's results, nothing is run.

``crash-price``: what the env's reward (``max_velocity``, the default ``time_weight``) pays for
speed against a crash, at each discount: a car holds a speed to the goal, L m ahead, and earns
each control step its progress less the price of time, and the success bonus at the goal. Going
``--fast`` m/s instead of ``--speed`` raises that discounted value by a gain; a crash now pays
the failure penalty and loses the value. The break-even is the chance of a crash now that the
gain pays for: gain / (gain + penalty + value). It is what PPO's discounted objective trades,
not a measurement of a policy.
"""

from __future__ import annotations

import argparse
import functools
import math
from pathlib import Path

import gymnasium as gym
import numpy as np

from rough_terrain_gym.agents.evaluation import make_policy, run_episode, sensing_kwargs
from rough_terrain_gym.agents.suites import load_suite
from rough_terrain_gym.envs.traverse.env import HighSpeedTraverseEnv
from rough_terrain_gym.envs.traverse.terrain import TerrainProfile, climb_heights, incline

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


def features_dfs(profiles: int, generator: str = "features") -> None:
    for difficulty in (0.1, 0.3, 0.5, 0.7):
        crossed = []
        for k in range(profiles):
            env = gym.make(ENV, terrain=f"{generator}:{500_000 + k}:{difficulty}")
            crossed.append(run_episode(env, make_policy("dfs", env), seed=0).success)
        print(f"difficulty {difficulty}: DFS crosses {sum(crossed)} of {profiles} ({100 * np.mean(crossed):.0f} %)")


def big_ledge_seeds(count: int, difficulty: float = 0.1, first: int = 500_000) -> list[tuple[int, dict[str, float]]]:
    """The first ``count`` train seeds from ``first`` whose ``ledges`` profile holds a big ledge
    and ditch, each with its sizes (rise, gap, drop, m, and where it starts), from the
    generator's own draws replayed."""
    from rough_terrain_gym.envs.traverse import terrain as t

    found = []
    seed = first
    while len(found) < count:
        rng = np.random.default_rng(seed)
        _, _, kind, x0 = t.drawn_feature(rng, t.LEDGE_FEATURES, difficulty, 100.0)
        if kind == "big_ledge_ditch":
            rise, gap, drop = t.ledge_draw(rng, t.BIG_LEDGE_SIZES)
            found.append((seed, {"rise": rise, "gap": gap, "drop": drop, "x0": x0}))
        seed += 1
    return found


def big_ledges_dfs(count: int) -> None:
    env = gym.make(ENV, terrain="hill_ditch")
    result = run_episode(env, make_policy("dfs", env), seed=0)
    print(f"hill_ditch (rise 5, gap 6, drop 1.5): DFS {'crosses' if result.success else 'fails'}")
    crossed = 0
    for seed, size in big_ledge_seeds(count):
        env = gym.make(ENV, terrain=f"ledges:{seed}:0.1")
        result = run_episode(env, make_policy("dfs", env), seed=0)
        crossed += result.success
        words = ", ".join(f"{k} {v:.2f}" for k, v in size.items())
        print(f"ledges:{seed}:0.1 ({words}): DFS {'crosses' if result.success else 'fails: ' + str(result.failure)}")
    print(f"DFS crosses {crossed} of {count} big ledges")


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


FIT_ENVS = 8
"""The collecting envs of ``fit``: state i is env i % 8's, its step i // 8 (one step an env in turn)."""
FULL, LOW, NEAR_STEPS = 0.8, 0.5, 10


def fit_by_bin(labels: np.ndarray, predicted: np.ndarray, n_envs: int) -> dict:
    """``fit``'s figures from DFS's ``labels`` and the clone's ``predicted`` torques (one value
    a state, in collection order over ``n_envs`` envs taking turns)."""
    from rough_terrain_gym.agents.imitation import BALANCE_BINS, torque_bins

    labels, predicted = np.asarray(labels, dtype=float), np.clip(np.asarray(predicted, dtype=float), -1.0, 1.0)
    bins, width = torque_bins(labels), 2.0 / BALANCE_BINS
    by_bin = {}
    for k in range(BALANCE_BINS):
        here = bins == k
        if here.any():
            error = float(np.sqrt(np.mean((predicted[here] - labels[here]) ** 2)))
            by_bin[f"[{-1 + width * k:+.1f}, {-1 + width * (k + 1):+.1f})"] = (
                int(here.sum()),
                float(predicted[here].mean()),
                error,
            )
    full = labels >= FULL
    other = np.flatnonzero(labels < FULL)

    def near_change(i: int) -> bool:  # a state of the same env within NEAR_STEPS of its own steps
        same_env = other[(other % n_envs) == (i % n_envs)]
        return bool(np.any(np.abs(same_env - i) <= NEAR_STEPS * n_envs))

    low = np.flatnonzero(full & (predicted < LOW))
    every_full = np.flatnonzero(full)
    return {
        "by_bin": by_bin,
        "full_predicted_low": float(low.size / max(every_full.size, 1)),
        "low_near_change": float(np.mean([near_change(i) for i in low])) if low.size else 0.0,
        "full_near_change": float(np.mean([near_change(i) for i in every_full])) if every_full.size else 0.0,
    }


def fit(policy: str, samples: int, seed: int) -> None:
    from rough_terrain_gym.agents import imitation, training

    config = training.load_config("HighSpeedTraverse-v0", Path(policy.split(":", 1)[1]).parent / "config.yml")
    options = imitation.settings({**config.rtg["pretrain"], "samples": samples, "envs": FIT_ENVS})
    env_kwargs = {**config.env_kwargs, **(options.get("env_kwargs") or {})}
    observations, labels = imitation.collect("HighSpeedTraverse-v0", env_kwargs, options, seed, None)
    clone = make_policy(policy, gym.make(ENV, **config.env_kwargs))
    predicted = [float(clone.predict(o, deterministic=True)[0][0]) for o in observations]
    result = fit_by_bin(labels[:, 0], np.array(predicted), FIT_ENVS)
    print(f"{len(labels)} states (seed {seed}); DFS's torque, states, the clone's mean torque, its RMS error:")
    for name, (count, mean, error) in result["by_bin"].items():
        print(f"  {name}  {count:6d}  {mean:+.2f}  {error:.2f}")
    print(
        f"full torque (>= {FULL}) driven below {LOW}: {result['full_predicted_low']:.1%}; of those, within "
        f"{NEAR_STEPS} steps of DFS's torque below {FULL}: {result['low_near_change']:.1%} "
        f"(all full-torque states: {result['full_near_change']:.1%})"
    )


@functools.cache
def _default_env() -> HighSpeedTraverseEnv:
    return HighSpeedTraverseEnv()


def held_speed_value(speed: float, remaining_m: float, gamma: float) -> float:
    """Discounted return of holding ``speed`` m/s from ``remaining_m`` m out to the goal, in the
    default env's reward."""
    env = _default_env()
    steps = int(np.ceil(remaining_m / (speed * env.control_dt) - 1e-9))
    per_step = (speed - env.time_weight) * env.control_dt
    discounted_steps = float(steps) if gamma == 1.0 else (1.0 - gamma**steps) / (1.0 - gamma)
    return per_step * discounted_steps + gamma**steps * env.SUCCESS_BONUS


def crash_break_even(speed: float, fast: float, remaining_m: float, gamma: float) -> float:
    """The chance of a crash now that going ``fast`` instead of ``speed`` is worth."""
    value = held_speed_value(speed, remaining_m, gamma)
    gain = held_speed_value(fast, remaining_m, gamma) - value
    return gain / (gain + HighSpeedTraverseEnv.FAILURE_PENALTY + value)


def crash_price(gammas: list[float], speed: float, fast: float, remaining: list[float]) -> None:
    for gamma in gammas:
        for metres in remaining:
            value = held_speed_value(speed, metres, gamma)
            print(
                f"gamma {gamma:g}, {metres:g} m to go: value at {speed:g} m/s {value:.1f}, at {fast:g} m/s "
                f"{held_speed_value(fast, metres, gamma):.1f}; the speed is worth a "
                f"{crash_break_even(speed, fast, metres, gamma):.2%} chance of a crash now"
            )


CLIMB_START_M = 10.0
"""Where :func:`climbs`' slopes start, m: after the 10 m of flat the library's incline has."""


def climb_profile(angle_deg: float, run_m: float, length: float = 100.0) -> TerrainProfile:
    """A straight climb at ``angle_deg`` for ``run_m`` m from 10 m on, as :func:`terrain.features`
    draws its climbs, to a plateau; the goal 10 m before the profile's end."""
    xs = np.linspace(0.0, length, int(length / 0.5) + 1)
    ys = climb_heights(xs, CLIMB_START_M, math.tan(math.radians(angle_deg)), run_m)
    return TerrainProfile(xs, ys, goal_x=length - 10.0, name=f"climb-{angle_deg:g}deg-{run_m:g}m")


def incline_going_on(angle_deg: float) -> TerrainProfile:
    """The library's :func:`incline` at ``angle_deg`` with its goal, 60 m, but its slope going on
    to 100 m: the same ground up to the goal, and no top in view ahead of it."""
    slope = incline(angle_deg, 100.0)
    return TerrainProfile(slope.x, slope.y, goal_x=incline(angle_deg).goal_x, name=f"incline:{angle_deg:g}-going-on")


def climbs(policy: str, angle_deg: float, runs_m: list[float]) -> None:
    profiles = [climb_profile(angle_deg, run) for run in runs_m] + [incline(angle_deg), incline_going_on(angle_deg)]
    for profile in profiles:
        ends = []
        for name in (policy, "dfs"):
            env = gym.make(ENV, **sensing_kwargs("HighSpeedTraverse-v0", name))
            result = run_episode(env, make_policy(name, env), 0, options={"terrain": profile})
            ends.append(f"{'success' if result.success else result.failure} (top speed {max(result.vx):.1f} m/s)")
        print(f"{profile.name}: {ends[0]}; DFS {ends[1]}")


def time_loss(folders: list[str], top: int) -> None:
    from rough_terrain_gym.agents.sweep import latest_records, read_results

    for folder in folders:
        crossed: dict[str, list[tuple[float, float]]] = {}
        for record in latest_records(read_results(folder)).values():
            if record["params"]["kind"] != "train" or record["status"] != "done":
                continue
            for episode in record["suites"]["traverse-test-v0"]["episodes"]:
                if episode["time_ratio_to_dfs"] is not None:
                    crossed.setdefault(episode["id"], []).append((episode["time_s"], episode["dfs_time_s"]))
        rows = []
        for profile, times in crossed.items():
            ours, dfs = np.array(times).T
            rows.append((float(np.sum(ours - dfs)), profile, len(times), float(ours.mean()), float(dfs[0])))
        rows.sort(reverse=True)
        print(f"{folder}: {sum(r[0] for r in rows):.1f} s over DFS's, summed over runs and profiles both cross")
        print("| profile | runs crossing | mean time (s) | DFS's (s) | ratio | s over DFS's, all runs |")
        print("|---|---|---|---|---|---|")
        for extra, profile, runs, ours_mean, dfs_time in rows[:top]:
            ratio = ours_mean / dfs_time
            print(f"| {profile} | {runs} | {ours_mean:.2f} | {dfs_time:.2f} | {ratio:.3f} | {extra:.1f} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("failures")
    p.add_argument("policy", help="ALGO:PATH (a trained bundle) or a reference's name")
    p.add_argument("--episode", action="append", required=True, help="a traverse-test-v0 episode id (repeatable)")
    p = sub.add_parser("features-dfs")
    p.add_argument("--profiles", type=int, default=15, help="profiles per difficulty (default 15)")
    p.add_argument("--generator", choices=["features", "ledges", "ledges_long_climbs"], default="features")
    p.add_argument("--big-ledges", type=int, default=0, help="N: DFS on the first N big ledges instead")
    p = sub.add_parser("torques")
    p.add_argument("policy", help="ALGO:PATH (a trained bundle) or a reference's name")
    p.add_argument("--episode", required=True, help="a traverse-test-v0 episode id")
    p = sub.add_parser("rough-train")
    p.add_argument("policy", help="ALGO:PATH (a trained bundle) or a reference's name")
    p.add_argument("--difficulty", type=float, default=0.3)
    p.add_argument("--profiles", type=int, default=12)
    p = sub.add_parser("fit")
    p.add_argument("policy", help="ppo:RUN/model.zip, a run that cloned DFS")
    p.add_argument("--samples", type=int, default=20_000)
    p.add_argument("--seed", type=int, default=7, help="the collection's seed (the runs' own are 0-4)")
    p = sub.add_parser("climbs")
    p.add_argument("policy", help="ALGO:PATH (a trained bundle) or a reference's name")
    p.add_argument("--angle", type=float, default=20.0, help="deg (default 20)")
    p.add_argument("--run", type=float, action="append", help="m of slope (repeatable; default 20, 30, 45, 60)")
    p = sub.add_parser("time-loss")
    p.add_argument("folders", nargs="+", help="sweep folders (rtg sweep --out)")
    p.add_argument("--top", type=int, default=12, help="profiles listed per folder (default 12)")
    p = sub.add_parser("crash-price")
    p.add_argument("--gamma", type=float, action="append", help="discount (repeatable; default 0.99 and 0.999)")
    p.add_argument("--speed", type=float, default=10.0, help="m/s (default 10)")
    p.add_argument("--fast", type=float, default=11.0, help="m/s (default 11)")
    p.add_argument("--remaining", type=float, action="append", help="m to the goal (repeatable; default 80 and 160)")
    args = parser.parse_args()
    if args.command == "crash-price":
        crash_price(args.gamma or [0.99, 0.999], args.speed, args.fast, args.remaining or [80.0, 160.0])
    elif args.command == "time-loss":
        time_loss(args.folders, args.top)
    elif args.command == "failures":
        failures(args.policy, args.episode)
    elif args.command == "torques":
        torques(args.policy, args.episode)
    elif args.command == "rough-train":
        rough_train(args.policy, args.difficulty, args.profiles)
    elif args.command == "climbs":
        climbs(args.policy, args.angle, args.run or [20.0, 30.0, 45.0, 60.0])
    elif args.command == "fit":
        fit(args.policy, args.samples, args.seed)
    elif args.big_ledges:
        big_ledges_dfs(args.big_ledges)
    else:
        features_dfs(args.profiles, args.generator)


if __name__ == "__main__":
    main()
