"""The same seeds give the same outputs in every vectorization: stable-baselines3's DummyVecEnv and
SubprocVecEnv, Gymnasium's make_vec sync and async, and single envs."""

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

import envs  # noqa: F401

STEPS = 30


def actions_for(env_id, n):
    space = gym.make(env_id).action_space
    space.seed(7)
    return [np.stack([space.sample() for _ in range(n)]) for _ in range(STEPS)]


def run_singles(env_id, seeds, actions):
    out = []
    for k, seed in enumerate(seeds):
        env = gym.make(env_id)
        obs, _ = env.reset(seed=seed)
        rows = [obs]
        for a in actions:
            obs, reward, terminated, truncated, _ = env.step(a[k])
            rows.append(np.append(obs, reward))
            if terminated or truncated:
                break
        out.append(np.concatenate(rows))
    return out


@pytest.mark.parametrize("env_id", ["SRRReconfig-v0", "HighSpeedTraverse-v0"])
def test_every_vectorization_matches_single_envs(env_id):
    seeds = [11, 12]
    actions = actions_for(env_id, len(seeds))
    singles = run_singles(env_id, seeds, actions)
    horizon = min(len(s) for s in singles)

    row = gym.make(env_id).observation_space.shape[0] + 1

    def check(first_obs, step, label, resets_at_end=False):
        rows = [[first_obs[k]] for k in range(len(seeds))]
        for a in actions:
            obs, rewards = step(a)
            for k in range(len(seeds)):
                # Rewards pass through float32 buffers in stable-baselines3's VecEnvs.
                rows[k].append(np.append(obs[k], np.float32(rewards[k])))
        for k in range(len(seeds)):
            # stable-baselines3's VecEnvs return the next episode's first observation on the
            # terminal step (the terminal one goes to info): compare up to the step before it.
            end = horizon - row if resets_at_end and len(singles[k]) < len(first_obs[k]) + STEPS * row else horizon
            got = np.concatenate(rows[k])[:end]
            want = singles[k][:end]
            np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-9, err_msg=label)

    for mode in ("sync", "async"):
        vec = gym.make_vec(env_id, num_envs=len(seeds), vectorization_mode=mode)
        obs, _ = vec.reset(seed=seeds)
        check(obs, lambda a, vec=vec: vec.step(a)[:2], mode)
        vec.close()
    for cls in (DummyVecEnv, SubprocVecEnv):
        vec = cls([lambda: gym.make(f"envs:{env_id}") for _ in seeds])  # a subprocess must import envs
        vec.seed(seeds[0])  # SB3 seeds env k with seed + k
        obs = vec.reset()
        check(obs, lambda a, vec=vec: vec.step(a)[:2], cls.__name__, resets_at_end=True)
        vec.close()
