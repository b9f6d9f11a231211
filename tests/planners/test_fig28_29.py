"""Thesis Figs 28, 29 and 39's claim: maximum trajectories from differing suspension states and
body speeds form a band; a simple hill that cannot be crossed without slip."""

import math

import numpy as np
import pytest

from rough_terrain_gym.envs.traverse.terrain import make_profile
from rough_terrain_gym.envs.traverse.vehicle import WHEEL_VY, WHEEL_Y, VehicleParams
from rough_terrain_gym.planners.dfs import DepthFirstPlanner

PARAMS = VehicleParams.load("passenger")
GRID = np.linspace(0.0, 100.0, 1001)


def _max_speed_on_grid(profile, **options):
    traj = DepthFirstPlanner(PARAMS, profile, 600, 80, **options).plan("max")
    assert traj.ok, traj.failure
    return np.interp(GRID, traj.x, traj.v)


def test_maximum_trajectories_from_different_body_speeds_converge_to_a_band():
    """Fig 29. At full torque each run gains the same energy per metre, so v^2 differences stay
    while v grows: an 8 m/s spread at the start must shrink several-fold by the goal."""
    hill = make_profile("single_hill")
    curves = np.array([_max_speed_on_grid(hill, start_speed=v) for v in (0.0, 4.0, 8.0)])
    spread = curves.max(axis=0) - curves.min(axis=0)
    assert spread[0] == pytest.approx(8.0, abs=0.01)
    # The constant-force bound at the goal: dv = d(v^2) / (v1 + v2) <= 64 / (2 * 19 m/s).
    assert spread[-1] < 64.0 / (2.0 * curves[:, -1].min())
    assert spread[-1] < 0.1 * spread[0]


def test_suspension_states_across_the_travel_leave_a_lasting_band_after_the_suspension_settles():
    """Fig 28. The suspension forgets its start: the sprung mode (1.3 Hz, damping ratio 0.28)
    decays as exp(-t / 0.45 s). But the drive lost while the wheels bounce is not given back at
    full torque, so the trajectories stay apart long after, where the ±3 cm states did not."""
    p = PARAMS
    ms, mw = 0.5 * p.body_mass, p.wheel_mass
    k = np.array([[p.suspension_k_y, -p.suspension_k_y], [-p.suspension_k_y, p.suspension_k_y + p.tire_k]])
    c = np.array([[p.suspension_c, -p.suspension_c], [-p.suspension_c, p.suspension_c + p.tire_c]])
    m_inv = np.diag([1.0 / ms, 1.0 / mw])
    a = np.block([[np.zeros((2, 2)), np.eye(2)], [-m_inv @ k, -m_inv @ c]])
    slowest_decay = -1.0 / max(lam.real for lam in np.linalg.eigvals(a))
    assert 0.3 < slowest_decay < 0.6  # s: 5 time constants are under 3 s, 25 m at 8 m/s

    hill = make_profile("single_hill")
    base = DepthFirstPlanner(PARAMS, hill, 600, 80, start_speed=8.0).initial_state
    sag = 0.5 * p.body_mass * p.gravity / p.suspension_k_y
    curves = {}
    for offset in (0.0, 0.03, p.suspension_length - sag):  # nominal, the old ±3 cm, the whole travel
        state = base.copy()
        state[list(WHEEL_Y)] += offset
        state[list(WHEEL_VY)] += 15.0 * offset
        curves[offset] = _max_speed_on_grid(hill, initial_state=state)
    nominal = curves.pop(0.0)
    small, travel = (np.abs(curve - nominal) for curve in curves.values())
    # From 25 m (over 2 s, five time constants, in) to the crest the suspension has settled,
    # yet the whole-travel start is still over 0.1 m/s behind; the ±3 cm one is not.
    settled = (GRID > 25.0) & (GRID < 45.0)
    assert travel[settled].min() > 0.1 and small[settled].max() < 0.05
    assert travel.max() > 0.5  # the band past the crest, where the landings differ


def test_slip_hills_face_needs_a_running_start_and_its_back_cannot_be_followed():
    """The design of ``slip_hill``, from the car's own limits: the face is steeper than full
    torque holds the car on, not steeper than friction does; the back is steeper than the pitch
    limit, so a car that follows the ground fails."""
    hill = make_profile("slip_hill")
    p = PARAMS
    hold = math.degrees(math.asin(2 * p.max_torque / (p.total_mass * p.gravity * p.wheel_radius)))
    face = math.degrees(math.atan(np.max(hill.slope(np.linspace(10.0, 15.0, 2001)))))
    back = math.degrees(math.atan(-np.min(hill.slope(np.linspace(15.0, 17.0, 2001)))))
    assert hold + 5.0 < face < math.degrees(math.atan(p.mu))
    assert back > p.max_pitch_deg + 10.0


def test_slip_hill_is_untraversable_if_slip_is_not_allowed():
    """Fig 39's claim: the full planner crosses it, flying off the crest; the no-slip one cannot."""
    hill = make_profile("slip_hill")
    full = DepthFirstPlanner(PARAMS, hill, 600, 80).plan("max")
    assert full.ok and any(full.airborne)
    constrained = DepthFirstPlanner(PARAMS, hill, 600, 80, no_slip=True).plan("max")
    assert not constrained.ok and constrained.failed_x > 14.0  # it climbs the face, then fails at the crest


@pytest.mark.slow
def test_slip_hills_minimum_trajectory_takes_a_running_start_only_with_slip():
    hill = make_profile("slip_hill")
    full = DepthFirstPlanner(PARAMS, hill, 600, 80).plan("min")
    assert full.ok
    crawl, foot = np.interp([1.0, 9.5], full.x, full.v)
    assert crawl < 0.5 and foot > 5.0  # it crawls, then runs at the face at full torque
    assert not DepthFirstPlanner(PARAMS, hill, 600, 80, no_slip=True).plan("min").ok
