"""Profiles between the maximum and minimum trajectories (thesis §3.3, Figs 31–34)."""

import numpy as np
import pytest

from rough_terrain_gym.envs.traverse.terrain import make_profile
from rough_terrain_gym.envs.traverse.vehicle import VehicleParams
from rough_terrain_gym.planners.between import ProfileTracker, between_profiles, profile_weights
from rough_terrain_gym.planners.dfs import CONTROL_STEPS, DepthFirstPlanner

PARAMS = VehicleParams()


@pytest.fixture(scope="module")
def flat_plans():
    """Both trajectories of 30 m of flat ground, coarse (n = 30, m = 10): a second or two."""
    terrain = make_profile("flat:30")
    planners = {kind: DepthFirstPlanner(PARAMS, terrain, 30, 10) for kind in ("max", "min")}
    plans = {kind: planners[kind].plan(kind) for kind in planners}
    assert plans["max"].ok and plans["min"].ok
    return terrain, planners["max"], plans


@pytest.mark.parametrize("count", [0, -1, 201, 2.5, True, "3"])
def test_profile_weights_refuses_a_bad_count(count):
    with pytest.raises(ValueError, match="number of profiles"):
        profile_weights(count)


def test_profile_weights_lie_evenly_strictly_between():
    assert profile_weights(3).tolist() == [0.25, 0.5, 0.75]


def test_blended_actuation_alone_at_w1_is_the_maximum_trajectory(flat_plans):
    """Gain 0 and w = 1: the maximum's own torques, applied interval by interval as the planner
    applied them, reach the goal in the planner's time, at its speeds."""
    terrain, planner, plans = flat_plans
    tracker = ProfileTracker(
        PARAMS, terrain, plans["max"], plans["min"], planner.boundaries, planner.initial_state, gain=0.0
    )
    run = tracker.run(1.0)
    assert run.ok
    assert run.time_s == pytest.approx(plans["max"].time_s, abs=CONTROL_STEPS * 0.002 + 1e-9)
    # Every boundary state the planner stored is a state of the run (the same physics, step for step).
    for stored in plans["max"].states[1:]:
        assert np.min(np.abs(run.states - stored).max(axis=1)) < 1e-9


def test_speed_feedback_holds_a_profile_between_the_two(flat_plans):
    """On flat ground the profile half way between stays inside the band, within 1 m/s of its
    target once under way: the blended torque alone would run ahead (speed grows as the square
    root of torque times distance, so half the torque gives 0.7 of the speed, not 0.5), and the
    feedback pulls it back towards v_w."""
    terrain, planner, plans = flat_plans
    result = between_profiles(PARAMS, terrain, plans["max"], plans["min"], planner.boundaries, planner.initial_state, 1)
    (half,) = result.runs
    assert half.ok and result.max_run.ok
    steady = half.x > 10.0
    assert np.max(np.abs(half.v[steady] - half.target[steady])) < 1.0
    inside = half.x > 1.0
    assert np.all(half.v[inside] < np.interp(half.x[inside], plans["max"].x, plans["max"].v))
    assert np.all(half.v[inside] > np.interp(half.x[inside], plans["min"].x, plans["min"].v))
    assert result.max_run.time_s < half.time_s
    if result.min_run.ok:
        assert half.time_s < result.min_run.time_s
    assert result.islands == []


def test_a_trajectory_that_failed_has_no_band_to_sample(flat_plans):
    terrain, planner, plans = flat_plans
    failed = DepthFirstPlanner(PARAMS, make_profile("incline:40"), 30, 2).plan("min")  # 40 deg: too steep
    assert not failed.ok
    with pytest.raises(ValueError, match="minimum trajectory did not reach the goal"):
        ProfileTracker(PARAMS, terrain, plans["max"], failed, planner.boundaries, planner.initial_state)
