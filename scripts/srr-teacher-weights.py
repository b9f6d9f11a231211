"""Which weights of eq 12 make a better CG teacher for the SRR clone? (issue 14)

CG minimizes the thesis's index, which prices the joints' clearance from their nominal pose as
well as stability, so a clone of CG ties CG's mean stability. This runs CG with other weights
(pretrain.reference_weights, agents/imitation.py) on training terrains of the default task,
never the suite's, and prints each teacher's return, mean stability, mean of the episodes'
minimum margins and mean joint change per step as percentages of CG's, one JSON line each:

    python scripts/srr-teacher-weights.py --episodes 60 --grid 1:1 0.9:1 0.8:1.1 0.8:1.5 0.9:1.5

A grid entry ``S:A`` scales the shoulders' clearance weight (K_5, K_6) by S and the arm's by A.
Each teacher is scored by the env's own reward, which keeps the rover's weights.
"""

from __future__ import annotations

import argparse
import json

import gymnasium as gym
import numpy as np

from rough_terrain_gym import envs
from rough_terrain_gym.agents.evaluation import run_episode
from rough_terrain_gym.agents.imitation import reference_policy

FIRST_SEED = 1000
"""Training terrains: reset seeds from here on (the suite's are drawn from the test split)."""


def _scale(text: str) -> tuple[float, float]:
    shoulder, arm = text.split(":")
    return float(shoulder), float(arm)


def teacher_scores(shoulder: float, arm: float, episodes: int, env_kwargs: dict) -> dict[str, float]:
    env = gym.make(envs.public_id("SRRReconfig-v0"), **env_kwargs)
    try:
        params = env.unwrapped.params
        weights = {"shoulder_weight": params.shoulder_weight * shoulder, "arm_weight": params.arm_weight * arm}
        teacher = reference_policy({"reference": "cg", "reference_weights": weights}, env)
        results = [run_episode(env, teacher, FIRST_SEED + k) for k in range(episodes)]
    finally:
        env.close()
    return {
        "return": float(np.mean([r.episode_return for r in results])),
        "mean_stability_deg": float(np.mean([np.mean(r.min_stability_deg) for r in results])),
        "episode_min_stability_deg": float(np.mean([min(r.min_stability_deg) for r in results])),
        "mean_joint_change_deg": float(np.mean([np.mean(r.joint_change_deg) for r in results])),
        "tipovers": sum(r.failure == "tipover" for r in results),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=60)
    parser.add_argument("--grid", nargs="+", type=_scale, default=[(1.0, 1.0), (0.9, 1.5), (0.8, 1.5)])
    parser.add_argument("--env-kwargs", type=json.loads, default={"reconfigure": "both"})
    args = parser.parse_args()
    cg = teacher_scores(1.0, 1.0, args.episodes, args.env_kwargs)
    print(json.dumps({"teacher": "cg", **cg}))
    for shoulder, arm in args.grid:
        scores = teacher_scores(shoulder, arm, args.episodes, args.env_kwargs)
        share = {f"{k}_pct_of_cg": round(100 * v / cg[k], 2) for k, v in scores.items() if k != "tipovers"}
        print(json.dumps({"shoulder_scale": shoulder, "arm_scale": arm, "tipovers": scores["tipovers"], **share}))


if __name__ == "__main__":
    main()
