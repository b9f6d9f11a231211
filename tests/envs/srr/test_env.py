"""SRRReconfig-v0 as a Gymnasium environment: the API contract, determinism, copies, vectors."""

import copy
import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest

from rough_terrain_gym import envs
from rough_terrain_gym.envs.srr.env import SRRReconfigEnv

ENV_ID = "SRRReconfig-v0"


def make(**kwargs):
    return gym.make(ENV_ID, **kwargs)


def test_make_without_prior_import_uses_the_module_prefix():
    env = gym.make("rough_terrain_gym:SRRReconfig-v0")
    assert env.spec.max_episode_steps == 100
    assert isinstance(env.unwrapped, SRRReconfigEnv)
    env.close()


@pytest.mark.parametrize("kwargs", envs.VARIANTS[ENV_ID], ids=lambda kw: ",".join(f"{k}={v}" for k, v in kw.items()))
def test_both_checkers_pass_with_warnings_as_errors(kwargs):
    from rough_terrain_gym.agents.checks import run_checkers

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert run_checkers(ENV_ID, kwargs) == []


@pytest.mark.parametrize("mode, size", [("both", 5), ("shoulders", 2), ("arm", 3)])
def test_spaces(mode, size):
    env = make(reconfigure=mode)
    assert env.action_space.shape == (size,) and env.action_space.dtype == np.float32
    assert env.observation_space.shape == (31,) and env.observation_space.dtype == np.float32
    env.close()


def rollout(env, seed, n, actions_seed=0):
    rng = np.random.default_rng(actions_seed)
    obs, info = env.reset(seed=seed)
    out = [obs]
    for _ in range(n):
        action = rng.uniform(-1, 1, env.action_space.shape).astype(np.float32)
        obs, reward, terminated, truncated, info = env.step(action)
        out.append(np.append(obs, [reward, terminated, truncated]))
        if terminated or truncated:
            obs, info = env.reset()
            out.append(obs)
    return np.concatenate(out)


def test_same_seed_gives_bit_identical_rollouts_and_different_seeds_differ():
    a = rollout(make(difficulty=1.0), 3, 150)
    b = rollout(make(difficulty=1.0), 3, 150)
    np.testing.assert_array_equal(a, b)
    c = rollout(make(difficulty=1.0), 4, 150)
    assert not np.array_equal(a[:31], c[:31])


def test_reset_with_seed_after_steps_equals_a_fresh_reset():
    env = make()
    fresh, _ = make().reset(seed=11)
    env.reset(seed=5)
    for _ in range(20):
        if env.step(env.action_space.sample())[2]:  # a random pose may tip the rover: then reset
            break
    again, _ = env.reset(seed=11)
    np.testing.assert_array_equal(fresh, again)


def test_observations_stay_finite_float32_and_inside_the_space():
    for seed in range(6):
        env = make(difficulty=1.0, reconfigure="both")
        obs, info = env.reset(seed=seed)
        corners = [np.ones(5, np.float32), -np.ones(5, np.float32)]
        for t in range(100):
            action = corners[t % 2] if seed % 2 else env.action_space.sample()
            obs, reward, terminated, truncated, info = env.step(action)
            assert obs.dtype == np.float32 and obs.shape == (31,)
            assert np.all(np.isfinite(obs)) and env.observation_space.contains(obs)
            assert isinstance(reward, float) and np.isfinite(reward)
            assert type(terminated) is bool and type(truncated) is bool
            terms = sum(info[f"reward_{k}"] for k in ("alive", "stability", "clearance", "effort", "failure"))
            assert reward == pytest.approx(terms, abs=1e-9)
            if terminated or truncated:
                break


def test_time_limit_truncates_and_the_env_itself_never_does():
    env = make(terrain="flat")
    env.reset(seed=0)
    from rough_terrain_gym.planners import FixedConfigurationPolicy

    policy = FixedConfigurationPolicy.from_env(env)
    obs, _ = env.reset(seed=0)
    for t in range(100):
        obs, _r, terminated, truncated, info = env.step(policy.predict(obs)[0])
        assert not terminated
        assert truncated == (t == 99)
    assert info["x"] == pytest.approx(10.0)


def test_tipover_terminates_with_its_name():
    from rough_terrain_gym.planners import FixedConfigurationPolicy

    env = make(terrain="forward_descent")
    policy = FixedConfigurationPolicy.from_env(env)
    obs, _ = env.reset(seed=0)
    for _ in range(100):
        obs, reward, terminated, truncated, info = env.step(policy.predict(obs)[0])
        if terminated:
            break
    assert terminated and not truncated
    assert info["failure"] == "tipover" and info["min_stability_deg"] <= 0.0
    assert info["reward_failure"] == -SRRReconfigEnv.FAILURE_PENALTY and info["reward_alive"] == 0.0


def test_lost_contact_terminates_with_its_name():
    env = make(terrain="ditch_hill", rover={"differential_limit_deg": 1.0})
    obs, _ = env.reset(seed=0)
    for _ in range(100):
        obs, _r, terminated, truncated, info = env.step(np.zeros(5, np.float32))
        if terminated:
            break
    assert terminated and info["failure"] == "wheel_lifted" and info["lifted_wheel"] is not None


@pytest.mark.parametrize(
    "bad", [np.array([np.nan, 0, 0, 0, 0]), np.array([np.inf, 0, 0, 0, 0]), np.zeros(4), np.zeros((1, 5))]
)
def test_bad_actions_raise_value_error(bad):
    env = make()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.unwrapped.step(bad)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"reconfigure": "legs"}, "reconfigure"),
        ({"terrain_split": "val"}, "terrain_split"),
        ({"difficulty": 1.5}, "difficulty"),
        ({"terrain": "moon"}, "unknown SRR terrain"),
        ({"rover": {"wheel_radius": -0.1}}, "wheel_radius"),
        ({"rover": {"wheels": 6}}, "wheels"),
        ({"manipulation_force": [1.0, 2.0]}, "manipulation_force"),
        ({"shoulder_rate_deg_s": 0.0}, "shoulder_rate_deg_s"),
        ({"shoulder_rate_deg_s": 5e-324}, "shoulder_rate_deg_s"),  # a subnormal rate's step rounds to 0
        ({"arm_rate_deg_s": 1e-7}, "arm_rate_deg_s"),
        ({"render_mode": "ascii"}, "render_mode"),
        ({"normalization": "thesis"}, "normalization"),
    ],
)
def test_bad_settings_raise_value_error_naming_them(kwargs, message):
    with pytest.raises(ValueError, match=message):
        SRRReconfigEnv(**kwargs)


def test_appendix_b_normalization_divides_the_stability_terms_by_its_constants():
    """With ``normalization="appendix_b"`` each stability term is K_j / (gamma_j / gamma'_j) with
    Appendix B's hard-coded gamma'_j; on the same terrain and pose the stability reward differs
    from the default's exactly by those divisors."""
    from rough_terrain_gym.envs.srr.rover import APPENDIX_B_NORMALIZING_DEG
    from rough_terrain_gym.envs.srr.stability import normalizing_angles

    rewards = {}
    for norm in ("nominal", "appendix_b"):
        env = SRRReconfigEnv(terrain="hillside", normalization=norm)
        env.reset(seed=3)
        _obs, _r, _term, _trunc, info = env.step(np.zeros(5, dtype=np.float32))
        gamma = info["stability_angles"]
        rewards[norm] = info["reward_stability"]
        divisors = np.radians(APPENDIX_B_NORMALIZING_DEG) if norm == "appendix_b" else normalizing_angles(env.params)
        assert rewards[norm] == pytest.approx(-float(np.sum(divisors / gamma)), rel=1e-12)
    assert rewards["nominal"] != pytest.approx(rewards["appendix_b"], rel=0.05)


def test_reset_options_replay_a_terrain():
    env = make()
    _, info = env.reset(seed=123)
    first = env.unwrapped.terrain.heights.copy()
    other = make()
    other.reset(seed=9, options={"terrain": info["terrain"]})
    np.testing.assert_array_equal(other.unwrapped.terrain.heights, first)
    _, info2 = other.reset(options={"terrain": "hillside"})
    assert info2["terrain"] == "hillside"
    with pytest.raises(ValueError, match="unknown reset option"):
        other.reset(options={"terain": "hillside"})


def test_train_and_test_splits_draw_disjoint_seeds():
    from rough_terrain_gym.envs.srr.terrain import TEST_SEEDS

    _, info = make(terrain_split="test").reset(seed=0)
    assert int(info["terrain"].split(":")[1]) in TEST_SEEDS
    _, info = make(terrain_split="train").reset(seed=0)
    assert int(info["terrain"].split(":")[1]) not in TEST_SEEDS


@pytest.mark.parametrize("how", ["pickle", "deepcopy"])
def test_a_copy_mid_episode_continues_exactly(how):
    env = make(difficulty=1.0)
    env.reset(seed=2)
    for _ in range(30):
        if env.step(env.action_space.sample())[2]:
            env.reset()
    clone = pickle.loads(pickle.dumps(env)) if how == "pickle" else copy.deepcopy(env)
    rng = np.random.default_rng(0)
    for _ in range(40):
        action = rng.uniform(-1, 1, 5).astype(np.float32)
        a, b = env.step(action), clone.step(action)
        np.testing.assert_array_equal(a[0], b[0])
        assert a[1:4] == b[1:4]
        if a[2] or a[3]:
            break


def test_manipulation_force_changes_the_stability():
    base, _ = make(terrain="flat").reset(seed=0)
    pushed, _ = make(terrain="flat", manipulation_force=[30.0, 0.0, 0.0]).reset(seed=0)
    assert pushed[12] < base[12]  # pushed forward: the front axis's margin shrinks
    assert pushed[14] > base[14]


@pytest.mark.parametrize("vector_cls", ["sync", "async"])
def test_vector_envs_run_and_match_single_envs(vector_cls):
    cls = gym.vector.SyncVectorEnv if vector_cls == "sync" else gym.vector.AsyncVectorEnv
    vec = cls([lambda: make() for _ in range(2)])
    obs, _ = vec.reset(seed=[5, 6])
    single, _ = make().reset(seed=6)
    np.testing.assert_array_equal(obs[1], single)
    for _ in range(5):
        obs, rewards, terminated, truncated, infos = vec.step(vec.action_space.sample())
    assert obs.shape == (2, 31) and np.all(np.isfinite(obs))
    vec.close()


@pytest.mark.parametrize("mode", ["rgb_array", "human"])
def test_render_returns_uint8_frames_and_close_twice_is_fine(mode):
    env = make(render_mode=mode, terrain="hillside")
    env.reset(seed=0)
    env.step(env.action_space.sample())
    frame = env.render()
    if mode == "rgb_array":
        assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
        assert frame.std() > 10  # something was drawn
    else:
        assert frame is None
    env.close()
    env.close()


def test_stepping_after_a_tipover_raises_until_reset():
    """The fixed pose tips over on the forward descent (Fig 19); a step after that carried on
    with terminated=False as if nothing had happened."""
    from rough_terrain_gym.envs.srr.env import joints_to_action

    env = make(terrain="forward_descent")
    env.reset(seed=0)
    hold = joints_to_action(env.unwrapped.params, "both", env.unwrapped.params.joint_nominal)
    for _ in range(100):
        _, reward, terminated, _, info = env.step(hold)
        if terminated:
            break
    assert terminated and info["failure"] == "tipover"
    with pytest.raises(RuntimeError, match="tipover.*call reset"):
        env.step(hold)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    assert env.step(hold)[4]["failure"] is None


def test_reversals_draw_a_replayable_terrain_of_the_split_at_each_reset():
    from rough_terrain_gym.envs.srr.terrain import TEST_SEEDS, TRAIN_SEEDS

    env = make(terrain="reversals", terrain_split="test")
    _, info = env.reset(seed=4)
    drawn = env.unwrapped.terrain.heights.copy()
    name, seed = info["terrain"].split(":")
    assert name == "reversals" and int(seed) in TEST_SEEDS
    _, again = env.reset(seed=5)
    assert again["terrain"] != info["terrain"]
    replay = make()
    replay.reset(seed=9, options={"terrain": info["terrain"]})
    np.testing.assert_array_equal(replay.unwrapped.terrain.heights, drawn)
    _, info = make(terrain="reversals").reset(seed=4)
    assert int(info["terrain"].split(":")[1]) in TRAIN_SEEDS


def test_on_reversals_slow_joints_cost_cg_its_margin_and_at_the_default_rates_they_do_not():
    """What makes the variant one where sequence matters: the greedy optimizer cannot swing the
    joints across a flip in time at a quarter of the rates, and is left with under 2 deg of
    margin (scripts/srr-sequence-gap.py shows a lookahead search keeps more); at the default
    rates it keeps over 6."""
    from rough_terrain_gym.agents.evaluation import make_policy, run_episode

    for (shoulder, arm), low, high in (((1.5, 3.0), 0.0, 2.0), ((6.0, 12.0), 6.0, 90.0)):
        env = make(terrain="reversals", terrain_split="test", shoulder_rate_deg_s=shoulder, arm_rate_deg_s=arm)
        result = run_episode(env, make_policy("cg", env), 0)
        assert result.failure is None and low < min(result.min_stability_deg) < high, (shoulder, result)
