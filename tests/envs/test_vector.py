"""The same seeds give the same outputs in every vectorization: stable-baselines3's DummyVecEnv and
SubprocVecEnv, Gymnasium's make_vec sync and async, and single envs."""

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

from rough_terrain_gym import envs  # noqa: F401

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
        vec = cls([lambda: gym.make(f"rough_terrain_gym:{env_id}") for _ in seeds])  # a subprocess must import envs
        vec.seed(seeds[0])  # SB3 seeds env k with seed + k
        obs = vec.reset()
        check(obs, lambda a, vec=vec: vec.step(a)[:2], cls.__name__, resets_at_end=True)
        vec.close()


def test_numerical_endings_autoreset_cleanly_in_every_vectorization():
    """A blow-up ends an episode as "numerical"; the autoreset after it must give a clean, finite
    start in Gymnasium's sync and async vector envs and stable-baselines3's, and stepping goes
    on. (A NaN transform left in chipmunk once made every reset after it fail.)"""

    def make():
        import gymnasium as gym

        class BlowsUpEverySeventhStep(gym.Wrapper):
            def __init__(self, env):
                super().__init__(env)
                self.count = 0

            def step(self, action):
                self.count += 1
                if self.count % 7 == 0:
                    self.env.unwrapped.sim.dt = 0.02  # four times the stable step
                return self.env.step(action)

        return BlowsUpEverySeventhStep(gym.make("rough_terrain_gym:HighSpeedTraverse-v0", terrain="rough"))

    space = make().observation_space
    action = np.ones((2, 1), np.float32)

    def check(obs, failures):
        assert np.all(np.isfinite(obs)) and all(space.contains(o) for o in obs)
        return sum(f == "numerical" for f in failures)

    for mode in ("sync", "async"):
        vec_cls = gym.vector.SyncVectorEnv if mode == "sync" else gym.vector.AsyncVectorEnv
        vec = vec_cls([make, make])
        obs, _ = vec.reset(seed=[1, 2])
        numerical = 0
        for _ in range(30):
            obs, rewards, terminated, truncated, info = vec.step(action)
            assert np.all(np.isfinite(rewards))
            numerical += check(obs, info.get("failure", [None, None]))
        vec.close()
        assert numerical >= 4, mode  # every seventh step of each env, less the autoreset steps
    for vec_cls in (DummyVecEnv, SubprocVecEnv):
        vec = vec_cls([make, make])
        vec.seed(1)
        vec.reset()
        numerical = 0
        for _ in range(30):
            obs, rewards, dones, infos = vec.step(action)
            assert np.all(np.isfinite(rewards))
            numerical += check(obs, [i.get("failure") for i in infos])
            for i, done in zip(infos, dones):
                if done:
                    assert space.contains(i["terminal_observation"])
        vec.close()
        assert numerical >= 4, vec_cls.__name__
