"""Settling on terrain, checked against geometry worked out by hand."""

import math

import numpy as np
import pytest

from rough_terrain_gym.envs.srr import Heightmap, RoverParams, force_angle_stability, settle_on_terrain
from rough_terrain_gym.envs.srr.terrain import RESOLUTION


@pytest.fixture(scope="module")
def params():
    return RoverParams.from_yaml()


def plane(slope_x=0.0, slope_y=0.0, extra=None):
    xs = np.arange(-2, 4, RESOLUTION)
    ys = np.arange(-1.5, 1.5 + 1e-9, RESOLUTION)
    X, Y = np.meshgrid(xs, ys)
    h = slope_x * X + slope_y * Y
    if extra is not None:
        h = h + extra(X, Y)
    return Heightmap(h, float(xs[0]), float(ys[0]), RESOLUTION)


def test_flat_ground_height_is_the_leg_chain(params):
    pose = settle_on_terrain(params, plane(), 0.5, 0.0, 0.0, params.joint_nominal)
    psi = params.joint_nominal[0]
    tilt = math.radians(params.lower_link_tilt_deg)
    expected = params.upper_link * math.cos(psi) + params.lower_link * math.cos(tilt) + params.wheel_radius
    assert pose.four_contact and pose.status == "ok" and pose.lifted_wheel is None
    assert pose.position[2] == pytest.approx(expected, abs=1e-7)
    assert abs(pose.roll) < 1e-9 and abs(pose.pitch) < 1e-9 and abs(pose.delta) < 1e-9
    np.testing.assert_allclose(pose.contacts[:, 2], 0.0, atol=1e-7)
    np.testing.assert_allclose(pose.contact_angles, 0.0, atol=1e-6)


@pytest.mark.parametrize("roll_deg, pitch_deg", [(20.0, 0.0), (0.0, -25.0), (12.0, 15.0)])
def test_on_a_tilted_plane_the_body_takes_the_plane_attitude(params, roll_deg, pitch_deg):
    # A plane z = x tan(p) + y tan(r) (heading 0): the rover's body lies parallel to it.
    tp, tr = math.tan(math.radians(pitch_deg)), math.tan(math.radians(roll_deg))
    pose = settle_on_terrain(params, plane(tp, tr), 0.5, 0.0, 0.0, params.joint_nominal)
    assert pose.four_contact
    normal = np.array([-tp, -tr, 1.0]) / math.sqrt(1 + tp * tp + tr * tr)
    body_up = np.array(
        [-math.sin(pose.pitch) * math.cos(pose.roll), -math.sin(pose.roll), math.cos(pose.pitch) * math.cos(pose.roll)]
    )
    assert math.degrees(math.acos(min(1.0, normal @ body_up))) < 0.01
    # Each wheel touches where its rim meets the plane: straight down the body's axis.
    np.testing.assert_allclose(pose.contact_angles, 0.0, atol=1e-3)
    assert abs(pose.delta) < 1e-6
    on_plane = pose.contacts[:, 2] - (pose.contacts[:, 0] * tp + pose.contacts[:, 1] * tr)
    np.testing.assert_allclose(on_plane, 0.0, atol=1e-6)


def test_a_step_under_one_wheel_is_taken_by_the_differential(params):
    step = plane(extra=lambda X, Y: 0.08 * ((X > 0.6) & (Y > 0.0)))
    pose = settle_on_terrain(params, step, 0.5, 0.0, 0.0, params.joint_nominal)
    assert pose.four_contact
    assert pose.delta > 0.02  # the left rocker turns nose up over its front wheel's step
    assert pose.contacts[0, 2] == pytest.approx(0.08, abs=1e-4)
    np.testing.assert_allclose(pose.contacts[1:, 2], 0.0, atol=1e-4)


def test_past_the_differential_limit_a_wheel_lifts_and_says_so(params):
    tight = params.replace(differential_limit_deg=2.0)
    step = plane(extra=lambda X, Y: 0.12 * ((X > 0.6) & (Y > 0.0)))
    pose = settle_on_terrain(tight, step, 0.5, 0.0, 0.0, tight.joint_nominal)
    assert not pose.four_contact and pose.status == "wheel_lifted"
    assert pose.lifted_wheel is not None
    assert abs(pose.delta) == pytest.approx(math.radians(2.0))
    lifted = pose.lifted_wheel
    # Each wheel's lowest rim point against the ground under it.
    gap = pose.contacts[:, 2] - step.height(pose.contacts[:, 0], pose.contacts[:, 1])
    others = [i for i in range(4) if i != lifted]
    assert gap[lifted] > 1e-3  # off the ground
    np.testing.assert_allclose(gap[others], 0.0, atol=1e-4)  # the other three carry it
    # The three that carry it hold the CoM's gravity line inside their triangle.
    tri = pose.contacts[others]
    gamma = force_angle_stability(tri, pose.com, np.array([0.0, 0.0, -1.0]))
    assert np.all(gamma > 0)


def test_a_ridge_under_the_belly_is_reported(params):
    ridge = plane(extra=lambda X, Y: 0.3 * np.exp(-((X - 0.5) ** 2) / (2 * 0.05**2)) * (np.abs(Y) < 0.1))
    pose = settle_on_terrain(params, ridge, 0.5, 0.0, 0.0, params.joint_nominal)
    assert pose.belly_contact


def test_bad_input_raises(params):
    with pytest.raises(ValueError, match="joints"):
        settle_on_terrain(params, plane(), 0.5, 0.0, 0.0, np.zeros(3))
    with pytest.raises(ValueError, match="x must be finite"):
        settle_on_terrain(params, plane(), float("nan"), 0.0, 0.0, params.joint_nominal)


@pytest.mark.parametrize("case", ["rough", "step", "lifted"])
def test_the_settled_outputs_are_those_of_a_fresh_evaluation_at_the_settled_pose(params, case):
    """The settle keeps Newton's last evaluation as the pose's outputs instead of evaluating
    again: that is only right while that evaluation is at the pose it returns."""
    from rough_terrain_gym.envs.srr.settle import _residuals, _scratch
    from rough_terrain_gym.envs.srr.terrain import rough_terrain

    rover, ground, x = params, rough_terrain(11, 1.0), 2.3
    if case == "step":
        ground, x = plane(extra=lambda X, Y: 0.08 * ((X > 0.6) & (Y > 0.0))), 0.5
    elif case == "lifted":
        rover = params.replace(differential_limit_deg=2.0)
        # A step under the rear left: wheel 0 lifts, the first of the four triangles tried, so
        # the last one tried is not the pose's.
        ground, x = plane(extra=lambda X, Y: 0.12 * ((X < 0.4) & (Y > 0.0))), 0.5
    pose = settle_on_terrain(rover, ground, x, 0.1, 0.05, rover.joint_nominal)
    assert pose.status == ("wheel_lifted" if case == "lifted" else "ok")
    assert case != "lifted" or pose.lifted_wheel == 0
    u = np.array([pose.position[2], pose.roll, pose.pitch, pose.delta])
    res, contacts, centres, com = np.empty(4), np.empty((4, 3)), np.empty((4, 3)), np.empty(3)
    angles, jac, rot = np.empty(4), np.empty((4, 4)), np.empty((3, 3))
    heights = (ground.heights, ground.x0, ground.y0, 1.0 / ground.resolution)
    scratch = _scratch()
    _residuals(
        rover.as_array(),
        heights,
        x,
        0.1,
        0.05,
        rover.joint_nominal,
        u,
        res,
        contacts,
        centres,
        com,
        angles,
        jac,
        rot,
        scratch,
    )
    np.testing.assert_array_equal(pose.contacts, contacts)
    np.testing.assert_array_equal(pose.wheel_centres, centres)
    np.testing.assert_array_equal(pose.com, com)
    np.testing.assert_array_equal(pose.contact_angles, angles)


def _rim_clearance_reference(heights, x0, y0, inv_res, c, ex, ez, r):
    """The rim search in plain Python, every sine and cosine computed where it is used: the
    compiled search's tabulated ones must give exactly this."""
    from rough_terrain_gym.envs.srr.settle import RIM_HALF_ANGLE, RIM_SAMPLES
    from rough_terrain_gym.envs.srr.terrain import terrain_height

    def gap(phi):
        s, k = math.sin(phi), math.cos(phi)
        p = [c[a] + r * (s * ex[a] - k * ez[a]) for a in range(3)]
        return p[2] - terrain_height.py_func(heights, x0, y0, inv_res, p[0], p[1])

    n, golden = RIM_SAMPLES, 0.6180339887498949
    dphi = 2.0 * RIM_HALF_ANGLE / (n - 1)
    vals = [gap(-RIM_HALF_ANGLE + k * dphi) for k in range(n)]
    best, phi_best = 1e300, 0.0
    for k in range(n):
        if vals[k] > min(vals) + 2e-3 or (k > 0 and vals[k - 1] < vals[k]) or (k < n - 1 and vals[k + 1] < vals[k]):
            continue
        lo, hi = -RIM_HALF_ANGLE + max(k - 1, 0) * dphi, -RIM_HALF_ANGLE + min(k + 1, n - 1) * dphi
        for _ in range(12):
            m1, m2 = hi - golden * (hi - lo), lo + golden * (hi - lo)
            if gap(m1) <= gap(m2):
                hi = m2
            else:
                lo = m1
        phi = 0.5 * (lo + hi)
        value = gap(phi)
        if vals[k] < value:
            value, phi = vals[k], -RIM_HALF_ANGLE + k * dphi
        if value < best:
            best, phi_best = value, phi
    return best, phi_best


def test_the_rim_search_with_its_trigonometry_tables_equals_the_plain_search_bit_for_bit():
    from rough_terrain_gym.envs.srr.settle import rim_clearance
    from rough_terrain_gym.envs.srr.terrain import rough_terrain

    ground = rough_terrain(5, 1.0)
    heights, x0, y0, inv_res = ground.heights, ground.x0, ground.y0, 1.0 / ground.resolution
    rng = np.random.default_rng(0)
    for _ in range(300):
        roll, pitch = rng.uniform(-0.5, 0.5, 2)
        ex = np.array([math.cos(pitch), 0.0, -math.sin(pitch)])
        ez = np.array([math.sin(pitch) * math.cos(roll), -math.sin(roll), math.cos(pitch) * math.cos(roll)])
        x, y = rng.uniform(0.0, 9.0), rng.uniform(-1.0, 1.0)
        c = np.array([x, y, ground.height(x, y) + rng.uniform(0.05, 0.2)])
        got = rim_clearance(heights, x0, y0, inv_res, c, ex, ez, 0.1008, np.empty(3))
        assert got == _rim_clearance_reference(heights, x0, y0, inv_res, c, ex, ez, 0.1008)
