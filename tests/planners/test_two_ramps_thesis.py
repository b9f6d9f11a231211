"""Thesis Figs 31–33: an island of inadmissibility on two ramps (§3.3).

The minimum trajectory jumps (drops off) the first ramp, lands at the foot of the second and
jumps off it; the maximum leaps the second ramp whole; a profile between them lands on its
rear wheels only and pitches over. Each claim is read from the simulation's own contact data
(the planner's per-segment wheel-off flags, the tracker's touchdowns) and checked against the
terrain's geometry, not against a stored number of our own.
"""

import math

import numpy as np
import pytest

from rough_terrain_gym.envs.traverse.terrain import make_profile
from rough_terrain_gym.envs.traverse.vehicle import BODY_PITCH, FRONT_WHEEL, PART_X, PART_Y, VehicleParams
from rough_terrain_gym.planners.between import between_profiles
from rough_terrain_gym.planners.dfs import CONTROL_STEPS, DepthFirstPlanner, plan_both

PARAMS = VehicleParams.load("passenger")
LIP_1 = 48.0
"""The first ramp's lip, m (it rises from x = 40 m)."""
FOOT_2, LIP_2 = 53.0, 55.5
"""The second ramp's foot and lip, m."""
PROFILES = 30
DT = 0.002


@pytest.fixture(scope="module")
def planned():
    """Both trajectories at the CLI's defaults (n = 600, m = 80) and 30 profiles between them:
    about 10 s."""
    terrain = make_profile("two_ramps_thesis")
    plans = plan_both(PARAMS, terrain, 600, 80)
    assert plans["max"].ok and plans["min"].ok
    start = DepthFirstPlanner(PARAMS, terrain, 600, 80)
    between = between_profiles(
        PARAMS, terrain, plans["max"], plans["min"], start.boundaries, start.initial_state, PROFILES
    )
    return terrain, start.boundaries, plans, between


def _airborne_spans(traj, boundaries):
    """(x_from, x_to) of each run of segments in which a wheel left the ground. A segment the
    body passed inside one control interval of the one before (over 0.18 m segments, at more
    than 9 m/s) took no physics step of its own and is recorded not airborne: it shares the
    flag of the interval that carried the body over it."""
    flags = np.asarray(traj.airborne, dtype=bool).copy()
    moved = np.diff(np.asarray(traj.x)) > 0.0
    for k in range(1, flags.size):
        if not moved[k]:
            flags[k] = flags[k - 1]
    spans, k = [], 0
    while k < flags.size:
        if flags[k]:
            j = k
            while j < flags.size and flags[j]:
                j += 1
            spans.append((float(boundaries[k]), float(boundaries[j])))
            k = j
        else:
            k += 1
    return spans


def test_the_terrain_has_the_two_ramps_and_the_drop():
    """The profile's points (the spline through them overshoots a few cm at the sharp lips)."""
    terrain = make_profile("two_ramps_thesis")

    def point(x):
        return float(terrain.y[int(np.argmin(np.abs(terrain.x - x)))])

    # A straight ramp is unchanged by the 3-point smoothing away from its ends.
    assert point(LIP_1 - 0.5) == pytest.approx(1.2 * 7.5 / 8.0, abs=1e-9)
    assert point(LIP_2 - 0.5) == pytest.approx(1.2 * 2.0 / 2.5, abs=1e-9)
    assert point(LIP_1 + 1.0) == pytest.approx(0.0, abs=1e-9)
    # 1.5 m straight down past the second lip, then the landing hill falls 3.2 m more: its
    # grade, 0.2 between 8 and 15 m past the lip, eased in and out by smoothsteps of 8 and 10 m
    # (each integrating to half its length at full grade).
    assert point(LIP_2 + 0.5) == pytest.approx(-0.3, abs=0.01)
    assert terrain.y[-1] == pytest.approx(-0.3 - 0.2 * (4.0 + 7.0 + 5.0), abs=1e-3)


def test_minimum_jumps_the_first_ramp_lands_before_the_second_and_jumps_off_it(planned):
    """Segment boundaries are body (CoM) x; each wheel is half a wheelbase ahead or behind."""
    _terrain, boundaries, plans, between = planned
    half = 0.5 * PARAMS.wheelbase
    spans = _airborne_spans(plans["min"], boundaries)
    near_lip_1 = [s for s in spans if s[1] > LIP_1 - half and s[0] < LIP_1 + half]
    near_lip_2 = [s for s in spans if s[1] > LIP_2 - half and s[0] < LIP_2 + half]
    assert near_lip_1 and near_lip_2, spans
    # Both wheels down again with the front wheel short of the second ramp: it lands at the foot.
    assert max(s[1] for s in near_lip_1) + half < FOOT_2
    assert min(s[0] for s in near_lip_2) > max(s[1] for s in near_lip_1)
    # Off the second lip it flies (both wheels off for at least MIN_FLIGHT) and lands safely.
    assert between.min_run.ok
    assert any(landing.x > LIP_2 for landing in between.min_run.landings)
    # The thesis's "zero velocity" start and its slowest crossing: a crawl (< 1 m/s) before the
    # first ramp, and well under the maximum's speed at the first lip.
    x, v = np.asarray(plans["min"].x), np.asarray(plans["min"].v)
    assert v[(x > 5.0) & (x < 35.0)].max() < 1.0
    assert np.interp(LIP_1, x, v) < 0.5 * np.interp(LIP_1, plans["max"].x, plans["max"].v)


def test_maximum_leaps_the_second_ramp_whole(planned):
    _terrain, boundaries, plans, between = planned
    replay = between.max_run
    assert replay.ok
    # The replay is the planner's trajectory (the planned torques, no feedback at w = 1).
    assert replay.time_s == pytest.approx(plans["max"].time_s, abs=CONTROL_STEPS * DT + 1e-9)
    (first,) = [landing for landing in replay.landings if landing.x > LIP_1][:1]
    # Both wheels come down past the second lip ...
    assert first.rear_wheel_x > LIP_2 and first.front_wheel_x > LIP_2
    # ... after a flight that began before the second ramp: horizontal speed is constant in
    # ballistic flight (thesis Fig 26, region C), so the take-off was flight_s * vx back.
    k = int(np.argmin(np.abs(replay.x - first.x)))
    take_off = first.x - first.flight_s * float(replay.v[k])
    assert take_off < FOOT_2
    # The planner saw a wheel off the ground all the way from the first ramp past the second.
    spans = _airborne_spans(plans["max"], boundaries)
    assert any(s[0] < LIP_1 and s[1] > LIP_2 for s in spans), spans


def test_a_profile_between_lands_on_its_rear_wheels_on_the_second_ramp_and_flips(planned):
    terrain, _boundaries, plans, between = planned
    assert between.min_run.ok and between.max_run.ok
    assert between.min_run.time_s == pytest.approx(plans["min"].time_s, abs=CONTROL_STEPS * DT + 1e-9)
    flips = [run for run in between.runs if run.rear_landing_flip]
    assert flips, [(run.weight, run.failure) for run in between.runs]
    run = flips[0]
    last = run.landings[-1]
    # Only the rear wheel touched, on the second ramp's face, with the front wheel past its lip.
    assert last.rear and not last.front and last.front_down_x is None
    assert FOOT_2 < last.rear_wheel_x < LIP_2 < last.front_wheel_x
    # Then it pitched past the 45 deg limit with the front wheel still clear of the ground.
    end = run.states[-1]
    assert abs(end[BODY_PITCH]) > math.radians(PARAMS.max_pitch_deg)
    clearance = end[FRONT_WHEEL + PART_Y] - float(terrain.height(end[FRONT_WHEEL + PART_X])) - PARAMS.wheel_radius
    assert clearance > 0.0
    # An island: surviving profiles on both sides of it.
    assert any(run.ok for run in between.runs if run.weight < flips[0].weight)
    assert any(run.ok for run in between.runs if run.weight > flips[0].weight)
    assert any(island["from"] <= run.weight <= island["to"] for island in between.islands)
