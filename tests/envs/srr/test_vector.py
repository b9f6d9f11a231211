"""The native vector SRRReconfig-v0 is N single envs exactly: same observations, rewards,
terminations, truncations and infos, bit for bit, over full episodes with resets, in every
autoreset mode; and it refuses bad input by name."""

import gymnasium as gym
import numpy as np
import pytest

from rough_terrain_gym import envs
from rough_terrain_gym.envs.srr.env import joints_to_action
from rough_terrain_gym.envs.srr.rover import RoverParams
from rough_terrain_gym.envs.srr.terrain import Heightmap, scenario
from rough_terrain_gym.envs.srr.vector import AutoresetMode, SRRReconfigVectorEnv

ENV_ID = envs.public_id("SRRReconfig-v0")


def episode_actions(n, steps, mode="both", seed=0):
    """Actions that tip some rovers early and carry others to the time limit: for its first 150
    steps every other env holds near the nominal pose; the rest of the time envs act at random
    (past the box, to test the clip)."""
    rng = np.random.default_rng(seed)
    params = RoverParams.from_yaml()
    nominal = joints_to_action(params, mode, params.joint_nominal)
    width = nominal.size
    actions = rng.uniform(-1.3, 1.3, (steps, n, width)).astype(np.float32)
    calm = np.clip(nominal + 0.1 * rng.standard_normal((steps, n, width)), -1, 1).astype(np.float32)
    actions[:150, ::2] = calm[:150, ::2]
    return actions


def gymnasium_time_limit():
    """Gymnasium's own TimeLimit. rl_zoo3, once any test in the process has imported it, rebinds
    gymnasium's names to a subclass that adds ``TimeLimit.truncated`` and reports a failure on the
    last step as not truncated: the native env keeps Gymnasium's semantics, and so must its reference."""
    return next(c for c in gym.wrappers.TimeLimit.__mro__ if c.__module__.startswith("gymnasium."))


def make_single(**kwargs):
    """The single env as ``gym.make`` builds it, with Gymnasium's own time limit."""
    env = gym.make(ENV_ID, **kwargs)
    time_limit = gymnasium_time_limit()
    assert isinstance(env, time_limit)  # gym.make's outermost wrapper, patched or not
    return time_limit(env.env, env.spec.max_episode_steps)


def run_singles(n, seeds, actions, kwargs, autoreset=AutoresetMode.NEXT_STEP, terrains=None):
    """N gym.make envs stepped as SyncVectorEnv steps its envs; per step, one row per env of
    (obs, reward, terminated, truncated, info, final) with final = (obs, info) of an ending under SAME_STEP."""
    singles = []
    for i in range(n):
        kw = dict(kwargs)
        if terrains is not None:
            kw["terrain"] = terrains[i]
        singles.append(make_single(**kw))
    steps = [[(*env.reset(seed=s), None) for env, s in zip(singles, seeds)]]
    ended = [False] * n
    for a in actions:
        rows = []
        for i, env in enumerate(singles):
            if autoreset == AutoresetMode.NEXT_STEP and ended[i]:
                obs, info = env.reset()
                rows.append((obs, 0.0, False, False, info, None))
                ended[i] = False
                continue
            obs, reward, terminated, truncated, info = env.step(a[i])
            final = None
            if autoreset == AutoresetMode.SAME_STEP and (terminated or truncated):
                final = (obs, info)
                obs, info = env.reset()
            else:
                ended[i] = terminated or truncated
            rows.append((obs, reward, terminated, truncated, info, final))
        steps.append(rows)
    return steps


def assert_same_info(vector_info, single_info, i, where):
    keys = {k for k in vector_info if not k.startswith("_")} - {"final_obs", "final_info"}
    assert keys == set(single_info), where
    for key, want in single_info.items():
        assert vector_info[f"_{key}"][i], (where, key)
        got = vector_info[key][i]
        if isinstance(want, np.ndarray):
            assert got.dtype == want.dtype and np.array_equal(got, want), (where, key)
        elif isinstance(want, float):  # batched into a float64 array
            assert isinstance(got, np.float64) and got == want, (where, key, got, want)
        else:  # object arrays keep the single env's values
            assert type(got) is type(want) and (got == want or want is None), (where, key, got, want)


def assert_matches(vec, seeds, actions, singles, autoreset):
    obs, info = vec.reset(seed=seeds)
    assert obs.dtype == np.float32 and obs.shape == vec.observation_space.shape
    for i, (want_obs, want_info, _) in enumerate(singles[0]):
        assert np.array_equal(obs[i], want_obs), ("reset", i)
        assert_same_info(info, want_info, i, ("reset", i))
    endings = 0
    for t, a in enumerate(actions, start=1):
        obs, rewards, terminated, truncated, info = vec.step(a)
        assert rewards.dtype == np.float64 and terminated.dtype == truncated.dtype == np.bool_
        assert vec.observation_space.contains(obs)
        for i, (want_obs, reward, term, trunc, want_info, final) in enumerate(singles[t]):
            where = (t, i)
            assert np.array_equal(obs[i], want_obs), where
            assert rewards[i] == reward and terminated[i] == term and truncated[i] == trunc, where
            assert_same_info(info, want_info, i, where)
            if autoreset == AutoresetMode.SAME_STEP:
                # Like SyncVectorEnv, the step holds final_obs only when some env ended in it.
                assert info.get("_final_obs", np.zeros(vec.num_envs, bool))[i] == (final is not None), where
                if final is not None:
                    assert np.array_equal(info["final_obs"][i], final[0]), where
                    assert_same_info(info["final_info"], final[1], i, where)
        endings += int(np.sum(terminated | truncated))
    return endings


@pytest.mark.parametrize(
    ("n", "steps", "kwargs"),
    [
        (1, 230, {}),
        (7, 230, {"difficulty": 0.3, "reconfigure": "shoulders", "terrain_split": "test"}),
        (256, 105, {"reconfigure": "arm", "manipulation_force": [3.0, -2.0, 0.0], "normalization": "appendix_b"}),
    ],
    ids=["1", "7", "256"],
)
def test_native_vector_env_equals_single_envs_bit_for_bit(n, steps, kwargs):
    seeds = [1000 + 17 * i for i in range(n)]
    actions = episode_actions(n, steps, kwargs.get("reconfigure", "both"), seed=n)
    singles = run_singles(n, seeds, actions, kwargs)
    vec = gym.make_vec(ENV_ID, num_envs=n, vectorization_mode="vector_entry_point", **kwargs)
    assert isinstance(vec.unwrapped, SRRReconfigVectorEnv)
    endings = assert_matches(vec, seeds, actions, singles, AutoresetMode.NEXT_STEP)
    truncations = sum(row[3] for rows in singles[1:] for row in rows)
    terminations = sum(row[2] for rows in singles[1:] for row in rows)
    # Both kinds of ending, and resets after them, are part of what was compared.
    assert truncations >= 1 and terminations >= 1 and endings == truncations + terminations
    vec.close()


def test_same_step_autoreset_reports_the_ending_in_final_obs_and_final_info():
    n, seeds = 5, [3, 4, 5, 6, 7]
    actions = episode_actions(n, 120, seed=3)
    singles = run_singles(n, seeds, actions, {}, autoreset=AutoresetMode.SAME_STEP)
    vec = gym.make_vec(ENV_ID, num_envs=n, vectorization_mode="vector_entry_point", autoreset_mode="SameStep")
    assert vec.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    assert assert_matches(vec, seeds, actions, singles, AutoresetMode.SAME_STEP) >= 2


def test_disabled_autoreset_refuses_to_step_an_ended_env_until_reset_by_mask():
    vec = SRRReconfigVectorEnv(3, autoreset_mode=AutoresetMode.DISABLED)
    vec.reset(seed=0)
    wild = np.tile(np.array([[1.0, -1.0, 1.0, -1.0, 1.0]], np.float32), (3, 1))
    for _ in range(100):
        _, _, terminated, truncated, _ = vec.step(wild)
        if np.any(terminated | truncated):
            break
    ended = terminated | truncated
    assert ended.any()
    with pytest.raises(RuntimeError, match="reset_mask"):
        vec.step(wild)
    obs, info = vec.reset(options={"reset_mask": ended})
    assert set(np.flatnonzero(info["_x"])) == set(np.flatnonzero(ended))
    assert np.all(info["x"][ended] == 0.0)
    vec.step(wild)  # steps again


def test_terrains_per_env_of_different_sizes_and_seed_forms():
    small = scenario("flat")
    long = Heightmap(np.zeros((40, 900)), -1.0, -0.4, 0.02, name="long")  # more cells: every slot grows
    terrains = ["random", "hillside", small, long]
    vec = SRRReconfigVectorEnv(4, terrain=terrains)
    singles = run_singles(4, [9, 8, 7, 6], episode_actions(4, 12), {}, terrains=terrains)
    assert_matches(vec, [9, 8, 7, 6], episode_actions(4, 12), singles, AutoresetMode.NEXT_STEP)

    # An int seeds env i with seed + i, as SyncVectorEnv does.
    a, _ = SRRReconfigVectorEnv(3).reset(seed=40)
    b, _ = SRRReconfigVectorEnv(3).reset(seed=[40, 41, 42])
    assert np.array_equal(a, b)
    c, info = SRRReconfigVectorEnv(3).reset(seed=[40, None, 42])
    assert np.array_equal(a[[0, 2]], c[[0, 2]]) and info["terrain"][1].startswith("random:")


def test_reset_options_choose_the_terrain_of_every_reset_env():
    vec = SRRReconfigVectorEnv(2)
    _, info = vec.reset(seed=1, options={"terrain": "ditch_hill"})
    assert list(info["terrain"]) == ["ditch_hill", "ditch_hill"]
    with pytest.raises(ValueError, match="unknown reset option"):
        vec.reset(options={"terain": "flat"})


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"num_envs": 0}, "num_envs"),
        ({"num_envs": 2.0}, "num_envs"),
        ({"num_envs": 2, "terrain": ["flat"]}, "one spec per env"),
        ({"num_envs": 2, "terrain": ["flat", "nowhere"]}, "nowhere"),
        ({"num_envs": 2, "autoreset_mode": "sometimes"}, "autoreset_mode"),
        ({"num_envs": 2, "max_episode_steps": 0}, "max_episode_steps"),
        ({"num_envs": 2, "render_envs": [2]}, "render_envs"),
        ({"num_envs": 2, "difficulty": 2.0}, "difficulty"),
    ],
)
def test_bad_arguments_are_refused_by_name(kwargs, match):
    with pytest.raises(ValueError, match=match):
        SRRReconfigVectorEnv(**kwargs)


def test_bad_actions_and_seeds_are_refused_by_name():
    vec = SRRReconfigVectorEnv(2)
    with pytest.raises(RuntimeError, match="reset"):
        vec.step(np.zeros((2, 5), np.float32))
    vec.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        vec.step(np.zeros((3, 5), np.float32))
    with pytest.raises(ValueError, match="finite"):
        vec.step(np.full((2, 5), np.nan, np.float32))
    with pytest.raises(ValueError, match="one seed per env"):
        vec.reset(seed=[1, 2, 3])


def test_make_vec_picks_the_native_env_by_default():
    vec = gym.make_vec(ENV_ID, num_envs=2)
    assert isinstance(vec.unwrapped, SRRReconfigVectorEnv)
    assert vec.unwrapped.max_episode_steps == gym.spec("SRRReconfig-v0").max_episode_steps


def test_render_draws_the_chosen_envs_as_the_single_env_does():
    pytest.importorskip("pygame")
    vec = SRRReconfigVectorEnv(3, render_mode="rgb_array", render_envs=[2, 0])
    vec.reset(seed=5)
    frames = vec.render()
    assert len(frames) == 2
    single = make_single(render_mode="rgb_array")
    single.reset(seed=7)  # env 2 of seed 5
    assert np.array_equal(frames[0], single.render())
    vec.close()
