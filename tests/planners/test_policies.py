"""Reference policies: the stable-baselines3 interface, and the thesis's results as thresholds."""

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
    shoulders_l, shoulders_r, _yaw, arm_shoulder, _elbow = case["cg_final_joints_deg"]
    assert min(shoulders_l, shoulders_r) > 67.5 + 15.0  # shoulders open
    assert arm_shoulder > 150.0  # upper arm laid back over the rear
