"""Shiller and Gwo's point-mass profile (Fig 44)."""

import json
import math

import numpy as np
import pytest

from rough_terrain_gym.agents.cli import main
from rough_terrain_gym.envs.traverse.terrain import make_profile
from rough_terrain_gym.envs.traverse.vehicle import VehicleParams
from rough_terrain_gym.planners.point_mass import time_optimal_profile


@pytest.fixture(scope="module")
def car():
    return VehicleParams.load("passenger")


def test_contact_limit_at_a_convex_crest_is_sqrt_g_cos_over_kappa(car):
    radius = 40.0
    xs = np.linspace(0.0, 100.0, 401)
    crest = make_profile({"x": xs, "y": -((xs - 50.0) ** 2) / (2.0 * radius)})
    result = time_optimal_profile(car, crest, ds=0.05)
    i = int(np.argmin(np.abs(result.x - 50.0)))
    # theta = 0 and kappa = -1/R at the top: v² = g cos(theta) / |kappa| = g R.
    assert result.limits["contact"][i] == pytest.approx(math.sqrt(car.gravity * radius), rel=0.01)
    # Away from the top the slope lowers it: v² = g cos(theta) / |kappa(theta)|, kappa = -cos³/R.
    j = int(np.argmin(np.abs(result.x - 70.0)))
    theta = math.atan(-(70.0 - 50.0) / radius)
    expected = math.sqrt(car.gravity * math.cos(theta) * radius / math.cos(theta) ** 3)
    assert result.limits["contact"][j] == pytest.approx(expected, rel=0.01)


def test_optimal_profile_stays_under_the_mvc_and_starts_at_rest(car):
    result = time_optimal_profile(car, make_profile("single_hill"))
    assert result.v[0] == 0.0
    assert np.all(result.v <= result.mvc + 1e-9)
    assert np.all(np.diff(result.t) > 0) and 5.0 < result.t[-1] < 30.0
    # It touches the MVC over the big hill's crest: the crest is what limits it.
    crest = (result.x > 30.0) & (result.x < 40.0)
    assert np.min(result.mvc[crest] - result.v[crest]) < 0.05


def test_on_flat_ground_it_accelerates_at_the_torque_limit(car):
    result = time_optimal_profile(car, make_profile("flat:100"), ds=0.05)
    # With bearing damping the drive force is 2 (tau - c_b v / r) / r: integrate that by hand.
    m, r, cb, tau = car.total_mass, car.wheel_radius, car.bearing_damping, car.max_torque
    v, s = 0.0, 0.0
    while s < 50.0:
        a = 2.0 * (tau - cb * v / r) / (r * m)
        v = math.sqrt(v * v + 2.0 * a * 0.001)
        s += 0.001
    assert np.interp(50.0, result.x, result.v) == pytest.approx(v, rel=0.01)


def test_rtg_plan_point_mass_json(capsys):
    assert main(["plan", "single_hill", "--model", "point-mass", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert {"mvc", "optimal", "limits"} <= set(report)
    assert {"x", "v", "t"} <= set(report["optimal"])
    assert {"contact", "sliding", "engine", "tipover"} <= set(report["limits"])
