"""Heightmaps: seeded replay, splits, scenarios and bad input."""

import copy
import math
import re
import time

import numpy as np
import pytest

from rough_terrain_gym.envs.srr.terrain import (
    RESOLUTION,
    REVERSAL_LEAD_IN,
    REVERSAL_SEGMENT,
    REVERSAL_SLOPE_DEG,
    REVERSAL_TRANSITION,
    SCENARIOS,
    TEST_SEEDS,
    TRAIN_SEEDS,
    Heightmap,
    _checked_scenarios,
    _scenario_specs,
    cross_slope_reversals,
    make_terrain,
    rough_terrain,
    scenario,
    terrain_height_gradient,
)


def last_x(terrain):
    """x of the heightmap's last column, m."""
    return terrain.x0 + (terrain.heights.shape[1] - 1) * terrain.resolution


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
        ("reversals:x", "malformed reversals"),
        ("reversals:-3", "terrain seed"),
        ({"seed": 1, "bumpiness": 2}, "takes 'seed'"),
        ({"seed": -1}, "terrain seed"),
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
    for bad in (np.inf, -np.inf):  # the check reads only the map's extremes
        with pytest.raises(ValueError, match="infinite"):
            Heightmap(np.array([[0.0, bad], [0.0, 0.0]]), 0.0, 0.0, 0.1)
    with pytest.raises(ValueError, match="out of range"):
        Heightmap(np.array([[0.0, -2000.0], [0.0, 0.0]]), 0.0, 0.0, 0.1)
    with pytest.raises(ValueError, match="2D grid"):
        Heightmap(np.zeros(5), 0.0, 0.0, 0.1)
    with pytest.raises(ValueError, match="resolution"):
        Heightmap(np.zeros((3, 3)), 0.0, 0.0, 0.0)


def _numpy_rough_terrain(seed, d, length):
    """The rough field as plain numpy array expressions and scalar ``uniform`` draws: the
    generator as it was before its compiled kernel, kept as the kernel's reference. Its bumps'
    exponentials are the C library's (numpy's were the same on the machine the suites were
    recorded on)."""
    rng = np.random.default_rng(seed)
    xs = np.arange(-1.0, length + 1.0 + 0.5 * RESOLUTION, RESOLUTION)
    ys = np.arange(-1.5, 1.5 + 0.5 * RESOLUTION, RESOLUTION)
    Y = np.meshgrid(xs, ys)[1]
    knots = np.linspace(-1.0, length + 1.0, 6)
    signs = np.where(rng.uniform(size=knots.size) < 0.75, 1.0, -1.0).cumprod() * rng.choice([-1.0, 1.0])
    cross = np.interp(xs, knots, signs * rng.uniform(0.6, 1.0, knots.size) * (5.0 + 25.0 * d))
    along = np.interp(xs, knots, rng.uniform(-1.0, 1.0, knots.size) * (4.0 + 14.0 * d))
    grad = np.tan(np.radians(along))
    base = np.concatenate([[0.0], np.cumsum(0.5 * (grad[1:] + grad[:-1]) * np.diff(xs))])
    h = (base - np.interp(0.0, xs, base))[None, :] + np.tan(np.radians(cross))[None, :] * Y
    for count, height, sigma in (
        (int(8 + 12 * d), (0.02, 0.04 + 0.10 * d), (0.25, 0.6)),
        (int(30 * d), (0.01, 0.02 + 0.05 * d), (0.04, 0.08)),
    ):
        for _ in range(count):
            cx, cy, s = rng.uniform(-0.5, length + 0.5), rng.uniform(-0.8, 0.8), rng.uniform(*sigma)
            a = rng.uniform(*height) * rng.choice([-1.0, 1.0])
            res = xs[1] - xs[0]  # what the generator has always divided by (not exactly RESOLUTION)
            i0, i1 = max(int((cx - 4 * s - xs[0]) / res), 0), int((cx + 4 * s - xs[0]) / res) + 2
            j0, j1 = max(int((cy - 4 * s - ys[0]) / res), 0), int((cy + 4 * s - ys[0]) / res) + 2
            # The C library's exp, element by element: numpy's can differ in the last bit on AVX-512.
            gy = np.array([math.exp(v) for v in -((ys[j0:j1] - cy) ** 2) / (2.0 * s * s)])
            gx = np.array([math.exp(v) for v in -((xs[i0:i1] - cx) ** 2) / (2.0 * s * s)])
            h[j0:j1, i0:i1] += a * (gy[:, None] * gx[None, :])
    if rng.uniform() < d:
        cx, depth, width = rng.uniform(1.5, length - 1.5), rng.uniform(0.05, 0.05 + 0.15 * d), rng.uniform(0.3, 0.6)
        h -= depth * np.exp(-((xs - cx) ** 2) / (2.0 * (width / 2.0) ** 2))[None, :]
    return h


@pytest.mark.parametrize("difficulty", [0.0, 0.3, 0.5, 0.85, 1.0])
@pytest.mark.parametrize("length", [3.0, 10.0, 23.7])
def test_the_compiled_generator_makes_the_numpy_expressions_maps_bit_for_bit(difficulty, length):
    """Random terrains replay by name across versions: the kernel must not move a single bit."""
    for seed in (0, 1, 41, 999_999, 1_234_567, 2**63 - 1):
        expected = _numpy_rough_terrain(seed, difficulty, length)
        np.testing.assert_array_equal(rough_terrain(seed, difficulty, length).heights, expected, strict=True)


# ---------------------------------------------------------------- hardening


QUICK = 5.0
"""s: a refusal must come before any of the work it refuses (a map of 1e9 m would take minutes or
exhaust memory); generous, because a loaded CI machine can stall a millisecond refusal for most of a second."""
BAD_NUMBERS = [math.nan, math.inf, -math.inf, 1e9, -1e9, True, False, np.bool_(True), "1", None, 1 + 0j]
VALID = {"seed": 3, "difficulty": 0.5, "length": 10.0}


def _refused_quickly(call, name):
    start = time.perf_counter()
    with pytest.raises(ValueError) as err:
        call()
    assert time.perf_counter() - start < QUICK
    message = str(err.value)
    assert name in message and "np." not in message and "\n" not in message, message
    return message


@pytest.mark.parametrize("value", BAD_NUMBERS, ids=repr)
@pytest.mark.parametrize("param", sorted(VALID))
def test_every_rough_terrain_parameter_refuses_bad_numbers_by_name_at_once(param, value):
    _refused_quickly(lambda: rough_terrain(**(VALID | {param: value})), param)
    if param != "length":  # the mapping spec takes seed and difficulty; length is make_terrain's
        _refused_quickly(lambda: make_terrain({"seed": 3, "difficulty": 0.5} | {param: value}), param)
    else:
        _refused_quickly(lambda: make_terrain({"seed": 3}, length=value), param)


@pytest.mark.parametrize("param", sorted(VALID))
def test_every_rough_terrain_parameter_takes_numpy_scalars(param):
    plain = rough_terrain(**VALID)
    value = VALID[param]
    kinds = (np.int64, np.uint32) if isinstance(value, int) else (np.float32, np.float64)
    kinds += (np.int64,) if float(value).is_integer() else ()
    for kind in kinds:
        terrain = rough_terrain(**(VALID | {param: kind(value)}))
        np.testing.assert_array_equal(terrain.heights, plain.heights)
        assert terrain.name == plain.name


@pytest.mark.parametrize(
    "spec, name",
    [
        ("random:-1", "seed"),
        ("random:1:nan", "difficulty"),
        ("random:1:inf", "difficulty"),
        ("random:1:2", "difficulty"),
        ("random:1:-0.1", "difficulty"),
        ("random:1:0.5:3", "malformed"),
        ("random:", "malformed"),
        ("random:1.5", "malformed"),
        ("random:True", "malformed"),
        ("random:1:", "malformed"),
    ],
)
def test_bad_random_strings_are_refused_by_name(spec, name):
    _refused_quickly(lambda: make_terrain(spec), name)


def test_every_length_builds_a_terrain_or_is_refused_by_name():
    """Difficulty 1 always digs the ditch, which needs 1.5 m at either end of the path."""
    for length in [0.5, 1.0, 2.0, 2.99, 3.0, 4.0, 50.0, 200.0, 200.01, 1e4]:
        for seed in range(3):
            try:
                terrain = rough_terrain(seed, 1.0, length)
            except ValueError as err:
                assert "length" in str(err)
                assert length < 3.0 or length > 200.0
            else:
                assert last_x(terrain) >= length and np.all(np.isfinite(terrain.heights))


@pytest.mark.parametrize("difficulty", [0.123456789, 1 / 3, np.float32(0.3), 0.6, 1])
def test_a_random_terrains_name_replays_it(difficulty):
    terrain = rough_terrain(11, difficulty)
    np.testing.assert_array_equal(make_terrain(terrain.name).heights, terrain.heights)
    np.testing.assert_array_equal(make_terrain({"seed": 11, "difficulty": difficulty}).heights, terrain.heights)


@pytest.mark.parametrize(
    "heights, x0, y0, resolution, name",
    [
        (np.broadcast_to(0.0, (100_000, 100_000)), 0.0, 0.0, 0.1, "cells"),
        (np.broadcast_to(0.0, (2, 10**9)), 0.0, 0.0, 0.1, "cells"),
        (np.zeros((3, 3), dtype=bool), 0.0, 0.0, 0.1, "numbers"),
        (np.array([["a", "b"], ["c", "d"]]), 0.0, 0.0, 0.1, "numbers"),
        ([[0.0, 1.0], [1.0]], 0.0, 0.0, 0.1, "2D grid"),
        (np.full((3, 3), 1e300), 0.0, 0.0, 0.1, "height"),
        (np.zeros((3, 3)), math.nan, 0.0, 0.1, "x0"),
        (np.zeros((3, 3)), 0.0, math.inf, 0.1, "y0"),
        (np.zeros((3, 3)), 1e300, 0.0, 0.1, "x0"),
        (np.zeros((3, 3)), True, 0.0, 0.1, "x0"),
        (np.zeros((3, 3)), 0.0, "0", 0.1, "y0"),
        (np.zeros((3, 3)), 0.0, 0.0, 0.0, "resolution"),
        (np.zeros((3, 3)), 0.0, 0.0, -0.1, "resolution"),
        (np.zeros((3, 3)), 0.0, 0.0, math.nan, "resolution"),
        (np.zeros((3, 3)), 0.0, 0.0, 5e-324, "resolution"),
        (np.zeros((3, 3)), 0.0, 0.0, math.inf, "resolution"),
        (np.zeros((3, 3)), 0.0, 0.0, True, "resolution"),
    ],
)
def test_a_bad_heightmap_is_refused_by_name_before_it_is_copied(heights, x0, y0, resolution, name):
    _refused_quickly(lambda: Heightmap(heights, x0, y0, resolution), name)


def test_a_heightmap_takes_numpy_scalars_as_plain_floats():
    terrain = Heightmap(np.zeros((3, 4), dtype=np.int32), np.float32(0.5), np.int64(-1), np.float64(0.25))
    assert (terrain.x0, terrain.y0, terrain.resolution) == (0.5, -1.0, 0.25)
    assert all(type(v) is float for v in (terrain.x0, terrain.y0, terrain.resolution))
    assert terrain.heights.dtype == np.float64 and last_x(terrain) == 1.25


@pytest.mark.parametrize("x, y", [(math.nan, 0.5), (0.5, math.nan), (math.nan, math.nan)])
def test_a_nan_position_reads_nan_and_nothing_off_the_map(x, y):
    heights = np.arange(12.0).reshape(3, 4)
    assert all(math.isnan(v) for v in terrain_height_gradient(heights, 0.0, 0.0, 1.0, x, y))
    far = terrain_height_gradient(heights, 0.0, 0.0, 1.0, 1e300, -1e300)  # clamped to a corner
    assert far == pytest.approx((heights[0, -1], 0.0, 0.0), abs=1e-5)


def test_the_shipped_scenario_yaml_passes_its_check():
    specs = _scenario_specs()
    assert set(specs) == set(SCENARIOS)
    for name in SCENARIOS:
        assert np.all(np.isfinite(scenario(name).heights))


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda s: s["hillside"].pop("ramp_end"), "takes"),
        (lambda s: s["flat"].update(slope=1.0), "takes"),
        (lambda s: s["ditch_hill"].update(ditch_x=True), "ditch_hill.ditch_x"),
        (lambda s: s["ditch_hill"].update(hill_height="0.2"), "ditch_hill.hill_height"),
        (lambda s: s["forward_descent"].update(max_slope_deg=math.nan), "forward_descent.max_slope_deg"),
        (lambda s: s["flat"].update(length=0.0), "flat.length"),
        (lambda s: s.update(flat=[1, 2]), "'flat'"),
    ],
)
def test_a_bad_scenario_yaml_value_is_refused_by_name(change, message):
    specs = copy.deepcopy(_scenario_specs())
    change(specs)
    with pytest.raises(ValueError, match=re.escape(message)):
        _checked_scenarios(specs, "srr_terrain.yml")
    with pytest.raises(ValueError, match="must map scenario names"):
        _checked_scenarios([specs], "srr_terrain.yml")


@pytest.mark.parametrize("seed", [0, 7, 1_000_003])
def test_reversals_are_level_then_flip_their_cross_slope_over_less_than_a_wheelbase(seed):
    """The cross-slope, read off the map as dh/dy at each column: 0 over the lead-in, then
    +-35 deg, flipping sign at each edge, each flip over 0.3 m, edges 0.8-1.6 m apart."""
    terrain = cross_slope_reversals(seed)
    assert terrain.name == f"reversals:{seed}"
    assert make_terrain(terrain.name).heights.tobytes() == terrain.heights.tobytes()
    xs = terrain.x0 + terrain.resolution * np.arange(terrain.heights.shape[1])
    width = terrain.resolution * (terrain.heights.shape[0] - 1)
    slope = np.degrees(np.arctan((terrain.heights[-1] - terrain.heights[0]) / width))
    assert np.all(np.abs(slope[xs < REVERSAL_LEAD_IN - REVERSAL_TRANSITION / 2 - 1e-9]) < 1e-9)
    full = np.abs(np.abs(slope) - REVERSAL_SLOPE_DEG) < 1e-6
    steady = slope[full & (xs > REVERSAL_LEAD_IN)]
    flips = np.flatnonzero(np.diff(np.sign(steady)) != 0)
    assert len(flips) >= 10 / REVERSAL_SEGMENT[1] - 2
    # every column not at full slope lies in a transition: within 0.1 m of a sign change or the lead-in's
    crossing = xs[np.flatnonzero(np.diff(np.sign(slope)) != 0)]
    partial = xs[~full & (xs > REVERSAL_LEAD_IN + REVERSAL_TRANSITION / 2) & (xs < 10.0)]
    near = np.min(np.abs(partial[:, None] - crossing[None, :]), axis=1)
    assert np.all(near <= REVERSAL_TRANSITION / 2 + RESOLUTION)  # a crossing is located to a column
    gaps = np.diff(crossing[crossing > REVERSAL_LEAD_IN])
    assert np.all(gaps >= REVERSAL_SEGMENT[0] - RESOLUTION) and np.all(gaps <= REVERSAL_SEGMENT[1] + RESOLUTION)
    assert cross_slope_reversals(seed + 1).heights.tobytes() != terrain.heights.tobytes()
