"""``JointDeltaAction``: a move of ``a`` rate steps lands the joint exactly there, the env's
rate limits and joint limits still bind, and the MDP is the plain env's."""

import gymnasium as gym
import numpy as np
import pytest

from rough_terrain_gym.envs.srr.env import OBS_JOINTS
from rough_terrain_gym.envs.srr.rover import MODES
from rough_terrain_gym.envs.srr.wrappers import DeltaMap, JointDeltaAction

ENV_ID = "rough_terrain_gym:SRRReconfig-v0"


def make(**kwargs):
    return JointDeltaAction(gym.make(ENV_ID, **kwargs))


@pytest.mark.parametrize("mode", sorted(MODES))
def test_zero_holds_the_pose_and_one_moves_each_joint_by_its_rate_step(mode):
    env = make(reconfigure=mode, terrain="flat")
    env.reset(seed=0)
    base = env.unwrapped
    active = base.active
    before = base.joints.copy()
    env.step(np.zeros(active.size, dtype=np.float32))
    np.testing.assert_allclose(base.joints, before, atol=1e-6)  # float32 observation of the joints
    signs = np.where(np.arange(active.size) % 2 == 0, 1.0, -1.0).astype(np.float32)
    env.step(0.5 * signs)
    moved = base.joints - before
    np.testing.assert_allclose(moved[active], 0.5 * signs * base.max_step[active], atol=1e-6)
    held = np.setdiff1d(np.arange(5), active)
    np.testing.assert_allclose(moved[held], 0.0, atol=1e-6)


def test_a_move_past_the_rate_step_is_the_rate_step_and_limits_still_bind():
    env = make(terrain="flat")
    env.reset(seed=1)
    base = env.unwrapped
    start = base.joints.copy()
    env.step(np.full(5, 7.0, dtype=np.float32))  # clipped to +1 rate step, as the env clips a target
    want = np.minimum(start + base.max_step, base.params.joint_upper)  # the arm shoulder: 12 deg from its top
    np.testing.assert_allclose(base.joints, want, atol=1e-6)
    for _ in range(20):
        env.step(np.ones(5, dtype=np.float32))
    np.testing.assert_allclose(base.joints, base.params.joint_upper, atol=1e-6)


def test_the_mdp_is_the_plain_envs_given_the_mapped_actions():
    """Same observations, rewards, ends and infos as the plain env stepped with the targets the
    map gives: the wrapper changes the policy's coordinates only."""
    wrapped, plain = make(), gym.make(ENV_ID)
    rng = np.random.default_rng(3)
    obs_w, _ = wrapped.reset(seed=5)
    obs_p, _ = plain.reset(seed=5)
    delta_map = DeltaMap.from_env(plain)
    for _ in range(100):
        delta = rng.uniform(-1.0, 1.0, 5).astype(np.float32)
        target = delta_map.targets(obs_p, delta)
        obs_w, r_w, term_w, trunc_w, info_w = wrapped.step(delta)
        obs_p, r_p, term_p, trunc_p, info_p = plain.step(target)
        np.testing.assert_array_equal(obs_w, obs_p)
        assert (r_w, term_w, trunc_w) == (r_p, term_p, trunc_p)
        assert info_w["failure"] == info_p["failure"]
        if term_w or trunc_w:
            break


def test_the_map_reads_joints_from_the_observation_batched():
    env = gym.make(ENV_ID, reconfigure="arm")
    delta_map = DeltaMap.from_env(env)
    obs = np.zeros((3, 31), dtype=np.float32)
    obs[:, OBS_JOINTS] = np.radians([67.5, 67.5, 0.0, 57.0, 90.0])
    out = delta_map.targets(obs, np.array([[0, 0, 0], [1, 0, 0], [0, -1, 0]], dtype=np.float32))
    assert out.shape == (3, 3) and out.dtype == np.float32
    centre, half = delta_map.centre, delta_map.half
    np.testing.assert_allclose(out[0], (obs[0, 5:8] - centre) / half, atol=1e-6)
    assert out[1, 0] - out[0, 0] == pytest.approx(delta_map.max_step[0] / half[0], abs=1e-6)
    assert out[2, 1] - out[0, 1] == pytest.approx(-delta_map.max_step[1] / half[1], abs=1e-6)


@pytest.mark.parametrize("action", [np.full(5, np.nan), np.zeros(4), np.full(5, np.inf)])
def test_a_bad_move_is_refused_by_name(action):
    env = make()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action must"):
        env.step(action)


def test_step_before_reset_is_refused():
    with pytest.raises(RuntimeError, match="reset"):
        make().step(np.zeros(5, dtype=np.float32))
