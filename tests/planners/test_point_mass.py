"""Shiller and Gwo's point-mass profile (Fig 44), against closed-form answers.

(tests/planners/test_point_mass_toppra.py solves the same problem with toppra.)
"""

import json
import math

import numpy as np
import pytest

from rough_terrain_gym.agents.cli import main
from rough_terrain_gym.envs.traverse.terrain import make_profile
from rough_terrain_gym.envs.traverse.vehicle import VehicleParams
from rough_terrain_gym.planners.point_mass import LIMITS, OPTIONS, PHASES, SPEED_CAP, time_optimal_profile


@pytest.fixture(scope="module")
def car():
    return VehicleParams.load("passenger")


def crest_parabola(radius: float, goal_x: float | None = None):
    xs = np.linspace(0.0, 100.0, 401)
    return make_profile({"x": xs, "y": -((xs - 50.0) ** 2) / (2.0 * radius), "goal_x": goal_x})


def test_contact_limit_at_a_convex_crest_is_sqrt_g_cos_over_kappa(car):
    radius = 40.0
    result = time_optimal_profile(car, crest_parabola(radius), ds=0.05)
    i = int(np.argmin(np.abs(result.x - 50.0)))
    # theta = 0 and kappa = -1/R at the top: v² = g cos(theta) / |kappa| = g R.
    assert result.limits["contact"][i] == pytest.approx(math.sqrt(car.gravity * radius), rel=0.01)
    assert result.mvc[i] == result.limits["contact"][i] and result.limit[i] == "contact"
    # Away from the top the slope lowers it: v² = g cos(theta) / |kappa(theta)|, kappa = -cos³/R.
    j = int(np.argmin(np.abs(result.x - 70.0)))
    theta = math.atan(-(70.0 - 50.0) / radius)
    expected = math.sqrt(car.gravity * math.cos(theta) * radius / math.cos(theta) ** 3)
    assert result.limits["contact"][j] == pytest.approx(expected, rel=0.01)


def test_at_its_contact_speed_the_point_mass_flies_the_crest_parabola(car):
    """A parabola is a ballistic path: at the contact speed n = 0 all the way, no force is needed
    and the horizontal speed stays sqrt(g R). The optimum is the MVC itself, reached in dx / sqrt(g R)."""
    radius = 40.0
    result = time_optimal_profile(car, crest_parabola(radius, goal_x=70.0), start_x=40.0, start_speed=SPEED_CAP)
    horizontal = math.sqrt(car.gravity * radius)
    theta = np.arctan(-(result.x - 50.0) / radius)
    np.testing.assert_allclose(result.v * np.cos(theta), horizontal, rtol=2e-3)
    np.testing.assert_allclose(result.v, result.mvc, rtol=2e-3)
    assert set(result.limit) == {"contact"}
    assert result.t[-1] == pytest.approx(30.0 / horizontal, rel=2e-3)


def test_on_a_gentle_crest_the_torque_limit_binds_the_mvc_below_contact(car):
    """Past tau r / c_b (60 m/s) full drive torque leaves the wheels braking: the MVC is where
    that braking force 2 (c_b v / r - tau) / (r m) is all that mu n can take."""
    radius = 1000.0
    result = time_optimal_profile(car, crest_parabola(radius))
    i = int(np.argmin(np.abs(result.x - 50.0)))
    m, r, cb, tau = car.total_mass, car.wheel_radius, car.bearing_damping, car.max_torque
    v = result.mvc[i]
    assert result.limit[i] == "torque"
    assert tau * r / cb < v < math.sqrt(car.gravity * radius)
    assert 2.0 * (cb * v / r - tau) / (r * m) == pytest.approx(car.mu * (car.gravity - v * v / radius), rel=1e-3)


def test_friction_alone_never_binds_the_mvc(car):
    """Its cone holds f = 0 wherever n >= 0; so does the torque range short of tau r / c_b."""
    for spec in ("single_hill", "rough:3:0.5", "rough:1000002:0.6"):
        result = time_optimal_profile(car, make_profile(spec))
        assert set(result.limit) <= {"contact", "torque", "speed_cap"}
        assert "friction" in set(result.active)  # it binds the accelerations instead
        torque = result.limit == "torque"
        assert np.all(result.mvc[torque] > car.max_torque * car.wheel_radius / car.bearing_damping)
    undamped = VehicleParams.load("passenger", bearing_damping=0.0)
    assert set(time_optimal_profile(undamped, make_profile("single_hill")).limit) == {"contact", "speed_cap"}


def test_on_flat_ground_it_accelerates_at_the_torque_limit(car):
    result = time_optimal_profile(car, make_profile("flat:100"))
    assert set(result.limit) == {"speed_cap"}
    # With bearing damping the drive force is 2 (tau - c_b v / r) / r: integrate that by hand.
    m, r, cb, tau = car.total_mass, car.wheel_radius, car.bearing_damping, car.max_torque
    v, s = 0.0, 0.0
    while s < 50.0:
        a = 2.0 * (tau - cb * v / r) / (r * m)
        v = math.sqrt(v * v + 2.0 * a * 0.001)
        s += 0.001
    assert np.interp(50.0, result.x, result.v) == pytest.approx(v, rel=1e-3)
    assert set(result.active[1:]) == {"torque"} and set(result.phase[1:]) == {"accelerate"}


def test_on_slippery_flat_ground_it_accelerates_at_the_friction_limit(car):
    slippery = VehicleParams.load("passenger", mu=0.3)
    result = time_optimal_profile(slippery, make_profile("flat:100"))
    # mu g = 2.94 m/s² is under the drive's 2 (tau - c_b v / r) / (r m) up to 15.3 m/s: v² = 2 mu g s.
    near = result.x <= 30.0
    exact = np.sqrt(2.0 * slippery.mu * slippery.gravity * result.x[near])
    np.testing.assert_allclose(result.v[near], exact, rtol=1e-9)
    assert set(result.active[near][1:]) == {"friction"}


def test_the_sliding_option_is_the_hold_the_speed_rule(car):
    radius = 40.0
    result = time_optimal_profile(car, crest_parabola(radius), sliding=True)
    # mu (g cos + kappa v²) = g |sin|, kappa = -cos³ / R: v² = g R (mu cos - |sin|) / (mu cos³).
    j = int(np.argmin(np.abs(result.x - 60.0)))
    theta = math.atan(10.0 / radius)
    expected = car.gravity * radius * (car.mu * math.cos(theta) - math.sin(theta)) / (car.mu * math.cos(theta) ** 3)
    assert result.limits["sliding"][j] == pytest.approx(math.sqrt(expected), rel=0.01)
    assert result.limit[j] == "sliding"
    # Steeper than atan mu = 35 deg it allows no speed at all.
    steep = np.abs(np.arctan((result.x - 50.0) / radius)) > math.atan(car.mu) + 0.01
    assert steep.any() and np.all(result.mvc[steep] == 0.0)
    hill = make_profile("single_hill")
    assert time_optimal_profile(car, hill, sliding=True).t[-1] > time_optimal_profile(car, hill).t[-1] + 0.1


def test_the_tipover_cone_lies_outside_the_friction_cone_for_the_passenger_car(car):
    """wheelbase / (2 h) = 3.0 / (2 * 1.34) = 1.12 > mu = 0.7: turning the cone on changes nothing."""
    hill = make_profile("single_hill")
    plain = time_optimal_profile(car, hill)
    with_cone = time_optimal_profile(car, hill, tipover=True)
    np.testing.assert_array_equal(with_cone.v, plain.v)
    np.testing.assert_array_equal(with_cone.mvc, plain.mvc)
    contact = with_cone.limits["contact"]  # past it n < 0 and the cones' order turns over: moot
    assert np.all(np.minimum(with_cone.limits["tipover"], contact) >= np.minimum(with_cone.limits["torque"], contact))
    # A CoM high enough that the ratio is under mu: it binds the accelerations, as friction would.
    tall = time_optimal_profile(car, hill, tipover=True, cg_height=3.0)  # ratio 0.5
    assert "tipover" in set(tall.active) and "friction" not in set(tall.active)
    assert tall.t[-1] > plain.t[-1]


def test_optimal_profile_stays_under_the_mvc_and_starts_at_rest(car):
    result = time_optimal_profile(car, make_profile("single_hill"))
    assert result.v[0] == 0.0
    assert np.all(result.v <= result.mvc + 1e-9)
    assert np.all(np.diff(result.t) > 0) and 5.0 < result.t[-1] < 30.0
    # The small hill's crest is where the MVC (contact) holds it: it brakes to meet it.
    on = result.phase == "mvc"
    assert on.any() and set(result.limit[on]) == {"contact"}
    assert np.all(np.abs(result.x[on] - 65.0) < 1.0)
    assert set(result.phase) <= set(PHASES)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"ds": 0.0},
        {"ds": -0.1},
        {"ds": float("nan")},
        {"start_speed": -1.0},
        {"start_x": 100.0},
        {"cg_height": 0.0},
        {"sliding": "yes"},
        {"tipover": 1},
    ],
)
def test_bad_arguments_are_refused(car, kwargs):
    with pytest.raises(ValueError, match=next(iter(kwargs))):
        time_optimal_profile(car, make_profile("single_hill"), **kwargs)


def test_rtg_plan_point_mass_json(capsys):
    assert main(["plan", "single_hill", "--model", "point-mass", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert {"mvc", "optimal", "limits"} <= set(report)
    assert {"x", "v", "t", "phase", "active"} <= set(report["optimal"])
    assert len(report["mvc"]["limit"]) == len(report["mvc"]["x"])
    assert set(report["mvc"]["limit"]) <= set(LIMITS) | set(OPTIONS)
    assert {"contact", "torque"} <= set(report["limits"])
