"""Both envs across the whole documented range of every argument, corners included.

Each example builds an env from settings drawn over their documented ranges (the ends of each
range drawn often), steps it with random and extreme actions through endings and resets, and
checks what the docstrings promise: observations finite and inside the space, each reward term
within the bound its formula allows, progress no faster than the vehicle's speed limit, and a
clean start after every ending, "numerical" ones included.
"""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rough_terrain_gym.envs.srr.env import SRRReconfigEnv
from rough_terrain_gym.envs.srr.rover import MODES
from rough_terrain_gym.envs.srr.terrain import SCENARIOS
from rough_terrain_gym.envs.traverse.env import HighSpeedTraverseEnv
from rough_terrain_gym.envs.traverse.vehicle import SPEED_LIMIT, VehicleParams, max_stable_dt

RANGES = settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
PHYSICS_STEPS_PER_EXAMPLE = 30_000
"""What one traverse example may integrate (about 0.2 s): dt = 1e-5 s at 1 Hz is 10^5 a step."""


def in_range(low, high):
    """A float in [low, high], its ends drawn often."""
    return st.one_of(st.sampled_from([low, high]), st.floats(low, high))


@st.composite
def traverse_settings(draw):
    vehicle_set = draw(st.sampled_from(["passenger", "mars_rover"]))
    limit = min(max_stable_dt(VehicleParams.load(vehicle_set)) / 1.5, 0.01)
    # dt and control_hz together: 1/control_hz must be a whole number of physics steps.
    substeps = draw(st.one_of(st.sampled_from([1, 2, 25, 100]), st.integers(1, 400)))
    dt_low = max(1e-5, 1.0 / (1000.0 * substeps))
    dt_high = min(limit, 1.0 / substeps)
    if dt_low > dt_high:
        substeps, dt_low, dt_high = 1, 1e-3, 1e-3
    dt = draw(in_range(dt_low, dt_high))
    control_hz = 1.0 / (substeps * dt)
    if not 1.0 <= control_hz <= 1000.0:  # rounding at the ends
        control_hz, dt = 20.0, 0.002
    return {
        "terrain": draw(
            st.sampled_from(["rough", "flat", "incline:30", "incline:-30", "single_hill", "two_ramps", "hill_ditch"])
        ),
        "vehicle_set": vehicle_set,
        "task": draw(st.sampled_from(["max_velocity", "min_velocity"])),
        "dt": dt,
        "control_hz": control_hz,
        "per_wheel_torque": draw(st.booleans()),
        "difficulty": draw(in_range(0.0, 1.0)),
        "terrain_split": draw(st.sampled_from(["train", "test"])),
        "start_suspension_noise": draw(in_range(0.0, 0.1)),
        "time_weight": draw(in_range(0.0, 1000.0)),
    }


def actions(shape):
    """Action sequences: the space's corners, zero, and anything in between."""
    one = st.one_of(
        st.sampled_from([-1.0, 0.0, 1.0]),
        st.floats(-1.0, 1.0, width=32),
    )
    return st.lists(st.lists(one, min_size=shape, max_size=shape), min_size=1, max_size=40)


def assert_observation_ok(env, obs):
    assert obs.dtype == np.float32 and np.all(np.isfinite(obs))
    assert env.observation_space.contains(obs)


def traverse_term_bounds(env):
    """Each reward term's bounds from the docstring's formulas, per control interval."""
    dt = env.control_dt
    return {
        "progress": (-SPEED_LIMIT * dt, SPEED_LIMIT * dt),
        "time": (-env.time_weight * dt, 0.0),
        "speed": (-env.SPEED_WEIGHT * SPEED_LIMIT**2 * dt, 0.0),
        "effort": (-env.EFFORT_WEIGHT * env.action_space.shape[0] * dt, 0.0),
        "failure": (-env.FAILURE_PENALTY, 0.0),
        "success": (0.0, env.SUCCESS_BONUS),
    }


def assert_reward_ok(reward, info, bounds):
    assert math.isfinite(reward)
    total = 0.0
    for name, (low, high) in bounds.items():
        value = info[f"reward_{name}"]
        assert low - 1e-9 <= value <= high + 1e-9, (name, value, low, high)
        total += value
    assert reward == pytest.approx(total)


@RANGES
@given(kwargs=traverse_settings(), data=st.data())
def test_traverse_keeps_its_contract_across_every_documented_range(kwargs, data):
    env = HighSpeedTraverseEnv(**kwargs)
    plan = data.draw(actions(env.action_space.shape[0]))
    budget = max(PHYSICS_STEPS_PER_EXAMPLE // env.substeps, 2)
    obs, _ = env.reset(seed=data.draw(st.integers(0, 2**32 - 1)))
    assert_observation_ok(env, obs)
    bounds = traverse_term_bounds(env)
    for step, raw in enumerate(plan[:budget]):
        obs, reward, terminated, truncated, info = env.step(np.array(raw, dtype=np.float32))
        assert not truncated  # only the registry's TimeLimit truncates
        assert_observation_ok(env, obs)
        assert_reward_ok(reward, info, bounds)
        assert all(math.isfinite(info[k]) for k in ("x", "y", "vx", "vy", "pitch", "t"))
        if terminated:
            with pytest.raises(RuntimeError, match="reset"):
                env.step(np.array(raw, dtype=np.float32))
            obs, _ = env.reset(seed=step)
            assert_observation_ok(env, obs)


@st.composite
def srr_settings(draw):
    vector = st.lists(st.one_of(st.sampled_from([-1e4, 0.0, 1e4]), st.floats(-1e4, 1e4)), min_size=3, max_size=3)
    return {
        "reconfigure": draw(st.sampled_from(sorted(MODES))),
        "terrain": draw(st.sampled_from(["random", *SCENARIOS])),
        "difficulty": draw(in_range(0.0, 1.0)),
        "terrain_split": draw(st.sampled_from(["train", "test"])),
        "manipulation_force": draw(st.one_of(st.none(), vector)),
        "manipulation_moment": draw(st.one_of(st.none(), vector)),
        "shoulder_rate_deg_s": draw(st.one_of(st.sampled_from([1e-6, 216.0]), st.floats(1e-6, 216.0))),
        "arm_rate_deg_s": draw(st.one_of(st.sampled_from([1e-6, 216.0]), st.floats(1e-6, 216.0))),
    }


def srr_term_bounds(env):
    """Each reward term's bounds from the docstring's formulas."""
    p = env.params
    deviation = np.maximum(p.joint_upper - p.joint_nominal, p.joint_nominal - p.joint_lower)
    return {
        "alive": (0.0, env.ALIVE_BONUS),
        "stability": (-env.STABILITY_TERM_CAP * float(np.sum(p.stability_weights)), 0.0),
        "clearance": (-float(np.dot(p.clearance_weights, deviation**2)), 0.0),
        "effort": (-env.EFFORT_WEIGHT * env.action_space.shape[0], 0.0),
        "failure": (-env.FAILURE_PENALTY, 0.0),
    }


@RANGES
@given(kwargs=srr_settings(), data=st.data())
def test_srr_keeps_its_contract_across_every_documented_range(kwargs, data):
    env = SRRReconfigEnv(**kwargs)
    plan = data.draw(actions(env.action_space.shape[0]))
    obs, _ = env.reset(seed=data.draw(st.integers(0, 2**32 - 1)))
    assert_observation_ok(env, obs)
    bounds = srr_term_bounds(env)
    for step, raw in enumerate(plan):
        obs, reward, terminated, truncated, info = env.step(np.array(raw, dtype=np.float32))
        assert not truncated
        assert_observation_ok(env, obs)
        assert_reward_ok(reward, info, bounds)
        assert math.isfinite(info["min_stability_deg"])
        if terminated:
            with pytest.raises(RuntimeError, match="reset"):
                env.step(np.array(raw, dtype=np.float32))
            obs, _ = env.reset(seed=step)
            assert_observation_ok(env, obs)
