"""Property-based fuzzing of both environments: bad input gets a clear ValueError, no NaN leaks."""

import math

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rough_terrain_gym import envs  # noqa: F401
from rough_terrain_gym.envs.srr.rover import RoverParams
from rough_terrain_gym.envs.traverse.terrain import make_profile
from rough_terrain_gym.envs.traverse.vehicle import VehicleParams

FUZZ = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
floats = st.floats(allow_nan=True, allow_infinity=True, width=64)
actions32 = st.floats(allow_nan=True, allow_infinity=True, width=32)  # what a float32 action can hold


@pytest.fixture(scope="module")
def srr():
    return gym.make("rough_terrain_gym:SRRReconfig-v0")


@pytest.fixture(scope="module")
def traverse():
    return gym.make("rough_terrain_gym:HighSpeedTraverse-v0")


def _step_through(env, seed, actions):
    """Step ``env`` through ``actions``: a non-finite one is refused by name, and every
    observation and reward that comes back is finite."""
    env.reset(seed=seed)
    for a in actions:
        if not np.all(np.isfinite(a)):
            with pytest.raises(ValueError, match="finite"):
                env.step(a.astype(np.float32))
            continue
        obs, reward, terminated, truncated, _info = env.step(a.astype(np.float32))
        assert np.all(np.isfinite(obs)) and math.isfinite(reward)
        if terminated or truncated:
            env.reset()


@FUZZ
@given(seed=st.integers(0, 2**31 - 1), actions=st.lists(st.lists(actions32, min_size=5, max_size=5), max_size=12))
def test_srr_actions(srr, seed, actions):
    _step_through(srr, seed, [np.array(raw, dtype=np.float64) for raw in actions])


@FUZZ
@given(seed=st.integers(0, 2**31 - 1), actions=st.lists(actions32, max_size=30))
def test_traverse_actions(traverse, seed, actions):
    _step_through(traverse, seed, [np.array([raw], dtype=np.float64) for raw in actions])


@FUZZ
@given(
    name=st.sampled_from(["wheel_radius", "body_mass", "half_width", "upper_link", "shoulder_range_deg"]), value=floats
)
def test_rover_parameters_are_valid_or_refused_by_name(name, value):
    try:
        params = RoverParams().replace(**{name: value})
    except ValueError as err:
        assert name in str(err) or "shoulder range" in str(err)
    else:
        assert math.isfinite(getattr(params, name))


@FUZZ
@given(
    name=st.sampled_from(["body_mass", "wheel_radius", "tire_k", "mu", "suspension_c", "max_pitch_deg"]), value=floats
)
def test_vehicle_parameters_are_valid_or_refused_by_name(name, value):
    try:
        params = VehicleParams.load("passenger", **{name: value})
    except ValueError as err:
        assert name in str(err)
    else:
        assert math.isfinite(getattr(params, name))


@FUZZ
@given(xs=st.lists(floats, min_size=0, max_size=8), ys=st.lists(floats, min_size=0, max_size=8))
def test_terrain_points_are_valid_or_refused(xs, ys):
    try:
        profile = make_profile({"x": xs, "y": ys})
    except ValueError as err:
        assert str(err)
    else:
        assert np.all(np.isfinite(profile.polyline()[2]))


@FUZZ
@given(
    kwarg=st.sampled_from(["difficulty", "shoulder_rate_deg_s", "arm_rate_deg_s"]),
    value=floats,
    force=st.lists(floats, min_size=3, max_size=3),
)
def test_srr_settings_are_valid_or_refused_by_name(kwarg, value, force):
    from rough_terrain_gym.envs.srr.env import SRRReconfigEnv

    try:
        env = SRRReconfigEnv(**{kwarg: value}, manipulation_force=force)
    except ValueError as err:
        assert kwarg in str(err) or "manipulation_force" in str(err)
    else:
        obs, _ = env.reset(seed=0)
        assert np.all(np.isfinite(obs))


@FUZZ
@given(kwarg=st.sampled_from(["difficulty", "control_hz", "dt"]), value=floats)
def test_traverse_settings_are_valid_or_refused_by_name(kwarg, value):
    from rough_terrain_gym.envs.traverse.env import HighSpeedTraverseEnv

    try:
        env = HighSpeedTraverseEnv(**{kwarg: value}, terrain="flat")
    except ValueError as err:
        assert kwarg in str(err) or "whole number" in str(err)
    else:
        obs, _ = env.reset(seed=0)
        assert np.all(np.isfinite(obs))
