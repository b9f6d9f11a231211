"""Evaluation statistics and per-episode planning."""

import gymnasium as gym
import numpy as np
import pytest

from rough_terrain_gym import envs  # noqa: F401
from rough_terrain_gym.agents.evaluation import interval_stats, make_policy, run_episode
from rough_terrain_gym.planners.traverse_policies import DFSReplayPolicy


def test_interquartile_mean_is_the_mean_of_the_middle_half():
    st = interval_stats([1, 2, 3, 4, 5, 6, 7, 100])
    assert st["iqm"] == pytest.approx(4.5)  # 3, 4, 5, 6: the outlier does not move it
    assert st["mean"] == pytest.approx(16.0)
    assert st["n"] == 8


def test_bootstrap_interval_brackets_the_mean_and_shrinks_with_more_data():
    rng = np.random.default_rng(1)
    small = interval_stats(rng.normal(10.0, 2.0, size=10))
    large = interval_stats(rng.normal(10.0, 2.0, size=1000))
    for st in (small, large):
        assert st["ci95_low"] <= st["mean"] <= st["ci95_high"]
    assert large["ci95_high"] - large["ci95_low"] < 0.4 * (small["ci95_high"] - small["ci95_low"])
    # A 95 % interval of the mean of N(10, 2) with 1000 samples is about 10 +- 0.12.
    assert large["ci95_low"] < 10.0 < large["ci95_high"]
    assert large["ci95_high"] - large["ci95_low"] == pytest.approx(2 * 1.96 * 2.0 / np.sqrt(1000), rel=0.2)


def test_constant_data_has_a_point_interval_and_empty_data_has_none():
    st = interval_stats([3.0] * 5)
    assert st["ci95_low"] == st["ci95_high"] == st["mean"] == st["iqm"] == 3.0
    assert interval_stats([])["mean"] is None


def test_planning_policies_plan_for_each_episodes_own_terrain():
    env = gym.make("HighSpeedTraverse-v0", terrain="rough", difficulty=0.3, terrain_split="test")
    policy = make_policy("dfs", env)
    profiles = []
    for seed in (0, 1):
        run_episode(env, policy, seed)
        env.reset(seed=seed)
        fresh = DFSReplayPolicy.plan_for(env)
        np.testing.assert_array_equal(policy.current.torques, fresh.torques)
        profiles.append(env.unwrapped.profile.name)
    assert profiles[0] != profiles[1]


def test_dfs_replays_exactly_at_the_envs_own_control_rate():
    """The plan is made with the env's control interval (25 physics steps at 20 Hz), so the
    replay reaches the goal the planner predicted, in the time it predicted."""
    env = gym.make("HighSpeedTraverse-v0", terrain="rough", difficulty=0.3, terrain_split="test")
    policy = make_policy("dfs", env)
    result = run_episode(env, policy, 4)
    assert result.success


class _ConstantMoves:
    """Every step the same joint moves, in rate steps (through ``JointDeltaAction``)."""

    def __init__(self, fraction: float) -> None:
        self.fraction = fraction

    def predict(self, obs, deterministic=True):
        return np.full(5, self.fraction, dtype=np.float32), None


def test_joint_change_is_the_joints_motion_in_degrees():
    """Holding the joints moves nothing; half a rate step on every joint moves each by half its
    rate limit times the step's 1.67 s, and the metric is the mean over the five joints."""
    from rough_terrain_gym.envs.srr.wrappers import JointDeltaAction

    env = JointDeltaAction(gym.make("rough_terrain_gym:SRRReconfig-v0", reconfigure="both"))
    held = run_episode(env, _ConstantMoves(0.0), seed=3)
    assert held.joint_change_deg and max(held.joint_change_deg) < 1e-4
    moved = run_episode(env, _ConstantMoves(0.5), seed=3)
    step_s = 0.10 / 0.06  # 10 cm at 6 cm/s
    rates_deg_s = np.array([6.0, 6.0, 12.0, 12.0, 12.0])  # the env's default shoulder and arm rates
    assert moved.joint_change_deg[0] == pytest.approx(float(np.mean(0.5 * rates_deg_s * step_s)), abs=1e-4)


# ---------------------------------------------------------------------- sensing kwargs follow the policy
def _lookahead_run(tmp_path, lookahead_m):
    import yaml

    from rough_terrain_gym.agents.training import train

    config = tmp_path / "ppo.yml"
    config.write_text(
        yaml.safe_dump(
            {
                "HighSpeedTraverse-v0": {
                    "policy": "MlpPolicy", "n_envs": 1, "n_timesteps": 64, "n_steps": 32, "batch_size": 32,
                    "n_epochs": 1, "policy_kwargs": {"net_arch": [8]},
                },
                "rtg": {"HighSpeedTraverse-v0": {"env_kwargs": {"terrain": "flat", "lookahead_m": lookahead_m}}},
            }
        )
    )  # fmt: skip
    return train("HighSpeedTraverse-v0", config_path=config, out=tmp_path / "runs", progress=False).run_dir


def test_a_policy_trained_on_a_longer_lookahead_is_evaluated_on_it(tmp_path):
    import dataclasses

    from rough_terrain_gym.agents.evaluation import evaluate, sensing_kwargs
    from rough_terrain_gym.agents.suites import load_suite, run_suite
    from rough_terrain_gym.agents.training import load_agent

    run = _lookahead_run(tmp_path, 15)
    assert sensing_kwargs("HighSpeedTraverse-v0", f"ppo:{run}") == {"lookahead_m": 15}
    assert sensing_kwargs("HighSpeedTraverse-v0", load_agent(run)) == {"lookahead_m": 15}
    assert sensing_kwargs("HighSpeedTraverse-v0", "full_throttle") == {}
    assert sensing_kwargs("HighSpeedTraverse-v0", "ppo") == {}  # the shipped model sees 10 m
    report = evaluate("HighSpeedTraverse-v0", [f"ppo:{run}", "full_throttle"], 1, 0, {"terrain": "flat"})
    assert set(report["policies"]) == {f"ppo:{run}", "full_throttle"}
    suite = load_suite("traverse-test-v0")
    short = dataclasses.replace(suite, episodes=suite.episodes[:1])
    (by_name,) = run_suite(short, f"ppo:{run}")
    (by_agent,) = run_suite(short, load_agent(run))
    assert by_name == by_agent


def test_the_lookahead_changes_what_is_seen_and_nothing_else():
    """The same actions give the same motion, rewards and ends at any lookahead and spacing;
    the samples a metre apart are the same wherever both observations have them."""
    import gymnasium as gym

    from rough_terrain_gym.envs.traverse.env import OBS_LOOKAHEAD_START

    traces, metres = {}, {}
    for lookahead_m, spacing in ((10, 1.0), (40, 1.0), (10, 0.25)):
        env = gym.make(
            "rough_terrain_gym:HighSpeedTraverse-v0",
            terrain="hill_ditch",
            lookahead_m=lookahead_m,
            lookahead_spacing_m=spacing,
        )
        obs, _ = env.reset(seed=3)
        steps, ahead = [], []
        for _ in range(400):
            obs, reward, terminated, truncated, info = env.step(np.ones(1, np.float32))
            steps.append(np.concatenate([obs[:OBS_LOOKAHEAD_START], [reward, terminated, info["x"]]]))
            per_metre = round(1.0 / spacing)
            ahead.append(obs[OBS_LOOKAHEAD_START + per_metre - 1 :: per_metre][:10])  # 1, 2, ..., 10 m
            if terminated or truncated:
                break
        traces[lookahead_m, spacing], metres[lookahead_m, spacing] = np.array(steps), np.array(ahead)
    for other in ((40, 1.0), (10, 0.25)):
        np.testing.assert_array_equal(traces[10, 1.0], traces[other])
        np.testing.assert_array_equal(metres[10, 1.0], metres[other])
