"""Does the SRR reward looking ahead? CG against a lookahead oracle on one env variant.

Issue 14 asks for an SRR variant where the thesis's per-step optimizer (CG) is not enough, and
asks to show the gap first: CG against an oracle that plans a few steps ahead on env copies.
This runs both on the same held-out terrains and prints one JSON line per episode and a summary:

    python scripts/srr-lookahead-gap.py '{"difficulty": 1.0, "shoulder_rate_deg_s": 1.5}' \
        --episodes 6 --horizon 5

The oracle is planners.oracle.SRROracle (a cross-entropy search per step over the joint targets,
each held for ``--horizon`` steps, scored by the env's own reward on deep copies), with CG's
action among its candidates at every step, so it can only confirm or beat CG's choice there.
Its episode is replayed from the reset to read its stability margins.
"""

from __future__ import annotations

import argparse
import json

import gymnasium as gym
import numpy as np

from rough_terrain_gym import envs
from rough_terrain_gym.planners.oracle import SRROracle
from rough_terrain_gym.planners.policies import CGReconfigPolicy


def _episode(env, seed, actions_from):
    """An episode from ``reset(seed=seed)``, actions from ``actions_from(obs, k)`` (None ends it):
    (return, smallest stability margin in deg, failure)."""
    obs, _info = env.reset(seed=seed)
    total, lowest, failure = 0.0, np.inf, None
    for k in range(10_000):
        action = actions_from(obs, k)
        if action is None:
            break
        obs, reward, terminated, truncated, info = env.step(action)
        total += float(reward)
        lowest = min(lowest, info["min_stability_deg"])
        if terminated or truncated:
            failure = info["failure"]
            break
    return total, lowest, failure


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("env_kwargs", help="JSON object of SRRReconfig-v0 keyword arguments (the variant)")
    parser.add_argument("--episodes", type=int, default=6)
    parser.add_argument("--horizon", type=int, default=5)
    parser.add_argument("--first-seed", type=int, default=1000, help="reset seed of the first episode")
    args = parser.parse_args()
    kwargs = {"reconfigure": "both", "terrain_split": "test", **json.loads(args.env_kwargs)}
    rows = []
    for episode in range(args.episodes):
        seed = args.first_seed + episode
        env = gym.make(envs.public_id("SRRReconfig-v0"), **kwargs)
        cg = CGReconfigPolicy.from_env(env)
        cg_return, cg_min, cg_failure = _episode(env, seed, lambda obs, _k, cg=cg: cg.predict(obs)[0])
        env.reset(seed=seed)
        plan = SRROracle(horizon=args.horizon, seed=episode).solve(env, guide=cg)

        def replay(_obs, k, actions=plan.actions):
            return np.asarray(actions[k], dtype=np.float32) if k < len(actions) else None

        or_return, or_min, or_failure = _episode(env, seed, replay)
        row = {
            "seed": seed,
            "cg": {"return": round(cg_return, 3), "min_margin_deg": round(cg_min, 3), "failure": cg_failure},
            "oracle": {"return": round(or_return, 3), "min_margin_deg": round(or_min, 3), "failure": or_failure},
        }
        rows.append(row)
        print(json.dumps(row), flush=True)
    summary = {"env_kwargs": kwargs, "episodes": len(rows), "horizon": args.horizon}
    for who in ("cg", "oracle"):
        summary[who] = {
            "tipovers": sum(r[who]["failure"] == "tipover" for r in rows),
            "failures": sum(r[who]["failure"] is not None for r in rows),
            "mean_min_margin_deg": round(float(np.mean([r[who]["min_margin_deg"] for r in rows])), 3),
            "mean_return": round(float(np.mean([r[who]["return"] for r in rows])), 3),
        }
    print(json.dumps({"summary": summary}), flush=True)


if __name__ == "__main__":
    main()
