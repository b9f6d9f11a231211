"""Heightmaps: seeded replay, splits, scenarios and bad input."""

import math

import numpy as np
import pytest

from envs.srr.terrain import (
    RESOLUTION,
    SCENARIOS,
    TEST_SEEDS,
    TRAIN_SEEDS,
    Heightmap,
    make_terrain,
    rough_terrain,
    scenario,
)


def test_same_seed_same_terrain_and_different_seeds_differ():
    a, b = rough_terrain(7, 0.6), rough_terrain(7, 0.6)
    np.testing.assert_array_equal(a.heights, b.heights)
    assert not np.array_equal(a.heights, rough_terrain(8, 0.6).heights)
    assert a.name == "random:7:0.6"
    np.testing.assert_array_equal(make_terrain(a.name).heights, a.heights)  # the name replays it


def test_difficulty_knob_roughens_the_ground():
    def roughness(d):
        return np.mean([np.std(np.diff(rough_terrain(s, d).heights, axis=0)) for s in range(8)])

    assert roughness(0.0) < roughness(0.5) < roughness(1.0)


def test_train_and_test_seed_ranges_are_disjoint():
    assert set(range(TRAIN_SEEDS.start, TRAIN_SEEDS.stop)).isdisjoint(range(TEST_SEEDS.start, TEST_SEEDS.stop))


def test_bilinear_height_is_exact_on_a_plane():
    xs = np.arange(0, 2, RESOLUTION)
    ys = np.arange(-1, 1, RESOLUTION)
    X, Y = np.meshgrid(xs, ys)
    plane = Heightmap(0.3 * X - 0.2 * Y + 1.0, float(xs[0]), float(ys[0]), RESOLUTION)
    x, y = np.array([0.333, 1.001, 1.5]), np.array([-0.77, 0.1234, 0.5])
    np.testing.assert_allclose(plane.height(x, y), 0.3 * x - 0.2 * y + 1.0, atol=1e-12)


def test_scenarios_have_the_shapes_the_thesis_describes():
    assert set(SCENARIOS) == {"flat", "hillside", "ditch_hill", "forward_descent"}
    assert np.all(scenario("flat").heights == 0)
    hill = scenario("hillside")
    x_peak = 5.0
    slope = (hill.height(x_peak, 0.5) - hill.height(x_peak, -0.5)) / 1.0
    assert math.degrees(math.atan(slope)) == pytest.approx(28.0, abs=1.5)  # the bumps ride on it
    descent = scenario("forward_descent")
    grade = (descent.height(9.5, 0.0) - descent.height(9.0, 0.0)) / 0.5
    assert math.degrees(math.atan(-grade)) == pytest.approx(44.0, abs=0.1)
    ditch = scenario("ditch_hill")
    assert ditch.height(3.0, 0.0) < ditch.height(1.5, 0.0) - 0.2 < ditch.height(7.0, 0.0) - 0.4


@pytest.mark.parametrize(
    "spec, message",
    [
        ("nowhere", "unknown SRR terrain scenario"),
        ("random:x", "malformed"),
        ({"seed": 1, "bumpiness": 2}, "takes 'seed'"),
        ({"seed": -1}, "non-negative"),
        ({"seed": 1, "difficulty": 2.0}, "difficulty"),
        (3.5, "cannot make a terrain"),
    ],
)
def test_bad_specs_raise_value_error_naming_the_problem(spec, message):
    with pytest.raises(ValueError, match=message):
        make_terrain(spec)


def test_heightmap_refuses_nan_and_bad_shapes():
    with pytest.raises(ValueError, match="NaN"):
        Heightmap(np.array([[0.0, np.nan], [0.0, 0.0]]), 0.0, 0.0, 0.1)
    with pytest.raises(ValueError, match="2D grid"):
        Heightmap(np.zeros(5), 0.0, 0.0, 0.1)
    with pytest.raises(ValueError, match="resolution"):
        Heightmap(np.zeros((3, 3)), 0.0, 0.0, 0.0)
