"""scripts/traverse-diagnose.py: the DFS plan's own torques and crossings, seen through it."""

import re

import numpy as np
import pytest


@pytest.fixture(scope="module")
def diagnose(load_script):
    return load_script("traverse-diagnose")


def test_dfs_driving_its_own_plan_applies_the_plans_torque_and_crosses(diagnose, capsys):
    diagnose.torques("dfs", "single_hill-0")
    lines = capsys.readouterr().out.splitlines()
    assert lines[-1] == "single_hill-0: success"
    pairs = [re.search(r"policy\s+(\S+)\s+DFS\s+(\S+)", line).groups() for line in lines[:-1]]
    assert len(pairs) > 20 and all(policy == dfs for policy, dfs in pairs)


def test_rough_training_profiles_count_both_policies(diagnose, capsys):
    diagnose.rough_train("full_throttle", 0.1, 2)
    out = capsys.readouterr().out
    match = re.fullmatch(r"rough 0.1 training profiles: full_throttle (\d) of 2, dfs (\d) of 2\n", out)
    assert match and int(match[2]) >= int(match[1])


def test_fit_counts_errors_by_torque_and_near_where_dfss_torque_changes(diagnose):
    # Two envs taking turns: env 0 holds full torque then brakes at its step 20; env 1 holds
    # full torque throughout. The clone drives env 0 at 0 for its 5 steps before the braking,
    # and env 1 at 0.2 at its step 45, far from any change.
    n_envs, steps = 2, 60
    labels = np.ones((steps, n_envs))
    labels[20:, 0] = -1.0
    predicted = labels.copy()
    predicted[15:20, 0] = 0.0
    predicted[45, 1] = 0.2
    result = diagnose.fit_by_bin(labels.ravel(), predicted.ravel(), n_envs)
    full = steps + 20  # env 1's 60 states and env 0's first 20
    assert result["by_bin"]["[+0.8, +1.0)"] == (
        full,
        pytest.approx((full - 5 - 0.8) / full),
        pytest.approx(np.sqrt((5 + 0.64) / full)),
    )
    assert result["by_bin"]["[-1.0, -0.8)"] == (40, -1.0, 0.0)
    assert result["full_predicted_low"] == pytest.approx(6 / full)
    assert result["low_near_change"] == pytest.approx(5 / 6)
    # Env 0's states 10-19 are the full-torque states within 10 steps of its braking.
    assert result["full_near_change"] == pytest.approx(10 / full)


def test_crash_price_is_the_closed_form_undiscounted_and_falls_with_a_longer_horizon(diagnose):
    env = diagnose.HighSpeedTraverseEnv
    dt = 1.0 / 20.0  # the env's default control rate
    # Undiscounted, holding 10 m/s over 100 m is 200 steps of (10 - time_weight) * dt, then the bonus.
    value = diagnose.held_speed_value(10.0, 100.0, 1.0)
    assert value == pytest.approx(200 * (10.0 - env.TIME_WEIGHT) * dt + env.SUCCESS_BONUS)
    # Far from the goal the discounted value is the per-step reward over (1 - gamma).
    assert diagnose.held_speed_value(10.0, 1e5, 0.99) == pytest.approx((10.0 - env.TIME_WEIGHT) * dt / 0.01)
    short, long = (diagnose.crash_break_even(10.0, 11.0, 160.0, g) for g in (0.99, 0.999))
    assert 0.0 < long < short < 0.05
    # No gain from speed, no risk worth taking.
    assert diagnose.crash_break_even(10.0, 10.0, 160.0, 0.99) == 0.0


def test_crash_price_prints_each_discount_and_distance(diagnose, capsys):
    diagnose.crash_price([0.99, 0.999], 10.0, 11.0, [80.0])
    lines = capsys.readouterr().out.splitlines()
    assert [line.split(",")[0] for line in lines] == ["gamma 0.99", "gamma 0.999"]
    assert all(re.search(r"worth a \d+\.\d\d% chance of a crash now$", line) for line in lines)


def test_big_ledge_seeds_replay_the_generators_draws(diagnose):
    from rough_terrain_gym.envs.traverse.terrain import ledges, rough

    found = diagnose.big_ledge_seeds(4, first=0)
    assert len(found) == 4 and len({seed for seed, _ in found}) == 4
    for seed, size in found:
        added = ledges(seed, 0.1).y - rough(seed, 0.1).y
        assert added.max() == pytest.approx(size["rise"], abs=1e-9)  # the ledge's top, flat
        assert 4.0 <= size["rise"] <= 6.0 and 5.0 <= size["gap"] <= 7.0 and 1.0 <= size["drop"] <= 2.0
        xs = ledges(seed, 0.1).x
        rising = (xs > size["x0"] + 1.0) & (xs < size["x0"] + 20.0)
        assert np.abs(added[xs < size["x0"] - 1e-9]).max() < 1e-9 < added[rising].min()


def test_climbs_are_the_training_climbs_at_one_angle_and_length(diagnose, capsys):
    profile = diagnose.climb_profile(20.0, 30.0)
    assert profile.name == "climb-20deg-30m" and profile.goal_x == 90.0
    assert profile.height(95.0) == pytest.approx(np.tan(np.radians(20.0)) * 30.0, rel=1e-3)
    diagnose.climbs("full_throttle", 10.0, [20.0])
    lines = capsys.readouterr().out.splitlines()
    # Full throttle climbs 10 deg from rest (20 deg too, tests/envs/traverse/test_vehicle.py).
    assert [line.split(": ")[0] for line in lines] == ["climb-10deg-20m", "incline:10", "incline:10-going-on"]
    going_on, library = diagnose.incline_going_on(25.0), diagnose.incline(25.0)
    assert going_on.goal_x == library.goal_x == 60.0 and going_on.x[-1] == 100.0
    xs = np.linspace(0.0, 60.0, 241)
    # The same ground up to the goal: to 1e-9 m, and to 5 mm in its last 3 m, where the
    # library profile's spline meets its end.
    np.testing.assert_allclose(going_on.height(xs[xs < 57.0]), library.height(xs[xs < 57.0]), atol=1e-9)
    np.testing.assert_allclose(going_on.height(xs), library.height(xs), atol=5e-3)
    assert going_on.height(80.0) == pytest.approx(library.height(60.0) + 20.0 * np.tan(np.radians(25.0)), rel=1e-6)
    assert all(re.match(r"\S+: success \(top speed [\d.]+ m/s\); DFS success", line) for line in lines)
