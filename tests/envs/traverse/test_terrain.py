"""Terrain profiles: library, explicit and CSV input, and the errors bad input gets."""

import inspect
import math
import os
import threading
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.interpolate import CubicSpline

from rough_terrain_gym.envs.traverse.terrain import (
    LEAD_IN,
    LIBRARY,
    MAX_CSV_LINE,
    MAX_HEIGHT,
    MAX_LENGTH,
    MAX_POINTS,
    MIN_SPACING,
    RANDOM_GENERATORS,
    RUN_OUT,
    SEGMENT_LENGTH,
    TerrainProfile,
    make_profile,
)

QUICK = 5.0
"""s: a refusal must come before any of the work it refuses (which takes minutes); generous, because a loaded
CI machine can stall a millisecond refusal for most of a second."""
VALID = {"seed": 3}
"""Values for the generator parameters that have no default."""
NUMERIC = [(name, p) for name, fn in sorted(LIBRARY.items()) for p in inspect.signature(fn).parameters]
"""Every (generator, parameter) of the library."""


def _valid_args(name):
    params = inspect.signature(LIBRARY[name]).parameters
    return {p: VALID[p] if params[p].default is inspect.Parameter.empty else params[p].default for p in params}


def _refused_quickly(call, *names):
    start = time.perf_counter()
    with pytest.raises(ValueError) as err:
        call()
    elapsed = time.perf_counter() - start
    assert elapsed < QUICK, f"refused after {elapsed:.2f} s"
    message = str(err.value)
    assert any(n in message for n in names), message
    assert "np." not in message and "\n" not in message, message
    return message


@pytest.mark.parametrize("name", sorted(LIBRARY))
def test_every_library_profile_builds(name):
    spec = f"{name}:3:0.7" if name in RANDOM_GENERATORS else name
    profile = make_profile(spec)
    x0, dx, ys = profile.polyline()
    assert np.all(np.isfinite(ys)) and dx == pytest.approx(0.05)
    assert profile.goal_x > 0


def test_spline_passes_through_its_points_and_parameters_parse():
    profile = make_profile({"x": [0.0, 10.0, 20.0, 30.0], "y": [0.0, 2.0, 1.0, 0.0]})
    np.testing.assert_allclose(profile.height(np.array([0.0, 10.0, 20.0, 30.0])), [0.0, 2.0, 1.0, 0.0], atol=1e-12)
    steep = make_profile("incline:25")
    assert np.degrees(np.arctan(steep.slope(40.0))) == pytest.approx(25.0, abs=1e-6)
    a, b = make_profile("rough:5:0.5"), make_profile("rough:5:0.5")
    np.testing.assert_array_equal(a.y, b.y)


@pytest.mark.parametrize(
    "spec",
    ["flat", "flat:40", "incline:25", "incline:-7.3:200", "rough:5:0.5", "rough:8:0.123456789:300", "single_hill"],
)
def test_a_library_profiles_name_replays_it(spec):
    profile = make_profile(spec)
    again = make_profile(profile.name)
    np.testing.assert_array_equal(again.x, profile.x)
    np.testing.assert_array_equal(again.y, profile.y)


def test_a_name_replays_numpy_parameters_exactly():
    profile = LIBRARY["rough"](np.int64(5), np.float32(0.3))
    np.testing.assert_array_equal(make_profile(profile.name).y, profile.y)


def test_csv_profile(tmp_path):
    path = tmp_path / "ground.csv"
    path.write_text("x,y\n0,0\n5,1\n10,0\n")
    profile = make_profile(str(path))
    assert profile.goal_x == 10.0 and profile.height(5.0) == pytest.approx(1.0)


@pytest.mark.parametrize(
    "spec, message",
    [
        ({"x": [0.0, 2.0, 1.0], "y": [0.0, 0.0, 0.0]}, "increase strictly"),
        ({"x": [0.0, 1.0, 2.0], "y": [0.0, float("nan"), 0.0]}, "not finite"),
        ({"x": [0.0], "y": [0.0]}, "at least 2 points"),
        ({"x": [0.0, 1.0], "y": [0.0]}, "equal length"),
        ({"x": [0.0, 1.0], "z": [0.0, 1.0]}, "takes 'x', 'y'"),
        ("volcano", "unknown terrain"),
        ("incline:steep", "malformed"),
        ("incline:80", "angle_deg"),
        ("flat:1:2", "wrong number of parameters"),
        ("missing.csv", "does not exist"),
    ],
)
def test_bad_terrain_raises_value_error_saying_which(spec, message):
    with pytest.raises(ValueError, match=message):
        make_profile(spec)


def test_malformed_csv(tmp_path):
    path = tmp_path / "bad.csv"
    path.write_text("a,b\n1,2\n")
    with pytest.raises(ValueError, match="columns x,y"):
        make_profile(str(path))
    path.write_text("x,y\n0,0\n1,oops\n")
    with pytest.raises(ValueError, match="non-numeric"):
        make_profile(str(path))
    path.write_text("x,y\n0,0\n1,1,1\n")
    with pytest.raises(ValueError, match="more cells"):
        make_profile(str(path))


def test_profile_is_immutable_data():
    profile = TerrainProfile(np.array([0.0, 1.0]), np.array([0.0, 1.0]))
    with pytest.raises(AttributeError):
        profile.goal_x = 3.0


# ---------------------------------------------------------------- generator parameters (defects 1, 4, 7)


@pytest.mark.parametrize(
    "spec",
    ["rough:1:0.5:2e7", "incline:0:1e8", "incline:20:1e9", "flat:1e12", "flat:nan", "incline:nan", "rough:1:nan"],
)
def test_oversized_or_nan_library_specs_are_refused_at_once(spec):
    _refused_quickly(lambda: make_profile(spec), "length", "angle_deg", "difficulty")


BAD_NUMBERS = [math.nan, math.inf, -math.inf, 1e12, -1e12, 2e7, True, False, np.bool_(True), "1", None, 1 + 0j]


@pytest.mark.parametrize("value", BAD_NUMBERS, ids=repr)
@pytest.mark.parametrize("name, param", NUMERIC)
def test_every_generator_parameter_refuses_bad_numbers_by_name_at_once(name, param, value):
    args = _valid_args(name) | {param: value}
    _refused_quickly(lambda: LIBRARY[name](**args), param)


@pytest.mark.parametrize("name, param", NUMERIC)
def test_every_generator_parameter_takes_numpy_scalars(name, param):
    args = _valid_args(name)
    plain = LIBRARY[name](**args)
    # Values exactly representable in each type, so that the profile must come out the same.
    value = args[param]
    kinds = (np.int64, np.uint16) if isinstance(value, int) else (np.float32, np.float64)
    kinds += (np.int64,) if float(value).is_integer() else ()
    for kind in kinds:
        profile = LIBRARY[name](**(args | {param: kind(args[param])}))
        np.testing.assert_array_equal(profile.y, plain.y)
        assert profile.name == plain.name


@pytest.mark.parametrize(
    "name", [n for n, fn in sorted(LIBRARY.items()) if "length" in inspect.signature(fn).parameters]
)
def test_every_length_builds_a_profile_or_is_refused_by_name(name):
    """Over the whole range, from too short for the generator to far past MAX_LENGTH."""
    from rough_terrain_gym.envs.traverse.terrain import FEATURE_SPAN, LONG_CLIMB_RUN_M, ROUGH_START

    spans = {"features": FEATURE_SPAN, "ledges": FEATURE_SPAN, "ledges_long_climbs": LONG_CLIMB_RUN_M[1] + 3.0}
    shortest = ROUGH_START + 5.0 + spans[name] if name in spans else 20.0  # room for a feature
    for length in [*np.geomspace(1e-9, 2 * MAX_LENGTH, 25), 10.0, 15.0, 19.99, 20.0, MAX_LENGTH, -1.0, 0.0]:
        args = _valid_args(name) | {"length": float(length)}
        try:
            profile = LIBRARY[name](**args)
        except ValueError as err:
            assert "length" in str(err)
            assert length < shortest or (length == shortest == 20.0) or length > MAX_LENGTH or "rises" in str(err)
        else:
            assert 0 < length <= MAX_LENGTH
            assert profile.x[-1] == pytest.approx(length) and np.all(np.isfinite(profile.polyline()[2]))


def test_an_incline_too_high_is_refused_by_its_parameters():
    message = _refused_quickly(lambda: make_profile("incline:59:5000"), "angle_deg")
    assert "length" in message


# ---------------------------------------------------------------- the built spline (defect 2)


def test_a_spline_overshooting_the_height_limit_is_refused():
    message = _refused_quickly(lambda: make_profile({"x": [0, 0.001, 20], "y": [0, 999, 0]}), "height")
    assert f"{MAX_HEIGHT:g}" in message and "e+06" in message  # the height it reached, and the limit


def test_the_spline_is_bounded_between_the_polylines_samples_too():
    """A plateau at the limit whose spline bulges past it only between two polyline samples."""
    x, y = [0.0, 9.998, 10.0, 10.002, 40.0], [0.0, MAX_HEIGHT, MAX_HEIGHT, MAX_HEIGHT, 0.0]
    # The premise, from scipy directly: the polyline stays within the limit, the curve does not.
    xs = np.concatenate([[x[0] - LEAD_IN, x[0] - LEAD_IN / 2], x, [x[-1] + RUN_OUT / 2, x[-1] + RUN_OUT]])
    spline = CubicSpline(xs, np.concatenate([[y[0]] * 2, y, [y[-1]] * 2]), bc_type="clamped")
    grid = xs[0] + SEGMENT_LENGTH * np.arange(int(math.ceil((xs[-1] - xs[0]) / SEGMENT_LENGTH)) + 1)
    assert np.abs(spline(np.clip(grid, xs[0], xs[-1]))).max() <= MAX_HEIGHT
    assert np.abs(spline(np.linspace(9.99, 10.01, 20001))).max() > MAX_HEIGHT
    with pytest.raises(ValueError, match="reaches height"):
        make_profile({"x": x, "y": y})


def _dense(profile):
    """x over the whole surface, 64 samples between any two knots: the spline's extrema too."""
    xs = profile._ext[0]
    return np.concatenate([np.linspace(a, b, 64) for a, b in zip(xs[:-1], xs[1:])])


# Knots within the limits: steps from just over MIN_SPACING (a little over, for x's rounding) up.
STEPS = st.one_of(st.floats(1.01 * MIN_SPACING, 1e-3), st.floats(1e-3, 1.0), st.floats(1.0, 300.0))
HEIGHTS = st.one_of(st.floats(-MAX_HEIGHT, MAX_HEIGHT), st.sampled_from([-MAX_HEIGHT, 0.0, MAX_HEIGHT]))


@settings(max_examples=50, deadline=None)
@given(
    x0=st.floats(-100.0, 100.0),
    steps=st.lists(STEPS, min_size=1, max_size=10),
    ys=st.lists(HEIGHTS, min_size=11, max_size=11),
)
def test_random_splines_are_refused_by_name_or_stay_finite_and_within_the_height_limit(x0, steps, ys):
    x = x0 + np.concatenate([[0.0], np.cumsum(steps)])
    y = np.array(ys[: x.size])
    try:
        profile = make_profile({"x": x.tolist(), "y": y.tolist()})
    except ValueError as err:
        assert "terrain" in str(err), str(err)  # ours, not numpy's or scipy's words
        return
    _x0, _dx, line = profile.polyline()
    assert np.all(np.isfinite(line)) and np.abs(line).max() <= MAX_HEIGHT
    assert np.abs(profile.height(_dense(profile))).max() <= MAX_HEIGHT


# ---------------------------------------------------------------- points: count, spacing, types (3, 4, 7)


@pytest.mark.parametrize(
    "points",
    [lambda: [0.0] * 10**7, lambda: np.broadcast_to(0.0, (10**7,)), lambda: range(10**12)],  # made per test
    ids=["list", "array view", "range"],
)
@pytest.mark.parametrize("key", ["x", "y"])
def test_too_many_points_are_refused_before_any_conversion(key, points):
    spec = {"x": [0.0, 1.0], "y": [0.0, 1.0]} | {key: points()}
    message = _refused_quickly(lambda: make_profile(spec), f"'{key}'")
    assert str(MAX_POINTS) in message


def test_max_points_build_and_one_more_is_refused():
    x = np.linspace(0.0, MAX_LENGTH, MAX_POINTS)
    assert TerrainProfile(x, np.zeros_like(x)).x.size == MAX_POINTS
    x = np.linspace(0.0, MAX_LENGTH, MAX_POINTS + 1)
    with pytest.raises(ValueError, match=str(MAX_POINTS)):
        TerrainProfile(x, np.zeros_like(x))


@pytest.mark.parametrize("y", [[0.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 2.0, 3.0]])
@pytest.mark.parametrize("step", [5e-324, 1e-300, 1e-12, MIN_SPACING / 2])
def test_points_closer_than_the_minimum_spacing_are_refused_by_name(step, y):
    message = _refused_quickly(lambda: make_profile({"x": [0.0, step, 1.0], "y": y}), "x[0]")
    assert f"{MIN_SPACING:g}" in message


def test_points_at_the_minimum_spacing_build():
    profile = make_profile({"x": [0.0, MIN_SPACING, 1.0], "y": [0.0, 0.0, 0.0]})
    assert np.all(profile.polyline()[2] == 0.0)


NOT_NUMBERS = [
    "abc",
    b"ab",
    5,
    None,
    {"a": 1},
    [[0.0, 1.0], [2.0, 3.0]],
    [[0.0], [1.0, 2.0]],
    [0.0, "a", 2.0],
    [0.0, None, 2.0],
    [True, 2.0, 3.0],
    [0.0, np.bool_(True), 3.0],
    np.array([True, False, True]),
    np.array(["a", "b", "c"]),
    np.zeros((3, 1)),
    np.float64(1.0),
]


@pytest.mark.parametrize("value", NOT_NUMBERS, ids=repr)
@pytest.mark.parametrize("key", ["x", "y"])
def test_points_that_are_not_a_list_of_numbers_are_refused_naming_the_key(key, value):
    spec = {"x": [0.0, 1.0, 2.0], "y": [0.0, 1.0, 0.0]} | {key: value}
    _refused_quickly(lambda: make_profile(spec), f"'{key}'")


def test_points_take_any_numeric_sequence():
    expected = make_profile({"x": [0.0, 1.0, 2.0], "y": [0.0, 1.0, 0.0]})
    for x, y in [
        ((0, 1, 2), (0, 1, 0)),
        (np.arange(3), np.array([0, 1, 0], np.int8)),
        ([np.float32(0), 1, 2], [0, 1, 0]),
    ]:
        np.testing.assert_array_equal(
            make_profile({"x": x, "y": y}).height(np.linspace(-5, 5, 11)), expected.height(np.linspace(-5, 5, 11))
        )


# ---------------------------------------------------------------- goal_x (defect 5)


@pytest.mark.parametrize(
    "goal",
    [math.nan, math.inf, -math.inf, 1e9, np.float64(-1e9), 0.0, -0.5, 30.0 + 1e-9, 30.0 + RUN_OUT, True, "10"],
    ids=repr,
)
def test_goal_x_must_lie_past_the_first_point_and_at_most_at_the_last(goal):
    spec = {"x": [0.0, 10.0, 20.0, 30.0], "y": [0.0, 2.0, 1.0, 0.0], "goal_x": goal}
    _refused_quickly(lambda: make_profile(spec), "goal_x")


@pytest.mark.parametrize("goal", [1e-9, 15, 29.5, 30.0, np.float32(12.5), np.int64(20)], ids=repr)
def test_goal_x_on_the_mapped_ground_is_taken_as_a_plain_float(goal):
    profile = make_profile({"x": [0.0, 10.0, 20.0, 30.0], "y": [0.0, 2.0, 1.0, 0.0], "goal_x": goal})
    assert type(profile.goal_x) is float and profile.goal_x == float(goal)


# ---------------------------------------------------------------- CSV files (defects 3, 6)


def test_a_csv_with_a_byte_order_mark_reads_its_header(tmp_path):
    path = tmp_path / "excel.csv"
    path.write_bytes(b"\xef\xbb\xbfx,y\r\n0,0\r\n5,1\r\n10,0\r\n")
    assert make_profile(path).height(5.0) == pytest.approx(1.0)


def test_a_csv_may_have_other_columns_and_blank_lines(tmp_path):
    path = tmp_path / "more.csv"
    path.write_text("note,y,x\nstart,0,0\n\n,1,5\n,0,10\n")
    profile = make_profile(path)
    assert profile.goal_x == 10.0 and profile.height(5.0) == pytest.approx(1.0)


def test_a_missing_csv_does_not_exist_and_a_directory_is_not_a_regular_file(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        make_profile(tmp_path / "missing.csv")
    with pytest.raises(ValueError, match="does not exist"):
        make_profile(tmp_path / "missing" / "ground.csv")
    folder = tmp_path / "folder.csv"
    folder.mkdir()
    with pytest.raises(ValueError, match="is not a regular file"):
        make_profile(str(folder))


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs here")
def test_a_fifo_is_refused_without_being_opened(tmp_path):
    fifo = tmp_path / "pipe.csv"
    os.mkfifo(fifo)
    outcome = []

    def attempt():
        try:
            make_profile(str(fifo))
        except ValueError as err:
            outcome.append(str(err))

    worker = threading.Thread(target=attempt, daemon=True)  # opening a FIFO would block it forever
    worker.start()
    worker.join(QUICK)
    assert outcome and "is not a regular file" in outcome[0], "make_profile blocked on the FIFO"


@pytest.mark.parametrize(
    "content, message",
    [
        (b"x,y\n0,0\n1,\xe9\n2,0\n", "not UTF-8"),
        (b"\xff\xfex\x00,\x00y\x00\n\x00", "not UTF-8"),  # UTF-16
        (b"x,y\n0,0\n1,\x001\n", "line 3"),
        (b"x,y\n0,0\n" + b"1" * (10 * MAX_CSV_LINE), "longer than"),
        (b'x,y\n0,0\n"1,1\n2,2\n', "line"),
        (b"", "header"),
        (b"x,x,y\n0,0,0\n", "more than one"),
    ],
)
def test_a_bad_csv_gets_a_one_line_value_error(tmp_path, content, message):
    path = tmp_path / "bad.csv"
    path.write_bytes(content)
    found = _refused_quickly(lambda: make_profile(path), message)
    assert str(path) in found


def test_a_csv_is_read_only_up_to_max_points(tmp_path):
    """Rows past the cap are never read: garbage there gets the cap's error, not its own."""
    path = tmp_path / "long.csv"
    rows = "".join(f"{0.05 * i:.2f},0\n" for i in range(MAX_POINTS + 1))
    path.write_text("x,y\n" + rows + "oops,oops\n" * 1000)
    with pytest.raises(ValueError, match=f"more than {MAX_POINTS} points"):
        make_profile(path)
    path.write_text("x,y\n" + rows.split("\n", 1)[1])  # exactly MAX_POINTS rows
    assert make_profile(path).x.size == MAX_POINTS
    path.write_text("x,y\n0,0\n" + "\n" * (2 * MAX_POINTS) + "oops\n")  # blank lines count too
    with pytest.raises(ValueError, match="lines"):
        make_profile(path)


@pytest.mark.parametrize("spec", ["flat", "incline:25", "single_hill", "two_ramps", "hill_ditch", "rough:3:0.8"])
def test_the_compiled_heights_are_height_bit_for_bit(spec):
    """The observation's look-ahead reads the pieces in compiled code: the same numbers as
    scipy's spline (or numpy's interp for two points), at random x, at every break and at
    both ends and beyond."""
    from rough_terrain_gym.envs.traverse.terrain import heights_at

    profile = make_profile(spec)
    breaks, coefficients = profile.pieces()
    rng = np.random.default_rng(5)
    xs = np.concatenate([rng.uniform(profile.x[0] - 60, profile.x[-1] + 60, 3000), breaks, profile.x, [-1e9, 1e9]])
    expected = np.asarray(profile.height(xs))
    assert np.array_equal(heights_at(breaks, coefficients, xs, np.empty_like(xs)), expected)


# ---------------------------------------------------------------- the features training distribution (issue 14)


def _feature_of(seed: int, difficulty: float = 0.3):
    """The feature ``features(seed)`` adds to ``rough(seed)``'s ground: its x and heights."""
    from rough_terrain_gym.envs.traverse.terrain import features, rough

    with_feature, ground = features(seed, difficulty), rough(seed, difficulty)
    np.testing.assert_array_equal(with_feature.x, ground.x)
    return ground.x, with_feature.y - ground.y


def test_features_is_rough_ground_plus_one_feature_inside_its_span():
    from rough_terrain_gym.envs.traverse.terrain import FEATURE_SPAN, ROUGH_START

    plain = 0
    for seed in range(60):
        xs, added = _feature_of(seed)
        moved = np.flatnonzero(np.abs(added) > 1e-9)
        if moved.size == 0:
            plain += 1  # "none": the very profile rough(seed) makes
            continue
        assert xs[moved[0]] >= ROUGH_START - 0.25  # ramps are smoothed over one point
        # A climb leaves a plateau to the end; anything else is back to the ground within its span.
        if not np.allclose(added[xs > xs[moved[0]] + FEATURE_SPAN], added[-1]):
            raise AssertionError(f"seed {seed}: the feature changes past its {FEATURE_SPAN} m span")
    # FEATURES gives "none" 40 %: 60 draws land within 12 to 36 about as surely as anything.
    assert 12 <= plain <= 36


def test_each_kind_of_feature_has_its_library_shape():
    from rough_terrain_gym.envs.traverse import terrain as t
    from rough_terrain_gym.envs.traverse.terrain import FEATURE_SPAN

    xs = np.linspace(0.0, 100.0, 401)
    for seed in range(30):
        rng = np.random.default_rng(seed)
        hill = t._big_hill(rng, xs, 20.0)
        assert 2.0 <= hill.max() <= 7.0 and np.abs(np.gradient(hill, xs)).max() <= math.tan(math.radians(26.2))
        assert hill[xs <= 20.0].max() == 0.0 and hill[xs >= 20.0 + FEATURE_SPAN].max() == 0.0
        ramps = t._ramps(rng, xs, 20.0)
        assert 0.5 < ramps.max() <= 2.0 and ramps.min() >= 0.0 and ramps[xs < 19.0].max() == 0.0
        ledge = t._ledge_ditch(rng, xs, 20.0)
        top = ledge[(xs > 40.0) & (xs < 42.0)].max()
        assert 2.0 <= top <= 5.0 and ledge.min() < top - 1.0  # a ditch below the ledge
        assert abs(ledge[-1]) < 1e-9 and ledge[xs < 20.0].max() == 0.0
        climb = t._climb(rng, xs, 20.0)
        steepest = math.degrees(math.atan(np.diff(climb).max() / 0.25))
        assert 8.0 - 0.5 <= steepest <= 25.0 + 0.5
        assert np.diff(climb).min() >= 0.0 and np.ptp(climb[xs > 20.0 + 30.0 + 3.5]) < 1e-9  # then level


def test_a_climb_rises_its_grade_times_its_run_then_levels():
    from rough_terrain_gym.envs.traverse import terrain as t
    from rough_terrain_gym.envs.traverse.terrain import climb_heights

    xs = np.linspace(0.0, 100.0, 401)
    grade = math.tan(math.radians(20.0))
    climb = climb_heights(xs, 10.0, grade, 45.0)
    # The 3 m eases in and out are the same shape, so the rise is the full grade's over the run.
    assert climb[-1] == pytest.approx(grade * 45.0, rel=1e-3)
    middle = (xs > 14.0) & (xs < 51.0)
    np.testing.assert_allclose(np.diff(climb)[middle[1:]] / 0.25, grade, rtol=1e-12)
    assert climb[xs <= 10.0].max() == 0.0 and np.ptp(climb[xs >= 10.0 + 45.0 + 3.0]) < 1e-9
    rng, again = np.random.default_rng(3), np.random.default_rng(3)
    grade, run = math.tan(math.radians(again.uniform(8.0, 25.0))), again.uniform(10.0, 30.0)
    np.testing.assert_array_equal(t._climb(rng, xs, 20.0), climb_heights(xs, 20.0, grade, run))


def test_features_name_replays_it_and_short_profiles_are_refused():
    from rough_terrain_gym.envs.traverse.terrain import features

    profile = features(7, 0.45)
    assert profile.name == "features:7:0.45"
    np.testing.assert_array_equal(make_profile(profile.name).y, profile.y)
    np.testing.assert_array_equal(make_profile("features:7:0.45:150").x, features(7, 0.45, 150.0).x)
    with pytest.raises(ValueError, match="features length"):
        features(7, 0.45, 60.0)


def _ledge_sizes(ledge: np.ndarray, xs: np.ndarray) -> tuple[float, float, float]:
    """A ledge and ditch's rise, width across the ditch and far-lip drop, m, read off its heights."""
    rise = float(ledge.max())
    top = np.flatnonzero(ledge >= rise - 1e-9)
    lip = int(top[-1])  # the ledge's last point at full height
    bottom = lip + int(np.argmin(ledge[lip : lip + 400]))  # the ditch's floor, within 10 m
    # The ditch's far wall climbs back to the ledge's height (as Fig 26's does), then the
    # heights step down to the far lip: the biggest drop between two points past the floor.
    far = bottom + 1 + int(np.argmin(np.diff(ledge[bottom:])))
    return rise, float(xs[far] - xs[lip]), rise - float(ledge[far])


def test_ledges_centre_the_ditch_on_hill_ditchs_sizes():
    """``ledges`` draws its big ditches about hill_ditch's (5, 6, 1.5), and is ``features``' rough
    ground with its own mix of the same kinds."""
    from rough_terrain_gym.envs.traverse import terrain as t

    xs = np.linspace(0.0, 100.0, 4001)
    sizes = np.array([_ledge_sizes(t._big_ledge_ditch(np.random.default_rng(s), xs, 20.0), xs) for s in range(300)])
    ranges = [t.BIG_LEDGE_SIZES[k] for k in ("rise", "gap", "drop")]
    assert ranges == [(4.0, 6.0), (5.0, 7.0), (1.0, 2.0)]
    for column, (low, high), library in zip(sizes.T, ranges, (5.0, 6.0, 1.5)):
        assert low - 0.05 <= column.min() and column.max() <= high + 0.05
        assert 0.35 <= np.mean(column < library) <= 0.65  # the library's size is the middle
    # Within 0.5 m of its rise and width and 0.25 m of its drop: 1 in 8 (features': 1 in 288).
    near = np.all(np.abs(sizes - [5.0, 6.0, 1.5]) <= [0.5, 0.5, 0.25], axis=1)
    assert 0.06 <= near.mean() <= 0.2

    kinds = {k: 0 for k in t.LEDGE_FEATURES}
    for seed in range(400):
        ground, profile = t.rough(seed, 0.3), t.ledges(seed, 0.3)
        np.testing.assert_array_equal(profile.x, ground.x)
        added = profile.y - ground.y
        if np.abs(added).max() < 1e-9:
            kinds["none"] += 1
        elif added.max() >= 4.0 - 1e-6:
            # A ditch: past the ledge a floor, and a far lip at least 1.5 m above it (a big
            # one's is 2 m or more; a hill has none). features' own ledge rises 4 m in 1 of 3.
            top = int(np.flatnonzero(added >= added.max() - 1e-9)[-1])
            floor = top + int(np.argmin(added[top : top + 40]))
            kinds["big_ledge_ditch"] += bool(added[floor:].max() - added[floor] > 1.5)
    # Expected: 0.4 big ones and 0.1 / 3 of the ledges features draws too.
    assert 0.35 <= kinds["big_ledge_ditch"] / 400 <= 0.52 and 0.12 <= kinds["none"] / 400 <= 0.28
    assert t.ledges(7, 0.45).name == "ledges:7:0.45"
    np.testing.assert_array_equal(make_profile("ledges:7:0.45").y, t.ledges(7, 0.45).y)


def test_ledges_long_climbs_is_ledges_but_for_climbs_of_10_to_60_m():
    """Its kinds are drawn as ``ledges``' are: a profile without a climb is the ``ledges`` one,
    and a climb rises at 8-25 deg for 10-60 m from the ground, then levels before the goal."""
    from rough_terrain_gym.envs.traverse import terrain as t

    runs = []
    for seed in range(300):
        rng = np.random.default_rng(seed)
        xs, ground, kind, x0 = t.drawn_feature(rng, t.LEDGE_FEATURES, 0.3, 100.0)
        profile, ledges = t.ledges_long_climbs(seed, 0.3), t.ledges(seed, 0.3)
        if kind != "climb":
            np.testing.assert_array_equal(profile.y, ledges.y)
            continue
        added = profile.y - t._calm_start(xs, ground.copy())
        rising = np.flatnonzero(np.diff(added) > 1e-9)
        start, end = xs[rising[0]], xs[rising[-1] + 1]
        assert start >= t.ROUGH_START and end <= 100.0 - 5.0 + 1e-9
        steepest = math.degrees(math.atan(np.diff(added).max() / 0.25))
        assert 8.0 - 0.5 <= steepest <= 25.0 + 0.5
        runs.append(end - start - 3.0)  # the run, less one of its two 3 m eases
    runs = np.array(runs)
    # LEDGE_FEATURES gives a climb 10 %: about 30 of 300, their runs uniform in 10-60 m.
    assert 15 <= runs.size <= 50 and runs.min() >= 10.0 - 0.5 and runs.max() <= 60.0 + 0.5
    assert np.mean(runs > 30.0) >= 0.4  # ledges' own climbs never pass 30 m
    assert t.ledges_long_climbs(7, 0.45).name == "ledges_long_climbs:7:0.45"
    np.testing.assert_array_equal(make_profile("ledges_long_climbs:7:0.45").y, t.ledges_long_climbs(7, 0.45).y)
    with pytest.raises(ValueError, match="ledges_long_climbs length"):
        t.ledges_long_climbs(7, 0.45, 80.0)
