"""Terrain profiles: library, explicit and CSV input, and the errors bad input gets."""

import numpy as np
import pytest

from envs.traverse.terrain import LIBRARY, TerrainProfile, make_profile


@pytest.mark.parametrize("name", sorted(LIBRARY))
def test_every_library_profile_builds(name):
    spec = "rough:3:0.7" if name == "rough" else name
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


def test_profile_is_immutable_data():
    profile = TerrainProfile(np.array([0.0, 1.0]), np.array([0.0, 1.0]))
    with pytest.raises(AttributeError):
        profile.goal_x = 3.0
