"""A config's ``env_wrapper`` in rtg's training: the vector form over the native vector env steps
as the per-env wrapper over DummyVecEnv, and only listed wrappers are taken."""

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv

from rough_terrain_gym.agents.training import make_vec_env
from rough_terrain_gym.agents.vec_wrappers import JointDeltaVecEnv
from rough_terrain_gym.agents.wrappers import ENV_WRAPPERS, check_env_wrapper
from rough_terrain_gym.envs.srr.wrappers import JOINT_DELTA_WRAPPER, JointDeltaAction

ENV_ID = "rough_terrain_gym:SRRReconfig-v0"


@pytest.mark.parametrize("vec_env", ["dummy", "native"])
def test_the_vector_form_steps_as_the_wrapper_on_each_env(vec_env):
    """Same observations, rewards and dones over episodes that end (moves at random tip the
    rover within tens of steps at difficulty 0.7), so the move after a reset is applied to the
    next episode's first observation."""
    n, seed = 3, 4
    ours = make_vec_env("SRRReconfig-v0", n, seed, {}, vec_env, env_wrapper=JOINT_DELTA_WRAPPER)
    assert isinstance(ours, JointDeltaVecEnv)
    theirs = DummyVecEnv([lambda: JointDeltaAction(Monitor(gym.make(ENV_ID))) for _ in range(n)])
    theirs.seed(seed)
    np.testing.assert_array_equal(ours.reset(), theirs.reset())
    rng = np.random.default_rng(0)
    ended = 0
    for _ in range(150):
        moves = rng.uniform(-1.0, 1.0, (n, 5)).astype(np.float32)
        obs, rewards, dones, _ = ours.step(moves)
        want_obs, want_rewards, want_dones, _ = theirs.step(moves)
        np.testing.assert_array_equal(obs, want_obs)
        np.testing.assert_array_equal(rewards, want_rewards)
        np.testing.assert_array_equal(dones, want_dones)
        ended += int(dones.sum())
    assert ended >= n


def test_a_non_finite_move_is_refused_by_name():
    venv = make_vec_env("SRRReconfig-v0", 2, 0, {}, "native", env_wrapper=JOINT_DELTA_WRAPPER)
    venv.reset()
    with pytest.raises(ValueError, match="actions must be finite"):
        venv.step(np.full((2, 5), np.nan, dtype=np.float32))


@pytest.mark.parametrize("shape", [(5,), (2, 1), (1, 5), (2, 4)])
def test_moves_of_the_wrong_shape_are_refused_not_broadcast(shape):
    venv = make_vec_env("SRRReconfig-v0", 2, 0, {}, "native", env_wrapper=JOINT_DELTA_WRAPPER)
    venv.reset()
    with pytest.raises(ValueError, match=r"actions must have shape \(2, 5\)"):
        venv.step(np.zeros(shape, dtype=np.float32))


def test_the_package_prefix_is_taken_as_elsewhere():
    check_env_wrapper(ENV_ID, JOINT_DELTA_WRAPPER)
    with pytest.raises(ValueError, match="wraps only SRRReconfig-v0"):
        check_env_wrapper("rough_terrain_gym:HighSpeedTraverse-v0", JOINT_DELTA_WRAPPER)


@pytest.mark.parametrize(
    ("env_id", "value", "message"),
    [
        ("SRRReconfig-v0", "os.system", "env_wrapper must be one of"),
        ("SRRReconfig-v0", ["a"], "env_wrapper must be one of"),
        ("HighSpeedTraverse-v0", JOINT_DELTA_WRAPPER, "wraps only SRRReconfig-v0"),
    ],
)
def test_only_listed_wrappers_for_their_envs(env_id, value, message):
    with pytest.raises(ValueError, match=message):
        check_env_wrapper(env_id, value)


def test_every_listed_wrapper_imports_by_its_name_as_the_zoo_imports_it():
    import importlib

    for name in ENV_WRAPPERS:
        module, _, attribute = name.rpartition(".")
        assert issubclass(getattr(importlib.import_module(module), attribute), gym.Wrapper)
