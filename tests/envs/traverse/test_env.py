"""HighSpeedTraverse-v0: the Gymnasium contract, failure modes, determinism, copies, vectors."""

import copy
import math
import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest

from rough_terrain_gym import envs
from rough_terrain_gym.envs.traverse.env import HighSpeedTraverseEnv
from rough_terrain_gym.envs.traverse.terrain import TEST_SEEDS, TRAIN_SEEDS
from rough_terrain_gym.planners.traverse_policies import FullThrottlePolicy, SpeedHoldPolicy, ZeroTorquePolicy

ENV_ID = "HighSpeedTraverse-v0"
TERMS = ("progress", "time", "speed", "effort", "failure", "success")


def run(env, policy, seed=0, steps=2000):
    obs, info = env.reset(seed=seed)
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(policy.predict(obs)[0])
        if terminated or truncated:
            return terminated, truncated, info
    raise AssertionError("episode did not end")


@pytest.mark.parametrize(
    "kwargs", envs.VARIANTS[ENV_ID], ids=lambda kw: ",".join(f"{k}={v}" for k, v in kw.items()) or "default"
)
def test_both_checkers_pass_with_warnings_as_errors(kwargs):
    from rough_terrain_gym.agents.checks import run_checkers

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert run_checkers(ENV_ID, kwargs) == []


def test_info_holds_the_documented_keys_and_reward_is_the_sum_of_its_terms():
    env = gym.make(ENV_ID)
    obs, info = env.reset(seed=1)
    for key in ("x", "y", "vx", "vy", "pitch", "airborne", "slip", "failure", *(f"reward_{t}" for t in TERMS)):
        assert key in info
    policy = SpeedHoldPolicy.from_env(env)
    for _ in range(200):
        obs, reward, terminated, truncated, info = env.step(policy.predict(obs)[0])
        assert obs.dtype == np.float32 and env.observation_space.contains(obs)
        assert isinstance(reward, float) and reward == pytest.approx(sum(info[f"reward_{t}"] for t in TERMS))
        assert type(terminated) is bool and truncated is False
        assert len(info["airborne"]) == 2 and len(info["slip"]) == 2
        if terminated:
            break


def test_speed_hold_reaches_the_goal_and_terminates_with_success():
    terminated, truncated, info = run(gym.make(ENV_ID), SpeedHoldPolicy())
    assert terminated and not truncated and info["success"] and info["failure"] is None
    assert info["reward_success"] == HighSpeedTraverseEnv.SUCCESS_BONUS


def test_time_limit_truncates():
    terminated, truncated, info = run(gym.make(ENV_ID, terrain="flat"), ZeroTorquePolicy())
    assert truncated and not terminated and info["t"] == pytest.approx(60.0)


CLIFF_X = np.concatenate([np.arange(0.0, 30.0, 0.5), [30.5, 31.0], np.arange(31.5, 80.0, 0.5)])
CLIFF = {"x": CLIFF_X.tolist(), "y": np.where(CLIFF_X <= 30.0, 8.0, 0.0).tolist()}
"""An 8 m ledge: driven off it at full throttle the car pitches nose down and lands on its nose."""


def test_landing_on_the_nose_is_a_failure():
    env = gym.make(ENV_ID, terrain=CLIFF, vehicle={"max_pitch_deg": 89.0})
    terminated, _truncated, info = run(env, FullThrottlePolicy())
    assert terminated and info["failure"] == "body_contact" and info["pitch"] < -math.radians(45.0)
    # With the default limit the nose-down pitch ends it first.
    terminated, _truncated, info = run(gym.make(ENV_ID, terrain=CLIFF), FullThrottlePolicy())
    assert terminated and info["failure"] == "pitch"


def test_pitch_beyond_the_limit_is_a_failure():
    env = gym.make(ENV_ID, vehicle={"max_pitch_deg": 10.0})
    terminated, _truncated, info = run(env, SpeedHoldPolicy())
    assert terminated and info["failure"] == "pitch" and abs(math.degrees(info["pitch"])) > 10.0


def test_rolling_back_is_rearward_failure():
    # x = 0 on a 15 deg rise, no torque: it rolls back.
    env = gym.make(ENV_ID, terrain={"x": [-30.0, 30.0], "y": [-8.04, 8.04]})
    terminated, _truncated, info = run(env, ZeroTorquePolicy())
    assert terminated and info["failure"] == "rearward" and info["vx"] < 0


def test_spinning_in_place_is_a_stall():
    # Friction just short of the slope: the wheels spin at full torque and the car goes nowhere.
    env = gym.make(ENV_ID, terrain={"x": [-30.0, 30.0], "y": [-3.0, 3.0]}, vehicle={"mu": 0.1})
    obs, _ = env.reset(seed=0)
    sim = env.unwrapped.sim
    state = sim.get_state()
    state[[3, 4, 9, 10, 15, 16]] = 0.0  # from rest
    sim.set_state(state)
    for _ in range(400):
        obs, _r, terminated, _t, info = env.step(np.ones(1, np.float32))
        if terminated:
            break
    assert info["failure"] == "stall"
    assert max(abs(s) for s in info["slip"]) > 0.5


def test_a_non_finite_state_is_caught_and_never_returned():
    env = gym.make(ENV_ID)
    env.reset(seed=0)
    env.unwrapped.sim.body.velocity = (float("nan"), 0.0)
    obs, reward, terminated, truncated, info = env.step(np.zeros(1, np.float32))
    assert terminated and info["failure"] == "numerical"
    assert np.all(np.isfinite(obs)) and np.isfinite(reward)


def sabotage(env, how):
    """Make the next step a blow-up, as past versions let ``dt`` do, or corrupt the state."""
    sim = env.unwrapped.sim
    if how == "unstable_dt":
        sim.dt = 0.02  # four times the Table 1 car's stable step: it explodes within one step
    elif how == "nan_angle":
        sim.body.angle = float("nan")  # chipmunk's cached transform goes NaN too
    elif how == "huge_velocity":
        sim.wheels[0].velocity = (1e30, 0.0)  # finite, and meaningless


@pytest.mark.parametrize("how", ["unstable_dt", "nan_angle", "huge_velocity"])
def test_a_blow_up_ends_as_numerical_pays_no_progress_and_the_next_reset_is_clean(how):
    env = gym.make(ENV_ID, terrain="rough")
    env.reset(seed=3)
    for _ in range(10):
        env.step(np.ones(1, np.float32))
    x = env.unwrapped.sim.get_state()[0]
    sabotage(env, how)
    obs, reward, terminated, truncated, info = env.step(np.ones(1, np.float32))
    assert terminated and info["failure"] == "numerical" and info["numerical"]
    assert info["reward_progress"] == 0.0 and info["x"] == x  # the last physical state
    assert reward == pytest.approx(info["reward_time"] + info["reward_effort"] - env.unwrapped.FAILURE_PENALTY)
    assert env.observation_space.contains(obs)
    env.unwrapped.sim.dt = env.unwrapped.dt
    # The next start is the start a fresh env makes, bit for bit, and it runs.
    obs, _ = env.reset(seed=4)
    fresh, _ = gym.make(ENV_ID, terrain="rough").reset(seed=4)
    np.testing.assert_array_equal(obs, fresh)
    for _ in range(5):
        assert env.step(np.ones(1, np.float32))[4]["failure"] is None


@pytest.mark.parametrize("how", ["failure", "success"])
def test_stepping_an_ended_episode_raises_until_reset(how):
    terrain = "flat" if how == "success" else "single_hill"
    env = gym.make(ENV_ID, terrain=terrain, control_hz=2)
    env.reset(seed=0)
    action = np.full(1, 1.0 if how == "success" else -1.0, np.float32)  # reverse: "rearward"
    for _ in range(500):
        _, _, terminated, _, info = env.step(action)
        if terminated:
            break
    assert terminated and (info["success"] if how == "success" else info["failure"] == "rearward")
    for _ in range(2):  # the success bonus was paid again on every step after it
        with pytest.raises(RuntimeError, match="ended .* call reset"):
            env.step(action)
    env.reset(seed=1)
    env.step(action)


@pytest.mark.parametrize("bad", [np.array([np.nan]), np.array([np.inf]), np.zeros(2), np.zeros((1, 1))])
def test_bad_actions_raise_value_error(bad):
    env = gym.make(ENV_ID)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.unwrapped.step(bad)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"task": "fastest"}, "task"),
        ({"control_hz": 0.5}, "control_hz"),
        ({"dt": 0.003}, "whole number"),
        ({"vehicle": {"body_mass": -1.0}}, "body_mass"),
        ({"vehicle_set": "tank"}, "unknown vehicle"),
        ({"terrain": {"x": [0.0, 0.0], "y": [0.0, 1.0]}}, "increase strictly"),
        ({"render_mode": "ascii"}, "render_mode"),
        ({"time_weight": True}, "time_weight"),
        ({"time_weight": float("nan")}, "time_weight"),
        ({"time_weight": -1.0}, "time_weight"),
        ({"start_suspension_noise": 0.5}, "start_suspension_noise"),
        ({"start_suspension_noise": "1cm"}, "start_suspension_noise"),
        ({"difficulty": 1.5}, "difficulty"),
        ({"lookahead_m": 0}, "lookahead_m"),
        ({"lookahead_m": 101}, "lookahead_m"),
        ({"lookahead_m": 12.5}, "lookahead_m"),
        ({"lookahead_spacing_m": 0.3}, "lookahead_spacing_m must divide lookahead_m = 10 m"),
        ({"lookahead_spacing_m": 0.01}, "lookahead_spacing_m"),
        ({"lookahead_spacing_m": 11.0}, "lookahead_spacing_m"),
        ({"lookahead_m": 100, "lookahead_spacing_m": 0.2}, "at most 400 whole samples"),
        ({"lookahead_spacing_m": float("nan")}, "lookahead_spacing_m"),
        ({"difficulty": (0.7, 0.2)}, "low <= high"),
        ({"difficulty": (0.1, 0.2, 0.3)}, "pair"),
        ({"difficulty": (0.0, float("nan"))}, "difficulty high"),
        ({"difficulty": ("0", 0.5)}, "difficulty low"),
    ],
)
def test_bad_settings_raise_value_error_naming_them(kwargs, message):
    with pytest.raises(ValueError, match=message):
        HighSpeedTraverseEnv(**kwargs)


def test_same_seed_same_rollout_and_different_seeds_differ():
    def rollout(seed):
        env = gym.make(ENV_ID, terrain="rough")
        env.action_space.seed(0)
        obs, _ = env.reset(seed=seed)
        out = [obs]
        for _ in range(150):
            obs, r, te, tr, _ = env.step(env.action_space.sample())
            out.append(np.append(obs, r))
            if te or tr:
                break
        return np.concatenate(out)

    np.testing.assert_array_equal(rollout(4), rollout(4))
    assert not np.array_equal(rollout(4)[:29], rollout(5)[:29])


@pytest.mark.parametrize("how", ["pickle", "deepcopy"])
def test_a_copy_mid_flight_continues_exactly(how):
    env = gym.make(ENV_ID, terrain=CLIFF, vehicle={"max_pitch_deg": 89.0})
    obs, info = env.reset(seed=0)
    policy = FullThrottlePolicy()
    while not all(info["airborne"]):  # off the ledge
        obs, _r, terminated, _t, info = env.step(policy.predict(obs)[0])
        assert not terminated
    clone = pickle.loads(pickle.dumps(env)) if how == "pickle" else copy.deepcopy(env)
    for _ in range(100):
        a, b = env.step(np.ones(1, np.float32)), clone.step(np.ones(1, np.float32))
        np.testing.assert_array_equal(a[0], b[0])
        assert a[1:4] == b[1:4] and a[4]["failure"] == b[4]["failure"]
        if a[2]:
            break
    assert a[4]["failure"] == b[4]["failure"] == "body_contact"  # the copy saw the landing too


@pytest.mark.parametrize("cls", [gym.vector.SyncVectorEnv, gym.vector.AsyncVectorEnv])
def test_vector_envs_match_single_envs(cls):
    vec = cls([lambda: gym.make(ENV_ID) for _ in range(2)])
    obs, _ = vec.reset(seed=[3, 4])
    single, _ = gym.make(ENV_ID).reset(seed=4)
    np.testing.assert_array_equal(obs[1], single)
    for _ in range(5):
        obs, *_ = vec.step(vec.action_space.sample())
    assert obs.shape == (2, 29) and np.all(np.isfinite(obs))
    vec.close()


@pytest.mark.parametrize("mode", ["rgb_array", "human"])
def test_render_frames_and_close_twice(mode):
    env = gym.make(ENV_ID, render_mode=mode)
    env.reset(seed=0)
    env.step(np.ones(1, np.float32))
    frame = env.render()
    if mode == "rgb_array":
        assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3 and frame.std() > 10
    env.close()
    env.close()


def test_numpy_numbers_are_accepted_as_settings():
    env = gym.make(
        "rough_terrain_gym:HighSpeedTraverse-v0", time_weight=np.float32(2.0), start_suspension_noise=np.int64(0)
    )
    env.reset(seed=0)
    assert env.unwrapped.time_weight == 2.0 and env.unwrapped.start_suspension_noise == 0.0


def test_the_start_perturbation_scales_with_start_suspension_noise():
    """The same seed draws the same unit noise: 5 cm of it is five times 1 cm of it."""
    offsets = []
    for noise in (0.0, 0.01, 0.05):
        env = gym.make("rough_terrain_gym:HighSpeedTraverse-v0", start_suspension_noise=noise)
        env.reset(seed=3)
        offsets.append(env.unwrapped.sim.get_state()[[6, 7, 12, 13]])
    # compare before the settling step moved anything much: the wheels' offsets from the unperturbed start
    d1, d5 = offsets[1] - offsets[0], offsets[2] - offsets[0]
    np.testing.assert_allclose(d5, 5.0 * d1, rtol=0.05, atol=2e-4)
    assert np.abs(d1).max() > 1e-3


@pytest.mark.parametrize(
    "terrain",
    [
        {"x": [100.0, 200.0], "y": [0.0, 0.0]},  # the start is off the map: "numerical" at once
        {"x": [-50.0, 50.0], "y": [0.0, 0.0], "goal_x": -10.0},  # a success before moving
        {"x": [-50.0, 50.0], "y": [0.0, 0.0], "goal_x": 0.0},
    ],
)
def test_a_profile_without_the_start_or_with_its_goal_behind_it_is_refused(terrain):
    with pytest.raises(ValueError, match="must contain the start x = 0"):
        HighSpeedTraverseEnv(terrain=terrain)
    env = HighSpeedTraverseEnv()
    with pytest.raises(ValueError, match="must contain the start x = 0"):
        env.reset(seed=0, options={"terrain": terrain})


def reference_observation(env, s):
    """The observation as the class docstring's table defines it, in numpy (the compiled one
    must agree bit for bit)."""
    from rough_terrain_gym.envs.traverse import env as module
    from rough_terrain_gym.envs.traverse import vehicle as v

    d = env.sim.diag
    c, sn = math.cos(s[v.BODY_PITCH]), math.sin(s[v.BODY_PITCH])
    vx, vy = s[v.BODY_VX], s[v.BODY_VY]
    samples = round(env.lookahead_m / env.lookahead_spacing_m)
    obs = np.empty(module.OBS_LOOKAHEAD_START + samples)
    obs[module.OBS_BODY_VELOCITY] = (c * vx + sn * vy, -sn * vx + c * vy)
    obs[module.OBS_PITCH] = s[v.BODY_PITCH]
    obs[module.OBS_PITCH_RATE] = s[v.BODY_PITCH_RATE]
    obs[module.OBS_DEFLECTION] = (d[0, v.D_DEF_X], d[0, v.D_DEF_Y], d[1, v.D_DEF_X], d[1, v.D_DEF_Y])
    obs[module.OBS_DEFLECTION_RATE] = (d[0, v.D_RATE_X], d[0, v.D_RATE_Y], d[1, v.D_RATE_X], d[1, v.D_RATE_Y])
    obs[module.OBS_WHEEL_SPIN] = s[list(v.WHEEL_SPIN)]
    obs[module.OBS_SLIP] = d[:, v.D_SLIP]
    obs[module.OBS_CONTACT] = d[:, v.D_CONTACT]
    obs[module.OBS_GOAL_DISTANCE] = env.profile.goal_x - s[v.BODY_X]
    ahead = np.linspace(env.lookahead_spacing_m, env.lookahead_m, samples)  # d, 2d, ..., lookahead_m m
    obs[module.OBS_LOOKAHEAD_START :] = np.asarray(env.profile.height(s[v.BODY_X] + ahead)) - s[v.BODY_Y]
    obs = np.nan_to_num(obs, nan=0.0, posinf=0.0, neginf=0.0)
    return np.clip(obs, env.observation_space.low, env.observation_space.high).astype(np.float32)


@pytest.mark.parametrize(
    "terrain, lookahead_m, spacing",
    [
        ("rough", 10, 1.0),
        ("two_ramps", 10, 1.0),
        ("hill_ditch", 10, 1.0),
        ("flat", 10, 1.0),
        ("hill_ditch", 30, 1.0),
        ("rough", 10, 0.25),
        ("hill_ditch", 6, 0.1),
    ],
)
def test_the_compiled_observation_is_the_documented_one_bit_for_bit(terrain, lookahead_m, spacing):
    env = HighSpeedTraverseEnv(terrain=terrain, lookahead_m=lookahead_m, lookahead_spacing_m=spacing)
    assert env.observation_space.shape == (19 + round(lookahead_m / spacing),)
    rng = np.random.default_rng(11)
    seen = 0
    for episode in range(3):
        obs, _ = env.reset(seed=episode)
        assert np.array_equal(obs, reference_observation(env, env.sim.get_state()))
        for _ in range(150):
            obs, _r, terminated, _t, _info = env.step(rng.uniform(-0.2, 1.0, size=1).astype(np.float32))
            assert np.array_equal(obs, reference_observation(env, env.sim.get_state()))
            seen += 1
            if terminated:
                break
    # Far outside every bound, and non-finite: clipped and zeroed the same way.
    state = env.sim.get_state()
    env.sim.diag[0, :] = [np.nan, np.inf, -np.inf, 5.0, 1.0, 9.0, -9.0, 1e9, -1e9]
    wild = state.copy()
    wild[[3, 5, 11]] = (1e6, -1e6, 1e4)
    expected = reference_observation(env, wild)
    assert np.array_equal(env._observation(wild), expected)
    assert seen > 150


def test_a_snapshot_returns_the_episode_to_where_it_was():
    """What the oracle plans with: set a snapshot back and the same actions give the same steps
    (no hard contact is open here, so chipmunk has no warm starts to drop); a copy of the env
    takes its snapshots; another profile's env refuses them."""
    env = HighSpeedTraverseEnv(terrain="two_ramps")
    env.reset(seed=4)
    for _ in range(20):
        env.step(np.ones(1, np.float32))
    snapshot = env.get_snapshot()
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, size=(60, 1)).astype(np.float32)
    first = [env.step(a) for a in actions]
    twin = copy.deepcopy(env)
    for target in (env, twin):
        target.set_snapshot(snapshot)
        for a, (obs, reward, terminated, truncated, info) in zip(actions, first):
            again = target.step(a)
            np.testing.assert_array_equal(again[0], obs)
            assert again[1:4] == (reward, terminated, truncated) and again[4]["x"] == info["x"]
    other = HighSpeedTraverseEnv(terrain="single_hill")
    other.reset(seed=4)
    with pytest.raises(ValueError, match="same profile"):
        other.set_snapshot(snapshot)
    with pytest.raises(RuntimeError, match="reset"):
        HighSpeedTraverseEnv().get_snapshot()


def test_a_random_terrain_is_drawn_from_its_split_with_a_difficulty_from_the_range():
    env = gym.make(ENV_ID, terrain="features", difficulty=(0.2, 0.6))
    difficulties = set()
    for seed in range(40):
        _, info = env.reset(seed=seed)
        name, drawn_seed, difficulty = env.unwrapped.profile.name.split(":")
        assert name == "features" and int(drawn_seed) in TRAIN_SEEDS
        assert 0.2 <= float(difficulty) <= 0.6 and float(difficulty) == round(float(difficulty), 2)
        difficulties.add(float(difficulty))
    assert len(difficulties) > 20  # drawn, not fixed
    env.reset(seed=3)
    first = env.unwrapped.profile.name
    env.reset(seed=3)
    assert env.unwrapped.profile.name == first
    test = gym.make(ENV_ID, terrain="features", terrain_split="test", difficulty=[0.3, 0.3])
    test.reset(seed=0)
    assert int(test.unwrapped.profile.name.split(":")[1]) in TEST_SEEDS
    assert test.unwrapped.profile.name.endswith(":0.3")


def test_a_fixed_difficulty_draws_as_before():
    """A scalar difficulty draws only the seed: the profiles of runs made before the range existed."""
    env = gym.make(ENV_ID, terrain="rough", difficulty=0.3)
    env.reset(seed=11)
    rng = np.random.default_rng(11)
    assert env.unwrapped.profile.name == f"rough:{int(rng.integers(TRAIN_SEEDS.start, TRAIN_SEEDS.stop))}:0.3"


def test_a_list_of_generators_draws_each_reset_from_one_of_them_as_often():
    env = gym.make(ENV_ID, terrain=["ledges", "rough", "rough"], difficulty=0.3)
    heads = [env.reset(seed=seed)[1] and env.unwrapped.profile.name.split(":")[0] for seed in range(300)]
    assert set(heads) == {"ledges", "rough"}
    assert 0.25 < heads.count("ledges") / len(heads) < 0.42  # a third, by the repeated name
    # Drawn from the env's own RNG: one seed, one profile; the one named drawn as it would be alone.
    env.reset(seed=5)
    first = env.unwrapped.profile
    env.reset(seed=5)
    assert env.unwrapped.profile.name == first.name
    rng = np.random.default_rng(5)
    pick = ["ledges", "rough", "rough"][int(rng.integers(3))]
    assert first.name == f"{pick}:{int(rng.integers(TRAIN_SEEDS.start, TRAIN_SEEDS.stop))}:0.3"
    obs, _ = env.reset(seed=1, options={"terrain": ["features"]})
    assert env.unwrapped.profile.name.startswith("features:") and env.observation_space.contains(obs)


@pytest.mark.parametrize(
    ("terrain", "message"),
    [
        ([], "names 1 to 100 generators, got 0"),
        (["ledges", "hill_ditch"], "names random generators .* got 'hill_ditch'"),
        (["rough", 3], "got 3"),
        (["rough"] * 101, "got 101"),
    ],
)
def test_a_bad_list_of_generators_is_refused_by_name(terrain, message):
    with pytest.raises(ValueError, match=message):
        HighSpeedTraverseEnv(terrain=terrain)
    env = HighSpeedTraverseEnv(terrain="rough")
    with pytest.raises(ValueError, match=message):
        env.reset(seed=0, options={"terrain": terrain})


def test_the_default_observation_is_the_ten_metre_one():
    from rough_terrain_gym.envs.traverse import env as module

    assert HighSpeedTraverseEnv().observation_space.shape == (module.OBS_SIZE,) == (29,)
    assert module.LOOKAHEAD == tuple(float(d) for d in range(1, 11))
