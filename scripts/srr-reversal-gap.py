"""Cross-slope reversals: does CG lose margin where a lookahead oracle would not? (issue 14)

    python scripts/srr-reversal-gap.py 35 0.2                  # CG and the fixed pose, 6 terrains
    python scripts/srr-reversal-gap.py 35 0.2 --oracle 3 6 5 2 # CG against the oracle: rates 3/6
                                                               # deg/s, horizon 5, 2 terrains
    python scripts/srr-reversal-gap.py 35 0.2 --oracle 3 6 8 4 --sequence  # the sequence oracle

A terrain (not a registered one: a Heightmap passed at reset) whose cross-slope flips between
+SLOPE and -SLOPE deg at random intervals of 0.8-1.6 m, each flip over TRANSITION m (less than
a wheelbase). The first form prints, at the default rates and at 1/2 and 1/4 of them, each
policy's (failures of 6, mean of the episodes' minimum margins in deg). The second runs
planners.oracle.SRROracle (a cross-entropy search over one joint target held for HORIZON
steps, scored on env copies by the env's reward, CG's action among its candidates) and CG on
the same terrains, and prints (failure, minimum margin in deg, return) for each; with
--sequence, planners.oracle.SRRSequenceOracle instead (one target a step over the horizon,
receding, CG's own rollout among its candidates).
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import rough_terrain_gym  # noqa: F401  (registers the ids)
from rough_terrain_gym.envs.srr.terrain import RESOLUTION, Heightmap, _grid, _smoothstep
from rough_terrain_gym.planners.oracle import SRROracle, SRRSequenceOracle
from rough_terrain_gym.planners.policies import CGReconfigPolicy, FixedConfigurationPolicy


def reversals(
    seed: int, slope_deg: float = 25.0, transition: float = 0.3, seg=(0.8, 1.6), length=10.0, lead_in: float = 0.0
):
    """The reversals terrain; with ``lead_in`` > 0 the first ``lead_in`` m are level and the
    first slope comes in over ``transition`` there (else the path starts on a slope, where the
    rover stands in its nominal pose before it can move a joint)."""
    rng = np.random.default_rng(seed)
    X, Y = _grid(length)
    xs = X[0]
    edges, x = [], 0.5 + lead_in
    while x < length:
        x += rng.uniform(*seg)
        edges.append(x)
    s = rng.choice([-1.0, 1.0])
    level = np.full(xs.shape, s * slope_deg)
    if lead_in > 0:
        level = s * slope_deg * _smoothstep((xs - (lead_in - transition / 2)) / transition)
    for e in edges:
        t = _smoothstep((xs - (e - transition / 2)) / transition)
        level = level + (-2 * s * slope_deg) * t
        s = -s
    h = np.tan(np.radians(level))[None, :] * Y
    return Heightmap(h, float(xs[0]), float(Y[0, 0]), RESOLUTION, name=f"reversals:{seed}")


def _make(shoulder: float, arm: float):
    return gym.make(
        "rough_terrain_gym:SRRReconfig-v0", reconfigure="both", shoulder_rate_deg_s=shoulder, arm_rate_deg_s=arm
    )


def _episode(env, terrain, seed, act):
    obs, _ = env.reset(seed=seed, options={"terrain": terrain})
    lowest, total, k, where = np.inf, 0.0, 0, 0
    while True:
        action = act(obs, k)
        k += 1
        if action is None:
            break
        obs, reward, terminated, truncated, info = env.step(action)
        total += float(reward)
        if info["min_stability_deg"] < lowest:
            lowest, where = info["min_stability_deg"], k
        if terminated or truncated:
            break
    return info["failure"], round(float(lowest), 2), round(total, 1), where


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("slope", type=float)
    parser.add_argument("transition", type=float)
    parser.add_argument("--oracle", type=float, nargs=4, metavar=("SHOULDER", "ARM", "HORIZON", "TERRAINS"))
    parser.add_argument("--lead-in", type=float, default=0.0, help="level metres before the first slope (default 0)")
    parser.add_argument(
        "--sequence", action="store_true", help="with --oracle: search per-step target sequences (SRRSequenceOracle)"
    )
    args = parser.parse_args()
    if args.oracle is None:
        for shoulder, arm in [(6, 12), (3, 6), (1.5, 3)]:
            env = _make(shoulder, arm)
            out = {}
            for name, make in (("cg", CGReconfigPolicy.from_env), ("fixed", FixedConfigurationPolicy.from_env)):
                policy = make(env)
                runs = [
                    _episode(
                        env,
                        reversals(k, args.slope, args.transition, lead_in=args.lead_in),
                        k,
                        lambda o, _k, p=policy: p.predict(o)[0],
                    )
                    for k in range(6)
                ]
                out[name] = (sum(r[0] is not None for r in runs), round(float(np.mean([r[1] for r in runs])), 2))
            print(args.slope, args.transition, shoulder, arm, out, flush=True)
        return
    shoulder, arm, horizon, count = args.oracle
    for k in range(int(count)):
        env = _make(shoulder, arm)
        terrain = reversals(k, args.slope, args.transition, lead_in=args.lead_in)
        cg = CGReconfigPolicy.from_env(env)
        env.reset(seed=k, options={"terrain": terrain})
        oracle = SRRSequenceOracle if args.sequence else SRROracle
        plan = oracle(horizon=int(horizon), seed=k).solve(env, guide=cg)
        actions = [np.asarray(a, np.float32) for a in plan.actions]
        result = {
            "cg": _episode(env, terrain, k, lambda o, _k, p=cg: p.predict(o)[0]),
            "oracle": _episode(env, terrain, k, lambda _o, i, a=actions: a[i] if i < len(a) else None),
        }
        print(args.slope, args.transition, shoulder, arm, horizon, k, result, flush=True)


if __name__ == "__main__":
    main()
