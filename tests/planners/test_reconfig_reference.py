"""The batched kernels' Phi and gradient against a plain NumPy reference of the settled rover.

The reference is eq 11/12 of the rover really settled at the joints: ``settle_on_terrain``
solves the pose, each contact is the lowest point of its wheel's rim above the heightmap (found
here to 1e-12 rad: the settle's own contact angles are sampled to about 0.02 deg, enough to put
the wheel on the ground but not to difference Phi), the stability angles are
``force_angle_stability``'s, and the barrier and the clearance terms are written out below from
their definitions. Its gradient is central differences of it. None of the optimizer's own
geometry (the leg partials, the contact planes, the linearized pose) is used.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from rough_terrain_gym.envs.srr import RoverParams, settle_on_terrain
from rough_terrain_gym.envs.srr.index import BARRIER_EPS
from rough_terrain_gym.envs.srr.rover import MODES, forward_kinematics
from rough_terrain_gym.envs.srr.stability import force_angle_stability
from rough_terrain_gym.envs.srr.terrain import Heightmap, make_terrain
from rough_terrain_gym.planners.reconfig import PoseOptimizer

H_JOINT = 1e-3
"""rad: central-difference step of the reference's gradient (the settle converges to about
1e-9 m, so a smaller step sees its rounding; a larger one its curvature)."""
RIM_SEARCH = 0.05
"""rad either side of the settle's contact angle in which the reference refines the contact."""


def attitude(roll: float, pitch: float, heading: float) -> np.ndarray:
    """Body to world, ``Rz(heading) Ry(-pitch) Rx(roll)`` (nose up is positive pitch), shape (3, 3)."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    ch, sh = math.cos(heading), math.sin(heading)
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    ry = np.array([[cp, 0.0, -sp], [0.0, 1.0, 0.0], [sp, 0.0, cp]])
    rz = np.array([[ch, -sh, 0.0], [sh, ch, 0.0], [0.0, 0.0, 1.0]])
    return rz @ ry @ rx


def barrier(g: np.ndarray) -> np.ndarray:
    """1/g, continued below ``BARRIER_EPS`` by its second-order Taylor expansion about it."""
    e = BARRIER_EPS
    d = g - e
    return np.where(g >= e, 1.0 / np.maximum(g, e), 1.0 / e - d / e**2 + d * d / e**3)


def lowest_rim_angle(
    terrain: Heightmap, centre: np.ndarray, ex: np.ndarray, ez: np.ndarray, radius: float, guess: float
):
    """The rim angle (0 straight down the body's -z, positive toward +x) of the wheel's lowest
    point above the terrain, near ``guess``; the wheel is the disk in the body's xz plane."""

    def clearance(phi: float) -> float:
        point = centre + radius * (math.sin(phi) * ex - math.cos(phi) * ez)
        return point[2] - float(terrain.height(point[0], point[1]))

    bounds = (guess - RIM_SEARCH, guess + RIM_SEARCH)
    found = minimize_scalar(clearance, bounds=bounds, method="bounded", options={"xatol": 1e-12, "maxiter": 500})
    return float(found.x)


def nominal_stability_angles(params: RoverParams) -> np.ndarray:
    """gamma'_j: the stability angles of the nominal joints on level ground, shape (4,), rad."""
    level = forward_kinematics(params, params.joint_nominal)
    return force_angle_stability(level.contacts, level.com, np.array([0.0, 0.0, -params.weight]))


def settled_index(params, terrain, place, joints, force, initial=None):
    """Phi of the rover settled at ``joints`` on ``terrain`` at ``place`` = (x, y, heading), with
    the pose and the contact angles it settled with: ``(phi, pose, contact_angles)``."""
    x, y, heading = place
    pose = settle_on_terrain(params, terrain, x, y, heading, joints, initial)
    assert pose.four_contact, f"the reference needs four contacts, got {pose.status} at {place}"
    rot = attitude(pose.roll, pose.pitch, heading)
    ex, ez, r = rot[:, 0], rot[:, 2], params.wheel_radius
    lam = np.array(
        [lowest_rim_angle(terrain, pose.wheel_centres[i], ex, ez, r, pose.contact_angles[i]) for i in range(4)]
    )
    contacts = pose.wheel_centres + r * (np.sin(lam)[:, None] * ex - np.cos(lam)[:, None] * ez)
    gamma = force_angle_stability(contacts, pose.com, force)
    dev = np.asarray(joints) - params.joint_nominal
    stability = np.asarray(params.stability_weights) @ barrier(gamma / nominal_stability_angles(params))
    return float(stability + np.asarray(params.clearance_weights) @ (dev * dev)), pose, lam


def settled_gradient(params, terrain, place, joints, force, active=range(5)):
    """dPhi/dtheta of :func:`settled_index` by central differences over the joints ``active``
    (zeros elsewhere), each re-settle warm-started from the pose at ``joints``."""
    _phi, pose, _lam = settled_index(params, terrain, place, joints, force)
    initial = (pose.position[2], pose.roll, pose.pitch, pose.delta)
    grad = np.zeros(5)
    for k in active:
        step = np.zeros(5)
        step[k] = H_JOINT
        up = settled_index(params, terrain, place, joints + step, force, initial)[0]
        down = settled_index(params, terrain, place, joints - step, force, initial)[0]
        grad[k] = (up - down) / (2.0 * H_JOINT)
    return grad


def plane(cross_slope_deg: float, slope_deg: float) -> Heightmap:
    """A tilted plane: bilinear interpolation is exact on it, so its heightmap has no kinks."""
    xs = np.arange(-1.0, 3.0, 0.02)
    ys = np.arange(-1.5, 1.5, 0.02)
    X, Y = np.meshgrid(xs, ys)
    heights = math.tan(math.radians(slope_deg)) * X + math.tan(math.radians(cross_slope_deg)) * Y
    return Heightmap(heights, float(xs[0]), float(ys[0]), 0.02, name=f"plane:{cross_slope_deg}:{slope_deg}")


@pytest.fixture(scope="module")
def params():
    return RoverParams.from_yaml()


@pytest.fixture(scope="module")
def force(params):
    return np.array([0.0, 0.0, -params.weight])


def _model(opt, params, terrain, place, joints, force):
    """The optimizer's local model of the pose the rover settles in, sensed as the reference's contact angles."""
    phi, pose, lam = settled_index(params, terrain, place, joints, force)
    return phi, pose, lam, opt.local_model(joints, pose.roll, pose.pitch, pose.delta, lam, force)


def test_reference_scores_the_level_nominal_pose_by_its_weights(params, force):
    """There every stability angle is its own normalizer and every joint nominal: Phi = sum K_j."""
    phi, _pose, _lam = settled_index(params, plane(0.0, 0.0), (1.0, 0.0, 0.0), params.joint_nominal, force)
    assert phi == pytest.approx(float(np.sum(params.stability_weights)), rel=1e-9)


@pytest.mark.parametrize(
    "terrain, place",
    [
        ("plane:12:6", (1.0, 0.0, 0.3)),
        ("plane:20:-8", (1.0, 0.2, -0.5)),
        ("hillside", (5.0, 0.0, 0.0)),
        ("ditch_hill", (3.5, 0.0, 0.0)),
        ("random:1000001:0.8", (5.0, 0.0, 0.0)),
        ("random:1000002:1.0", (3.5, 0.0, 0.0)),
    ],
)
def test_index_is_phi_of_the_settled_rover_at_the_measured_pose(params, force, terrain, place):
    """The local model is exact at the pose it was built from, whatever the terrain and joints:
    the kernel's Phi there is the reference's to rounding (the kernel's atan2 and sincos are
    ``lane_math``'s polynomials, within a few ulp)."""
    if terrain.startswith("plane:"):
        _kind, cross, slope = terrain.split(":")
        ground = plane(float(cross), float(slope))
    else:
        ground = make_terrain(terrain)
    rng = np.random.default_rng(len(terrain))
    joints = params.joint_nominal + np.concatenate([np.radians(rng.uniform(-15, 15, 2)), rng.uniform(-0.5, 0.5, 3)])
    opt = PoseOptimizer(params, "both")
    phi, _pose, _lam, model = _model(opt, params, ground, place, joints, force)
    assert opt.index(model, joints) == pytest.approx(phi, rel=1e-12)


@pytest.mark.parametrize("cross_slope_deg, slope_deg", [(0.0, 0.0), (12.0, 6.0), (20.0, -8.0)])
@pytest.mark.parametrize("shoulders_deg", [55.0, 67.5, 85.0])
def test_gradient_is_the_settled_rovers_where_the_model_is_exact(
    params, force, cross_slope_deg, slope_deg, shoulders_deg
):
    """On a plane, with both shoulders alike, the body's y axis lies in the plane, so the contact
    normals lie in the wheel planes, where the contact angles see all of them, and the contact
    planes are the ground: the first-order model is exact to first order, and the kernel's
    gradient (analytic geometry, stability angles differenced along its tangents) is the settled
    rover's, in every mode. (With the body rolled on the ground, the normals' part along the
    axles, which no contact angle measures, is missed: on these planes, shoulders 55 and 80 deg
    put the shoulders' gradient 1 to 15 % off the settled rover's.)"""
    terrain = plane(cross_slope_deg, slope_deg)
    place = (1.0, 0.0, 0.3)
    rng = np.random.default_rng(int(shoulders_deg))
    joints = params.joint_nominal.copy()
    joints[:2] = math.radians(shoulders_deg)
    joints[2:] += rng.uniform(-0.5, 0.5, 3)
    reference = settled_gradient(params, terrain, place, joints, force)
    scale = np.abs(reference).max()
    for mode, active in MODES.items():
        opt = PoseOptimizer(params, mode)
        _phi, _pose, _lam, model = _model(opt, params, terrain, place, joints, force)
        expected = np.zeros(5)
        expected[list(active)] = reference[list(active)]
        np.testing.assert_allclose(opt.gradient(model, joints), expected, rtol=0, atol=1e-4 * scale)


def _prediction_error(opt, params, terrain, place, joints, force, moved):
    """How far the local model's Phi at ``moved`` is from the rover's re-settled there, relative."""
    _phi, pose, _lam, model = _model(opt, params, terrain, place, joints, force)
    initial = (pose.position[2], pose.roll, pose.pitch, pose.delta)
    actual = settled_index(params, terrain, place, moved, force, initial)[0]
    return opt.index(model, moved) / actual - 1.0


@pytest.mark.parametrize("x", [3.5, 5.0])
def test_local_model_predicts_the_hillsides_15_deg_levelling_move_within_1_percent(params, force, x):
    """The package's claim, on the hillside of Fig 9 where its cross-slope is steepest: opening
    the uphill shoulder by 15 deg and closing the downhill one by 15 deg levels the body (by
    more than 10 deg of roll); model and re-settle agree that it helps, and the prediction is
    within 1 % of the re-settle."""
    terrain = make_terrain("hillside")
    opt = PoseOptimizer(params, "shoulders")
    nominal = params.joint_nominal
    moved = nominal + np.radians([15.0, -15.0, 0.0, 0.0, 0.0])
    before, pose, _lam, model = _model(opt, params, terrain, (x, 0.0, 0.0), nominal, force)
    initial = (pose.position[2], pose.roll, pose.pitch, pose.delta)
    after, settled, _lam = settled_index(params, terrain, (x, 0.0, 0.0), moved, force, initial)
    predicted = opt.index(model, moved)
    assert math.degrees(pose.roll - settled.roll) > 10.0
    assert predicted < before and after < before
    assert predicted == pytest.approx(after, rel=0.01)


def test_local_model_predicts_the_optimizers_own_moves_on_rough_ground(params, force):
    """The moves that matter are the optimizer's, within the env's rate limit (10 deg a shoulder
    a step, which most of these moves reach). On held-out rough terrain, where the ground curves
    under the wheels and the body rolls on it, the first-order model errs more than on the
    hillside: over these 40 poses the median error is 0.35 % and nine in ten are within 2.3 %
    (the worst 14 %); the test allows 1 % and 5 %."""
    step = gym.make("rough_terrain_gym:SRRReconfig-v0").unwrapped.max_step
    opt = PoseOptimizer(params, "shoulders", max_step=step)
    rng = np.random.default_rng(7)
    errors = []
    while len(errors) < 40:
        terrain = make_terrain(f"random:{1_000_000 + len(errors) % 20}:0.8")
        place = (rng.uniform(1.0, 9.0), 0.0, 0.0)
        joints = params.joint_nominal.copy()
        joints[:2] += np.radians(rng.uniform(-15.0, 15.0, 2))
        if not settle_on_terrain(params, terrain, *place, joints).four_contact:
            continue
        _phi, pose, lam = settled_index(params, terrain, place, joints, force)
        moved, _predicted = opt.optimize(joints, pose.roll, pose.pitch, pose.delta, lam, force)
        errors.append(abs(_prediction_error(opt, params, terrain, place, joints, force, moved)))
    assert np.median(errors) < 0.01
    assert np.percentile(errors, 90) < 0.05
