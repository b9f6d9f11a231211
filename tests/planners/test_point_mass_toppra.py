"""The point-mass optimum of planners/point_mass.py against TOPP-RA (toppra), an independent solver.

The same problem is handed to toppra as linear constraints in its path variables: the path is
q(x) = (x, y(x)) on the terrain's own spline, parametrized by x, and toppra's u = x'' and
X = x'² give the point mass's tangential force f and normal force n per unit mass linearly:

    f = L u + (y' y'' / L) X + g y' / L,    n = (y'' / L) X + g / L,    L = sqrt(1 + y'²),

(the ground force is the acceleration q' u + q'' X less gravity, resolved along the tangent
(1, y') / L and the normal (-y', 1) / L). The rows: |f| <= mu n (contact, n >= 0, follows for
mu > 0) and the torque range f in [-A - B v, A - B v] with A = 2 tau_max / (r m),
B = 2 c_b / (r² m). Only the bearing damping's v = L sqrt(X) is not linear: it is replaced by
its tangent at the previous solution's X, and the problem solved again until that solution stops
moving (the tangent is exact where it touches, so the fixed point is the true problem's).
"""

from __future__ import annotations

import logging
import math

import numpy as np
import pytest

pytest.importorskip("toppra")  # a test-only dependency (the dev extra): CI's other venv lacks it
import toppra  # noqa: E402
import toppra.algorithm  # noqa: E402
import toppra.constraint  # noqa: E402
import toppra.interpolator  # noqa: E402
from scipy.interpolate import PPoly  # noqa: E402

from rough_terrain_gym.envs.traverse.terrain import make_profile  # noqa: E402
from rough_terrain_gym.envs.traverse.vehicle import VehicleParams  # noqa: E402
from rough_terrain_gym.planners.point_mass import SPEED_CAP, time_optimal_profile  # noqa: E402

DS = 0.05
"""m: our grid; toppra's is twice as fine, so that its first-order scheme adds no error of note."""
TIME_TOLERANCE = 0.005
SPEED_TOLERANCE = 0.1  # m/s
RANDOM_PROFILES = ("rough:3:0.5", "rough:1000002:0.6")
"""Two random rolling profiles: a training seed, and a test seed whose steepest face, 49 deg, takes a run-up."""


class TerrainPath(toppra.interpolator.AbstractGeometricPath):
    """q(x) = (x, y(x)) for x in [x0, x1], y the terrain's own cubic spline (its pieces)."""

    def __init__(self, terrain, x0: float, x1: float) -> None:
        breaks, coefficients = terrain.pieces()
        self.height = PPoly(coefficients, breaks, extrapolate=False)
        self.interval = np.array([x0, x1])

    def __call__(self, path_positions, order: int = 0) -> np.ndarray:
        x = np.atleast_1d(np.asarray(path_positions, dtype=np.float64))
        along = (x, np.ones_like(x), np.zeros_like(x))[order]
        return np.stack([along, self.height(x, order)], axis=-1)

    @property
    def dof(self) -> int:
        return 2

    @property
    def path_interval(self) -> np.ndarray:
        return self.interval


class PointMassConstraint(toppra.constraint.LinearConstraint):
    """The rows of the module docstring, each ``a u + b X + c <= 0``.

    :param x_guess: X at the gridpoints to linearize the damping about; None drops the damping.
    :param ratio: the cone on |f| / n (mu, or a tighter tip-over ratio).
    :param hold: add the hold-the-speed rows ``|g sin(theta)| <= ratio n`` (the sliding option).
    """

    def __init__(self, car: VehicleParams, ratio: float, x_guess: np.ndarray | None, hold: bool = False) -> None:
        super().__init__()
        self.car, self.ratio, self.x_guess, self.hold = car, ratio, x_guess, hold
        self.identical = True  # F = I and g = 0 at every gridpoint

    def compute_constraint_params(self, path, gridpoints):
        car, ratio = self.car, self.ratio
        g, m, r = car.gravity, car.total_mass, car.wheel_radius
        dy, ddy = path(gridpoints, 1)[:, 1], path(gridpoints, 2)[:, 1]
        length = np.sqrt(1.0 + dy * dy)
        fa, fb, fc = length, dy * ddy / length, g * dy / length
        nb, nc = ddy / length, g / length
        drive = 2.0 * car.max_torque / (r * m)
        damping = 2.0 * car.bearing_damping / (r * r * m)
        if self.x_guess is None:
            lin0 = lin1 = np.zeros_like(length)
        else:  # sqrt(X) ~ lin0 + lin1 X, the tangent at the guess (floored off the singular 0)
            guess = np.maximum(self.x_guess, 1e-2)
            lin0, lin1 = 0.5 * np.sqrt(guess), 0.5 / np.sqrt(guess)
        zero = np.zeros_like(length)
        # No separate n >= 0 row: the cone implies it, and a third row through the cone's apex
        # makes toppra's seidel LP return NaN there.
        rows = [
            (fa, fb - ratio * nb, fc - ratio * nc),  # f <= ratio n
            (-fa, -fb - ratio * nb, -fc - ratio * nc),  # -f <= ratio n
            (fa, fb + damping * length * lin1, fc - drive + damping * length * lin0),  # f <= A - B v
            (-fa, -fb - damping * length * lin1, -fc - drive - damping * length * lin0),  # f >= -A - B v
        ]
        if self.hold:
            rows += [(zero, -ratio * nb, fc - ratio * nc), (zero, -ratio * nb, -fc - ratio * nc)]
        a, b, c = (np.stack(column, axis=1) for column in zip(*rows))
        xbound = np.stack([zero, (SPEED_CAP / length) ** 2], axis=1)
        return a, b, c, np.eye(len(rows)), np.zeros(len(rows)), None, xbound


def toppra_profile(
    car: VehicleParams, terrain, x0: float, x1: float, points: int, ratio: float, hold: bool = False, start: float = 0.0
) -> tuple[np.ndarray, np.ndarray, float]:
    """toppra's optimum from x0 (at speed ``start``) to x1, free end speed: ``(x, v, time)``."""
    path = TerrainPath(terrain, x0, x1)
    grid = np.linspace(x0, x1, points)
    length = np.sqrt(1.0 + path(grid, 1)[:, 1] ** 2)
    x_guess, previous = None, None
    for _ in range(12):
        instance = toppra.algorithm.TOPPRA(
            [PointMassConstraint(car, ratio, x_guess, hold)],
            path,
            gridpoints=grid,
            solver_wrapper="seidel",
            parametrizer="ParametrizeConstAccel",
        )
        sd_start = start / length[0]
        reachable = instance.compute_reachable_sets(sd_start, sd_start)
        # toppra fixes the end speed: ask for a hair under the fastest reachable one, since on the
        # boundary of the controllable sets its forward pass fails on rounding.
        trajectory = instance.compute_trajectory(sd_start, math.sqrt(reachable[-1, 1]) * (1.0 - 1e-3))
        assert trajectory is not None, instance.problem_data.return_code
        x_guess = instance.problem_data.sd_vec**2
        speed = np.sqrt(x_guess) * length
        if previous is not None and np.max(np.abs(speed - previous)) < 1e-4:
            return grid, speed, float(trajectory.path_interval[1] - trajectory.path_interval[0])
        previous = speed
    raise AssertionError("the damping's linearization did not settle")


@pytest.fixture(scope="module")
def car():
    logging.getLogger("toppra").setLevel(logging.ERROR)  # its per-step retries are chatty
    return VehicleParams.load("passenger")


def assert_agree(ours, x, v, time_s):
    assert ours.t[-1] == pytest.approx(time_s, rel=TIME_TOLERANCE)
    np.testing.assert_allclose(np.interp(x[::2], ours.x, ours.v), v[::2], rtol=0, atol=SPEED_TOLERANCE)


@pytest.mark.slow
@pytest.mark.parametrize("spec", ["single_hill", *RANDOM_PROFILES])
def test_time_optimal_profile_agrees_with_toppra(car, spec):
    terrain = make_profile(spec)
    ours = time_optimal_profile(car, terrain, ds=DS)
    x, v, time_s = toppra_profile(car, terrain, ours.x[0], ours.x[-1], 2 * ours.x.size - 1, car.mu)
    assert_agree(ours, x, v, time_s)


@pytest.mark.slow
def test_over_a_crest_parabola_agrees_with_toppra(car):
    """Just under the contact speed, over the top: n ~ 0 and the friction cone all but shut, the
    profile hugs the MVC (toppra's scheme cannot start on it exactly: its first step overshoots)."""
    radius = 40.0
    xs = np.linspace(0.0, 100.0, 401)
    crest = make_profile({"x": xs, "y": -((xs - 50.0) ** 2) / (2.0 * radius), "goal_x": 70.0})
    start = 0.999 * math.sqrt(car.gravity * radius) / math.cos(math.atan(10.0 / radius))
    ours = time_optimal_profile(car, crest, start_x=40.0, start_speed=start, ds=DS)
    assert np.max(ours.v / ours.mvc) > 0.999
    x, v, time_s = toppra_profile(car, crest, 40.0, ours.x[-1], 2 * ours.x.size - 1, car.mu, start=start)
    assert_agree(ours, x, v, time_s)


@pytest.mark.slow
def test_braking_for_a_brink_agrees_with_toppra(car):
    """Level ground falling away as a parabola: from rest it must brake to the brink's contact
    speed, the profile's one bound by the MVC."""
    radius = 20.0
    xs = np.linspace(0.0, 100.0, 401)
    brink = make_profile({"x": xs, "y": np.where(xs < 50.0, 0.0, -((xs - 50.0) ** 2) / (2.0 * radius)), "goal_x": 70.0})
    ours = time_optimal_profile(car, brink, ds=DS)
    assert {"brake", "mvc"} <= set(ours.phase)
    x, v, time_s = toppra_profile(car, brink, 0.0, ours.x[-1], 2 * ours.x.size - 1, car.mu)
    assert_agree(ours, x, v, time_s)


@pytest.mark.slow
def test_the_sliding_option_is_the_hold_the_speed_rows(car):
    terrain = make_profile("single_hill")
    ours = time_optimal_profile(car, terrain, ds=DS, sliding=True)
    x, v, time_s = toppra_profile(car, terrain, ours.x[0], ours.x[-1], 2 * ours.x.size - 1, car.mu, hold=True)
    assert_agree(ours, x, v, time_s)


@pytest.mark.slow
def test_the_tipover_option_is_a_cone_like_friction(car):
    """With mu above the tip-over ratio wheelbase / (2 h), the tip-over cone is what binds."""
    grippy = VehicleParams.load("passenger", mu=1.5)
    height = grippy.wheel_radius + grippy.suspension_length - grippy.mount_height
    ratio = 0.5 * grippy.wheelbase / height
    assert ratio < grippy.mu
    terrain = make_profile("single_hill")
    ours = time_optimal_profile(grippy, terrain, ds=DS, tipover=True)
    assert "tipover" in set(ours.active)
    x, v, time_s = toppra_profile(grippy, terrain, ours.x[0], ours.x[-1], 2 * ours.x.size - 1, ratio)
    assert_agree(ours, x, v, time_s)
