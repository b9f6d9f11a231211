"""Record SRRReconfig-v0 trajectories, or compare two recordings bit for bit: the check that a
speed-up changed no physics.

    python scripts/srr-trajectories.py record new.npz [--steps 400]
    python scripts/srr-trajectories.py compare old.npz new.npz

Eight kwarg sets (difficulties 0, 0.7, 0.9 and 1, the three scenarios, shoulders only, both
seed splits), random actions from a fixed seed, resets included. Each step records the
observation, reward, terminated, truncated and the simulation's settled pose, contacts,
stability and contact angles, attitude and CoM, all as float64. To record an older commit's
code, run this file with that commit's package ahead of the installed one on PYTHONPATH (as
scripts/bench-side-by-side.sh lays it out).
"""

import argparse
import sys

import gymnasium as gym
import numpy as np

from rough_terrain_gym import envs

KWARG_SETS = [
    {},
    {"difficulty": 1.0},
    {"difficulty": 0.0},
    {"terrain": "hillside"},
    {"terrain": "ditch_hill"},
    {"terrain": "forward_descent"},
    {"reconfigure": "shoulders"},
    {"difficulty": 0.9, "terrain_split": "test"},
]


def record(path: str, steps: int) -> None:
    out = {}
    for n, kwargs in enumerate(KWARG_SETS):
        env = gym.make(envs.public_id("SRRReconfig-v0"), **kwargs)
        env.action_space.seed(n)
        env.reset(seed=100 + n)
        rows = []
        for _ in range(steps):
            obs, reward, terminated, truncated, _info = env.step(env.action_space.sample())
            sim = env.unwrapped.sim
            state = (sim.pose[0], sim.contacts[0].ravel(), sim.stability_angles[0], sim.contact_angles[0])
            rows.append(
                np.concatenate([obs, [reward, terminated, truncated], *state, sim.rotation[0].ravel(), sim.com[0]])
            )
            if terminated or truncated:
                env.reset()
        out[f"set{n}"] = np.array(rows, dtype=np.float64)
    np.savez(path, **out)


def compare(old: str, new: str) -> int:
    a, b = np.load(old), np.load(new)
    same = sorted(a.files) == sorted(b.files)
    for key in a.files:
        equal = key in b.files and a[key].shape == b[key].shape and np.array_equal(a[key], b[key], equal_nan=True)
        print(f"{key} {KWARG_SETS[int(key[3:])]}: {'identical' if equal else 'DIFFERENT'}")
        same = same and equal
    return 0 if same else 1


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    rec = sub.add_parser("record")
    rec.add_argument("path")
    rec.add_argument("--steps", type=int, default=400)
    cmp = sub.add_parser("compare")
    cmp.add_argument("old")
    cmp.add_argument("new")
    args = parser.parse_args()
    if args.command == "record":
        record(args.path, args.steps)
    else:
        sys.exit(compare(args.old, args.new))


if __name__ == "__main__":
    main()
