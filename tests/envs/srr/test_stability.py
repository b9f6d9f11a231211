"""Force–angle stability against cases derived by hand (thesis §2.4)."""

import math

import numpy as np
import pytest

from rough_terrain_gym.envs.srr import force_angle_stability

HALF_LENGTH, HALF_WIDTH, HEIGHT = 0.3, 0.2, 0.4
WEIGHT = 100.0


def rectangle(half_length=HALF_LENGTH, half_width=HALF_WIDTH):
    # Clockwise from above (x forward, y left, z up): FL, FR, RR, RL.
    return np.array(
        [
            [half_length, half_width, 0.0],
            [half_length, -half_width, 0.0],
            [-half_length, -half_width, 0.0],
            [-half_length, half_width, 0.0],
        ]
    )


def test_level_rectangle_gives_atan_of_half_extent_over_height():
    gamma = force_angle_stability(rectangle(), np.array([0.0, 0.0, HEIGHT]), np.array([0.0, 0.0, -WEIGHT]))
    front_rear = math.atan(HALF_LENGTH / HEIGHT)
    sides = math.atan(HALF_WIDTH / HEIGHT)
    np.testing.assert_allclose(gamma, [front_rear, sides, front_rear, sides], rtol=0, atol=1e-12)


@pytest.mark.parametrize(
    "axis, direction, half",
    [
        (0, np.array([1.0, 0, 0]), HALF_LENGTH),
        (1, np.array([0, -1.0, 0]), HALF_WIDTH),
        (2, np.array([-1.0, 0, 0]), HALF_LENGTH),
        (3, np.array([0, 1.0, 0]), HALF_WIDTH),
    ],
)
def test_tilting_the_force_by_the_tipover_angle_takes_that_axis_through_zero(axis, direction, half):
    tip = math.atan(half / HEIGHT)
    com = np.array([0.0, 0.0, HEIGHT])
    angles = []
    for tilt in (tip - 0.01, tip, tip + 0.01):
        force = WEIGHT * (math.sin(tilt) * direction + np.array([0.0, 0.0, -math.cos(tilt)]))
        angles.append(force_angle_stability(rectangle(), com, force)[axis])
    assert angles[0] == pytest.approx(0.01, abs=1e-9)
    assert angles[1] == pytest.approx(0.0, abs=1e-9)
    assert angles[2] == pytest.approx(-0.01, abs=1e-9)  # negative: tipping about this axis


def test_off_centre_com_past_an_edge_is_negative():
    com = np.array([HALF_LENGTH + 0.1, 0.0, HEIGHT])  # ahead of the front axis
    gamma = force_angle_stability(rectangle(), com, np.array([0.0, 0.0, -WEIGHT]))
    assert gamma[0] == pytest.approx(-math.atan(0.1 / HEIGHT), abs=1e-12)
    assert gamma[2] == pytest.approx(math.atan((2 * HALF_LENGTH + 0.1) / HEIGHT), abs=1e-12)


def test_moment_about_the_front_axis_matches_eq_9_by_hand():
    # n = (0, M, 0) pitches nose down about the front axis a = (0, -1, 0); l = (0.3, 0, -0.4),
    # |l| = 0.5, so eq 9 adds (l_hat x n)/|l| = (1.6 M, 0, 1.2 M) to the weight.
    m = 10.0
    gamma = force_angle_stability(
        rectangle(), np.array([0.0, 0.0, HEIGHT]), np.array([0.0, 0.0, -WEIGHT]), moment=np.array([0.0, m, 0.0])
    )
    f_star = np.array([1.6 * m, 0.0, -WEIGHT + 1.2 * m])
    expected = math.acos((0.3 * f_star[0] - 0.4 * f_star[2]) / (0.5 * np.linalg.norm(f_star)))
    assert gamma[0] == pytest.approx(expected, abs=1e-12)
    assert gamma[0] < math.atan(HALF_LENGTH / HEIGHT)  # a tipping moment lowers the margin


def test_manipulation_force_adds_to_gravity_as_eq_8():
    com = np.array([0.0, 0.0, HEIGHT])
    pull = np.array([WEIGHT * math.tan(math.atan(HALF_LENGTH / HEIGHT)), 0.0, 0.0])  # pull forward to the limit
    gamma = force_angle_stability(rectangle(), com, np.array([0.0, 0.0, -WEIGHT]) + pull)
    assert gamma[0] == pytest.approx(0.0, abs=1e-12)


def test_broadcasts_over_batch_dimensions():
    contacts = np.broadcast_to(rectangle(), (2, 3, 4, 3))
    heights = np.linspace(0.2, 0.7, 6).reshape(2, 3)
    com = np.zeros((2, 3, 3))
    com[..., 2] = heights
    gamma = force_angle_stability(contacts, com, np.array([0.0, 0.0, -WEIGHT]))
    assert gamma.shape == (2, 3, 4)
    np.testing.assert_allclose(gamma[..., 0], np.arctan(HALF_LENGTH / heights), atol=1e-12)


def test_compiled_kernel_agrees_with_the_public_function():
    from rough_terrain_gym.envs.srr.stability import stability_angles_kernel

    rng = np.random.default_rng(0)
    for _ in range(50):
        contacts = rectangle() + rng.normal(0, 0.03, (4, 3))
        com = np.array([0.0, 0.0, 0.3]) + rng.normal(0, 0.05, 3)
        force = np.array([0.0, 0.0, -WEIGHT]) + rng.normal(0, 20, 3)
        moment = rng.normal(0, 5, 3)
        out = np.empty(4)
        stability_angles_kernel(contacts, com, force, moment, out)
        np.testing.assert_allclose(out, force_angle_stability(contacts, com, force, moment), atol=1e-12)


def test_bad_shapes_raise():
    with pytest.raises(ValueError, match="contacts"):
        force_angle_stability(np.zeros((2, 3)), np.zeros(3), np.array([0, 0, -1.0]))
    with pytest.raises(ValueError, match="zero length"):
        force_angle_stability(np.zeros((4, 3)), np.zeros(3), np.array([0, 0, -1.0]))
