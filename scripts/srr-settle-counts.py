"""Count the settle's work per env step: rim evaluations (Newton's) and bilinear rim lookups,
with and without their own sine and cosine. The kernels run as Python (NUMBA_DISABLE_JIT), so
this is slow (about a minute) but exact:

    python scripts/srr-settle-counts.py [--envs 16] [--steps 40]

Random actions on the native vector env, resets included, as ``rtg bench reconfig`` steps it.
"""

import os

os.environ["NUMBA_DISABLE_JIT"] = "1"  # before numba is imported: count calls of the Python functions

import argparse  # noqa: E402
import collections  # noqa: E402

import gymnasium as gym  # noqa: E402

from rough_terrain_gym import envs  # noqa: E402
from rough_terrain_gym.envs.srr import settle  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--envs", type=int, default=16)
    parser.add_argument("--steps", type=int, default=40)
    args = parser.parse_args()
    counts: collections.Counter[str] = collections.Counter()

    def counting(name, function):
        def wrapper(*a):
            counts[name] += 1
            return function(*a)

        return wrapper

    # Module globals: in Python mode each kernel looks its callees up here at every call.
    settle._residuals = counting("residuals", settle._residuals)
    settle._rim_point_gap = counting("own", settle._rim_point_gap)
    if hasattr(settle, "_rim_point_gap_at"):  # code before the tables (90b1847) has none
        settle._rim_point_gap_at = counting("at", settle._rim_point_gap_at)

    vec = gym.make_vec(envs.public_id("SRRReconfig-v0"), num_envs=args.envs, vectorization_mode="vector_entry_point")
    vec.reset(seed=0)
    vec.action_space.seed(0)
    counts.clear()  # the first placement's settles are not steps
    for _ in range(args.steps):
        vec.step(vec.action_space.sample())
    env_steps = args.envs * args.steps
    own = counts["own"]
    lookups = counts["at"] or own  # a lookup with its own sine and cosine goes through _rim_point_gap_at too
    per_rim = lookups / max(4 * counts["residuals"], 1)
    print(f"rim evaluations (four rims each, Newton's): {counts['residuals'] / env_steps:.2f} per env step")
    print(f"rim lookups: {lookups / env_steps:.1f} per env step, {per_rim:.1f} a rim")
    tabulated = (lookups - own) / env_steps
    print(f"  at tabulated angles: {tabulated:.1f}; with their own sine and cosine: {own / env_steps:.1f}")


if __name__ == "__main__":
    main()
