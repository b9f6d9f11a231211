"""Reference policies: the stable-baselines3 interface, and the thesis's results as thresholds."""

import math

import gymnasium as gym
import numpy as np
import pytest

from rough_terrain_gym.agents.reproduce import reproduce_srr
from rough_terrain_gym.envs.srr.env import joints_to_action
from rough_terrain_gym.planners import CGReconfigPolicy, FixedConfigurationPolicy


def test_predict_interface_single_and_batched():
    env = gym.make("rough_terrain_gym:SRRReconfig-v0")
    obs, _ = env.reset(seed=0)
    for policy in (FixedConfigurationPolicy.from_env(env), CGReconfigPolicy.from_env(env)):
        action, state = policy.predict(obs, deterministic=True)
        assert state is None and action.shape == (5,) and action.dtype == np.float32
        assert env.action_space.contains(action)
        batch, _ = policy.predict(np.stack([obs, obs]))
        assert batch.shape == (2, 5)
        np.testing.assert_allclose(batch[0], action, atol=1e-7)


def test_fixed_policy_holds_the_nominal_joints():
    env = gym.make("rough_terrain_gym:SRRReconfig-v0", terrain="hillside")
    policy = FixedConfigurationPolicy.from_env(env)
    obs, _ = env.reset(seed=0)
    for _ in range(20):
        obs, *_rest, info = env.step(policy.predict(obs)[0])
    np.testing.assert_allclose(info["joints"], env.unwrapped.params.joint_nominal, atol=1e-6)
    np.testing.assert_allclose(
        policy.action, joints_to_action(env.unwrapped.params, "both", env.unwrapped.params.joint_nominal)
    )


@pytest.fixture(scope="module")
def reproduction():
    return reproduce_srr(episodes=10)["cases"]


def test_cg_beats_fixed_on_the_hillside_as_in_fig_17(reproduction):
    """Thesis §2.7: +37.1 % average stability; minimum 12.5 deg against 1.1 deg; no tipovers."""
    case = reproduction["hillside, shoulders+arm"]
    assert case["gain_percent"] >= 30.0
    assert case["cg"]["min_stability_deg"] >= 2.0 * case["fixed"]["min_stability_deg"]
    assert case["cg"]["min_stability_deg"] >= 10.0
    assert case["cg"]["tipovers"] == 0 and case["cg"]["failures"] == 0


def test_arm_only_reconfiguration_also_helps_as_in_fig_18(reproduction):
    """Thesis §2.7: arm only, +21.1 %; minimum 11.5 deg against 2.5 deg."""
    case = reproduction["hillside, arm only"]
    assert case["gain_percent"] >= 15.0
    assert case["cg"]["min_stability_deg"] >= case["fixed"]["min_stability_deg"] + 4.0
    assert case["cg"]["tipovers"] == 0


def test_cg_beats_fixed_on_held_out_rough_terrain(reproduction):
    case = reproduction["rough (held out), shoulders+arm"]
    assert case["gain_percent"] >= 20.0
    assert case["cg"]["min_stability_deg"] >= 2.0 * case["fixed"]["min_stability_deg"]
    assert case["cg"]["tipovers"] == 0 and case["cg"]["failures"] == 0


def test_forward_descent_fixed_tips_cg_survives_open_and_arm_back_as_in_fig_19(reproduction):
    case = reproduction["forward descent, shoulders+arm"]
    assert case["fixed"]["tipovers"] == 1
    assert case["cg"]["failures"] == 0
    shoulders_l, shoulders_r, yaw, arm_shoulder, elbow = case["cg_final_joints_deg"]
    assert min(shoulders_l, shoulders_r) > 67.5 + 15.0  # shoulders open
    # Appendix B's angles: the forearm's elevation is shoulder - 0.212 rad + elbow - 90 deg.
    forearm = arm_shoulder - math.degrees(0.212) + elbow - 90.0
    assert math.cos(math.radians(yaw)) * math.cos(math.radians(forearm)) < -0.5  # forearm reaching back over the rear


def test_dfs_replay_applies_the_plans_flight_rule():
    """On the ground, the level of the segment under the CoM; with both wheels off the ground, the
    bearing-cancelling torque (``"thesis"``) or the larger of it and the level (``"level"``: full
    torque spins the wheels up for the landing, while a brake would only pitch the nose down)."""
    from rough_terrain_gym.envs.traverse.env import (
        OBS_CONTACT,
        OBS_GOAL_DISTANCE,
        OBS_PITCH_RATE,
        OBS_SIZE,
        OBS_WHEEL_SPIN,
    )
    from rough_terrain_gym.planners.dfs import flight_action
    from rough_terrain_gym.planners.traverse_policies import DFSReplayPolicy

    max_torque, damping = 2000.0, 5.0
    levels = np.array([0.75, -1.0]) * max_torque  # drive on 0-10 m, full brake on 10-20 m

    def replay(rule):
        return DFSReplayPolicy(np.array([0.0, 10.0, 20.0]), levels, 20.0, max_torque, damping, rule)

    obs = np.zeros(OBS_SIZE, dtype=np.float32)
    obs[OBS_GOAL_DISTANCE] = 15.0  # x = 5 m
    obs[OBS_WHEEL_SPIN] = (40.0, 40.0)
    obs[OBS_PITCH_RATE] = 0.5
    cancelling = flight_action(np.float32(40.0), np.float32(40.0), np.float32(0.5), damping, max_torque)
    assert -1.0 < cancelling < 0.0
    obs[OBS_CONTACT] = (1.0, 0.0)  # one wheel down: not in flight
    for rule in ("thesis", "level"):
        assert replay(rule).predict(obs)[0][0] == np.float32(0.75)
    obs[OBS_CONTACT] = 0.0
    assert replay("thesis").predict(obs)[0][0] == cancelling
    assert replay("level").predict(obs)[0][0] == np.float32(0.75)
    obs[OBS_GOAL_DISTANCE] = 5.0  # x = 15 m, under the full brake
    assert replay("level").predict(obs)[0][0] == cancelling
    batch, _ = replay("level").predict(np.stack([obs, obs]))
    assert batch.shape == (2, 1) and batch.dtype == np.float32 and np.all(batch == cancelling)
