"""The gap on issue 14's task where sequence matters: CG against a lookahead oracle on held-out
cross-slope reversals (``terrain="reversals"``) with slow joints.

    python scripts/srr-sequence-gap.py --episodes 6 --json docs/srr-reversals/gap.json

Each episode is ``reset(seed=k)`` of ``SRRReconfig-v0`` with ``terrain="reversals"``,
``terrain_split="test"`` and the rates given (default a quarter of the env's: 1.5 and 3 deg/s).
Each policy drives the same episodes: CG (the thesis's per-step optimizer), the fixed nominal
pose, and planners.oracle.SRRSequenceOracle (a receding-horizon cross-entropy search over one
joint target a step for HORIZON steps, on env copies, scored by the env's reward, CG's own
rollout among its candidates). Prints and writes, per policy and episode: the failure, the
episode's minimum stability margin (deg, the last step's if it tipped), the return and length.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import rough_terrain_gym  # noqa: F401  (registers the ids)
from rough_terrain_gym.agents.evaluation import make_policy, run_episode
from rough_terrain_gym.planners.oracle import ReplayActions, SRRSequenceOracle


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=6)
    parser.add_argument("--shoulder-rate", type=float, default=1.5, help="deg/s (default 1.5)")
    parser.add_argument("--arm-rate", type=float, default=3.0, help="deg/s (default 3)")
    parser.add_argument("--horizon", type=int, default=8, help="the oracle's steps ahead (default 8)")
    parser.add_argument("--json", type=Path, help="write the results here")
    args = parser.parse_args()
    kwargs = {
        "reconfigure": "both",
        "terrain": "reversals",
        "terrain_split": "test",
        "shoulder_rate_deg_s": args.shoulder_rate,
        "arm_rate_deg_s": args.arm_rate,
    }
    env = gym.make("rough_terrain_gym:SRRReconfig-v0", **kwargs)
    rows: dict[str, list[dict]] = {"cg": [], "fixed": [], "oracle": []}
    for k in range(args.episodes):
        for name in ("cg", "fixed"):
            rows[name].append(_row(run_episode(env, make_policy(name, env), k)))
        env.reset(seed=k)
        start = time.perf_counter()
        plan = SRRSequenceOracle(horizon=args.horizon, seed=k).solve(env, guide=make_policy("cg", env))
        replayed = run_episode(env, ReplayActions(plan.actions), k)
        rows["oracle"].append({**_row(replayed), "search_s": round(time.perf_counter() - start, 1)})
        print(k, {name: rows[name][-1] for name in rows}, flush=True)
    summary = {
        name: {
            "failures": sum(r["failure"] is not None for r in runs),
            "mean_min_stability_deg": round(float(np.mean([r["min_stability_deg"] for r in runs])), 3),
            "mean_return": round(float(np.mean([r["return"] for r in runs])), 2),
        }
        for name, runs in rows.items()
    }
    print(json.dumps(summary))
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        record = {"env_kwargs": kwargs, "horizon": args.horizon, "summary": summary, "episodes": rows}
        args.json.write_text(json.dumps(record, indent=2) + "\n")


def _row(result) -> dict:
    return {
        "failure": result.failure,
        "min_stability_deg": round(float(min(result.min_stability_deg)), 3),
        "return": round(float(result.episode_return), 2),
        "length": result.length,
    }


if __name__ == "__main__":
    main()
