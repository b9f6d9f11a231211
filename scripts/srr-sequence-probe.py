"""Does CG tip when the joints are slow? CG and the fixed pose on 20 held-out terrains at
difficulty 1.0, at the default rates and at 1/4, 1/8 and 1/20 of them.

    python scripts/srr-sequence-probe.py

Prints, per setting, each policy's (tipovers of 20, mean of the episodes' minimum margins in deg).
A variant in which sequence matters needs CG to tip or lose margin where a policy that reads
the terrain ahead need not (issue 14); this measures whether slower joints alone give one.
"""

import gymnasium as gym
import numpy as np

import rough_terrain_gym  # noqa: F401  (registers the ids)
from rough_terrain_gym.planners.policies import CGReconfigPolicy, FixedConfigurationPolicy

for difficulty, shoulder, arm in [(1.0, 6, 12), (1.0, 1.5, 3), (1.0, 0.75, 1.5), (1.0, 0.3, 0.6)]:
    env = gym.make(
        "rough_terrain_gym:SRRReconfig-v0",
        difficulty=difficulty,
        shoulder_rate_deg_s=shoulder,
        arm_rate_deg_s=arm,
        terrain_split="test",
    )
    scores = {}
    for name, policy in (("cg", CGReconfigPolicy.from_env(env)), ("fixed", FixedConfigurationPolicy.from_env(env))):
        tips, minima = 0, []
        for seed in range(20):
            obs, info = env.reset(seed=seed)
            lowest = np.inf
            while True:
                action, _ = policy.predict(obs)
                obs, _, terminated, truncated, info = env.step(action)
                lowest = min(lowest, info["min_stability_deg"])
                if terminated or truncated:
                    break
            tips += info["failure"] is not None
            minima.append(lowest)
        scores[name] = (tips, round(float(np.mean(minima)), 2))
    print(f"difficulty {difficulty}, rates {shoulder}/{arm} deg/s: {scores}", flush=True)
