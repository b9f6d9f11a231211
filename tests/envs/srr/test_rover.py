"""The SRR parameter set and forward kinematics."""

import math

import numpy as np
import pytest

from rough_terrain_gym.envs.srr.rover import (
    WHEEL_SIDE,
    RoverParams,
    body_frame_geometry,
    body_geometry_partials,
    forward_kinematics,
    link_points,
)


@pytest.fixture(scope="module")
def params():
    return RoverParams.from_yaml()


def test_defaults_are_the_thesis_values(params):
    assert params.weight == pytest.approx(115.27, abs=0.01)  # Appendix B
    assert params.arm_upper_mass + params.arm_fore_mass == pytest.approx(2.25)  # §2.1
    assert params.wheel_radius == 0.1008
    assert params.half_width == 0.2119
    assert (params.upper_link, params.lower_link) == (0.2544, 0.1555)
    np.testing.assert_allclose(np.degrees(params.joint_nominal[:2]), 67.5)
    np.testing.assert_allclose(np.degrees(params.joint_upper[:2] - params.joint_lower[:2]), 90.0)
    assert params == RoverParams()  # the YAML and the dataclass defaults agree


def test_unknown_key_and_out_of_range_values_are_named():
    with pytest.raises(ValueError, match="wheel_radus"):
        RoverParams.from_dict({"wheel_radus": 0.1})
    with pytest.raises(ValueError, match="body_mass"):
        RoverParams(body_mass=-1.0)
    with pytest.raises(ValueError, match="shoulder_range_deg"):
        RoverParams(shoulder_range_deg=120.0)
    with pytest.raises(ValueError, match="arm_shoulder"):
        RoverParams(arm_nominal_deg=(0.0, 200.0, 90.0))
    with pytest.raises(ValueError, match="does not exist"):
        RoverParams.from_yaml("/nonexistent/rover.yml")


def test_level_nominal_pose_is_symmetric_and_wheels_sit_one_radius_above_contacts(params):
    geo = forward_kinematics(params, params.joint_nominal)
    np.testing.assert_allclose(geo.contacts[:, 2], geo.wheel_centres[:, 2] - params.wheel_radius)
    np.testing.assert_allclose(
        geo.contacts[:, 1], [params.half_width, -params.half_width] * 1 + [-params.half_width, params.half_width]
    )
    # Front and rear legs mirror each other: psi' from straight down plus the lower link's tilt.
    reach = params.upper_link * math.sin(params.joint_nominal[0]) + params.lower_link * math.sin(
        math.radians(params.lower_link_tilt_deg)
    )
    np.testing.assert_allclose(geo.wheel_centres[:, 0], [reach, reach, -reach, -reach], atol=1e-12)


def test_com_is_the_mass_weighted_sum_of_the_parts(params):
    joints = np.radians([80.0, 55.0, 30.0, 60.0, 40.0])
    delta = 0.1
    geo = forward_kinematics(params, joints, delta)
    pts = link_points(params, joints, delta)
    parts = [(params.body_mass, np.array([params.body_com[0], 0.0, params.body_com[1]]))]
    for i in range(4):
        pivot = pts["pivots"][0 if i in (0, 3) else 1]
        parts.append((params.upper_link_mass, 0.5 * (pivot + pts["knees"][i])))
        parts.append((params.wheel_mass, pts["wheel_centres"][i]))
    base, elbow, tip = pts["arm"]
    parts.append((params.arm_upper_mass, 0.5 * (base + elbow)))
    parts.append((params.arm_fore_mass, 0.5 * (elbow + tip)))
    expected = sum(m * x for m, x in parts) / sum(m for m, _ in parts)
    np.testing.assert_allclose(geo.com, expected, atol=1e-12)


def test_world_frame_is_a_rigid_transform(params):
    joints = params.joint_nominal
    body = forward_kinematics(params, joints, 0.05)
    world = forward_kinematics(
        params, joints, 0.05, position=np.array([1.0, 2.0, 3.0]), roll=0.2, pitch=-0.3, heading=0.7
    )
    d_body = np.linalg.norm(body.contacts - body.com, axis=1)
    d_world = np.linalg.norm(world.contacts - world.com, axis=1)
    np.testing.assert_allclose(d_world, d_body, atol=1e-12)
    # Positive pitch is nose up: the front contacts rise.
    up = forward_kinematics(params, joints, pitch=0.2)
    assert up.contacts[0, 2] > body.contacts[0, 2] and up.contacts[2, 2] < body.contacts[2, 2]


def appendix_b_kinema(psi_l, psi_r, phi_r, eta):
    """Appendix B's ``kinema_calc`` vectors gPa..gPd from the CoM to the contacts, transcribed
    as printed, in its frame ([0] backward, [1] up, [2] left) and order (A, B, C, D)."""
    a_2, a_3, d_2, r, t10 = 0.2544, 0.1555, 0.2119, 0.1008, 0.1350
    e0, e1, e2 = eta
    g = -math.pi / 2  # gamma_w1..4
    sin, cos = math.sin, math.cos
    # The terms every wheel shares: minus the CoM's offset (the arm's eta terms among them).
    ax = (
        0.003313
        + 0.01398 * cos(e1 - 0.212 - e0)
        + 0.01398 * cos(e1 - 0.212 + e0)
        + 0.007320 * sin(e0 + e2 + e1 - 0.212)
        + 0.007320 * sin(-e0 + e2 + e1 - 0.212)
    )
    ay = -0.02642 - 0.02795 * sin(e1 - 0.212) + 0.01464 * cos(e2 + e1 - 0.212) + 0.04589 * cos(phi_r)
    az = (
        0.01398 * sin(e1 - 0.212 + e0)
        - 0.01398 * sin(e1 - 0.212 - e0)
        + 0.007320 * cos(-e0 + e2 + e1 - 0.212)
        - 0.007320 * cos(e0 + e2 + e1 - 0.212)
    )
    k = 0.07445
    pa = (
        r * cos(-phi_r + g)
        - sin(phi_r + t10) * a_3
        - 1.074 * sin(phi_r + psi_l) * a_2
        + ax
        - k * sin(phi_r - psi_l) * a_2
        + k * sin(phi_r + psi_r) * a_2
        + k * sin(phi_r - psi_r) * a_2,
        r * sin(-phi_r + g)
        - cos(phi_r + t10) * a_3
        - 0.9256 * cos(phi_r + psi_l) * a_2
        + ay
        + k * cos(phi_r - psi_l) * a_2
        + k * cos(phi_r + psi_r) * a_2
        + k * cos(phi_r - psi_r) * a_2,
        d_2 + az,
    )
    pb = (
        r * cos(-phi_r + g)
        + sin(-phi_r + t10) * a_3
        - 1.074 * sin(phi_r - psi_l) * a_2
        + ax
        - k * sin(phi_r + psi_l) * a_2
        + k * sin(phi_r + psi_r) * a_2
        + k * sin(phi_r - psi_r) * a_2,
        r * sin(-phi_r + g)
        - cos(-phi_r + t10) * a_3
        - 0.9256 * cos(phi_r - psi_l) * a_2
        + ay
        + k * cos(phi_r + psi_l) * a_2
        + k * cos(phi_r + psi_r) * a_2
        + k * cos(phi_r - psi_r) * a_2,
        d_2 + az,
    )
    pc = (
        r * cos(phi_r + g)
        + sin(phi_r + t10) * a_3
        + 1.074 * sin(phi_r + psi_r) * a_2
        + ax
        - k * sin(phi_r - psi_l) * a_2
        - k * sin(phi_r + psi_l) * a_2
        + k * sin(phi_r - psi_r) * a_2,
        r * sin(phi_r + g)
        - cos(phi_r + t10) * a_3
        - 0.9256 * cos(phi_r + psi_r) * a_2
        + ay
        + k * cos(phi_r - psi_l) * a_2
        + k * cos(phi_r + psi_l) * a_2
        + k * cos(phi_r - psi_r) * a_2,
        -d_2 + az,
    )
    pd = (
        r * cos(phi_r + g) - sin(-phi_r + t10) * a_3 + 1.074 * sin(phi_r - psi_r) * a_2 + ax
        - k * sin(phi_r - psi_l) * a_2 - k * sin(phi_r + psi_l) * a_2 + k * sin(phi_r + psi_r) * a_2,
        r * sin(phi_r + g) - cos(-phi_r + t10) * a_3 - 0.9256 * cos(phi_r - psi_r) * a_2 + ay
        + k * cos(phi_r - psi_l) * a_2 + k * cos(phi_r + psi_l) * a_2 + k * cos(phi_r + psi_r) * a_2,
        -d_2 + az,
    )  # fmt: skip
    return np.array([pa, pb, pc, pd])


def appendix_b_contacts(joints, phi_r=0.0):
    """:func:`appendix_b_kinema` in this model's frame (x forward, y left, z up) and wheel order.

    Appendix B's [0] points backward, so its A (and B) are the left front (and rear) wheels and
    C, D the right rear and front; its phi_r turns the left rocker by +phi_r, as ``delta`` does.
    """
    v = appendix_b_kinema(joints[0], joints[1], phi_r, joints[2:])
    ours = np.stack([-v[:, 0], v[:, 2], v[:, 1]], axis=1)
    return ours[[0, 3, 2, 1]]


def model_contacts(params, joints, delta=0.0):
    """This model's CoM-to-contact vectors with Appendix B's contact angles, which its
    ``gamma_w`` measures from the rocker: -90 deg from the rocker's x, i.e. ``side * delta``
    from the body's straight down."""
    geo = forward_kinematics(params, np.asarray(joints, dtype=np.float64), delta, WHEEL_SIDE * delta)
    return geo.contacts - geo.com


def test_appendix_b_arm_over_its_whole_range(params):
    """The arm's CoM shift from its nominal pose against Appendix B's eta terms, over the whole
    joint range (yaw, shoulder, elbow) and several leg poses: the arm is Appendix B's, so they
    agree to the rounding of its printed coefficients (0.02795 against 0.02796: 0.01 mm)."""
    lo, hi = params.joint_lower, params.joint_upper
    worst = 0.0
    for legs in np.radians([[67.5, 67.5], [30.0, 100.0], [110.0, 25.0]]):
        reference = np.array([*legs, *params.joint_nominal[2:]])
        ours0, theirs0 = model_contacts(params, reference), appendix_b_contacts(reference)
        for yaw in np.linspace(lo[2], hi[2], 9):
            for shoulder in np.linspace(lo[3], hi[3], 7):
                for elbow in np.linspace(lo[4], hi[4], 7):
                    joints = np.array([*legs, yaw, shoulder, elbow])
                    shift = model_contacts(params, joints) - ours0
                    expected = appendix_b_contacts(joints) - theirs0
                    worst = max(worst, np.abs(shift - expected).max())
    assert worst < 2e-5
    # And a move that matters: yaw 90 (clockwise: toward the right), shoulder 45, elbow 45 deg.
    joints = np.array([*params.joint_nominal[:2], *np.radians([90.0, 45.0, 45.0])])
    com_shift = -(appendix_b_contacts(joints) - appendix_b_contacts(params.joint_nominal))[0]
    assert com_shift[1] < -0.02  # the CoM moves 2 cm or more to the right
    geo = forward_kinematics(params, joints)
    np.testing.assert_allclose(geo.com - forward_kinematics(params, params.joint_nominal).com, com_shift, atol=2e-5)


def test_appendix_b_legs_level_body(params):
    """Appendix B's contact vectors against this model's with the arm nominal and the
    differential at zero, over the shoulders' whole range (22.5 to 112.5 deg each).

    At the nominal pose they agree within 0.2 mm (0.11 mm measured; Appendix B's own front and
    rear wheels disagree by 0.2 mm there): the body's CoM offset was fitted to Appendix B's
    constant terms. Away from it they part by up to 7.3 mm (at 112.5 / 112.5 deg), growing
    with the distance from nominal, because Appendix B lumps each leg as 7.445 % of the mass
    at its knee, whereas this model puts the link and wheel masses where they are.
    """
    worst = 0.0
    for psi_l in np.radians(np.linspace(22.5, 112.5, 10)):
        for psi_r in np.radians(np.linspace(22.5, 112.5, 10)):
            joints = np.array([psi_l, psi_r, *params.joint_nominal[2:]])
            worst = max(worst, np.abs(model_contacts(params, joints) - appendix_b_contacts(joints)).max())
    nominal_gap = np.abs(model_contacts(params, params.joint_nominal) - appendix_b_contacts(params.joint_nominal))
    assert nominal_gap.max() < 2e-4
    assert 0.005 < worst < 0.008


def test_appendix_b_legs_with_the_differential(params):
    """With the differential over its +-35 deg as well, the contact geometry still agrees (the
    gap is one vector shared by the four wheels: a difference of CoM, not of contacts), but
    Appendix B's CoM moves against its legs along x when the rockers turn: its legs' x terms
    sum to ``-2 * 0.07445 a_2 sin(phi_r) (cos psi_l - cos psi_r)`` where the legs' masses put
    ``+``. That reaches 53 mm at opposite shoulder limits and full differential (32 mm within
    +-20 deg); with that sign turned, what is left is the lumping above and Appendix B's
    ``0.04589 cos(phi_r)`` height term, under 9 mm over the whole range."""
    worst_raw = worst_fixed = worst_spread = 0.0
    for psi_l in np.radians(np.linspace(22.5, 112.5, 7)):
        for psi_r in np.radians(np.linspace(22.5, 112.5, 7)):
            for phi in np.radians(np.linspace(-35.0, 35.0, 8)):
                joints = np.array([psi_l, psi_r, *params.joint_nominal[2:]])
                gap = model_contacts(params, joints, phi) - appendix_b_contacts(joints, phi)
                worst_spread = max(worst_spread, np.ptp(gap, axis=0).max())
                worst_raw = max(worst_raw, np.abs(gap).max())
                legs_x = -2 * 0.07445 * 0.2544 * math.sin(phi) * (math.cos(psi_l) - math.cos(psi_r))
                gap[:, 0] -= 2 * legs_x
                worst_fixed = max(worst_fixed, np.abs(gap).max())
    assert worst_spread < 3e-4
    assert 0.045 < worst_raw < 0.06
    assert worst_fixed < 0.009


def test_appendix_b_normalizing_angles_match_neither_geometry(params):
    """Appendix B divides each stability angle by a hard-coded 'nominal' (45.75, 41.59, 40.92,
    41.59 deg for our front, right, rear and left axes); the level nominal pose gives other
    angles, in its own closed form and in this model alike (about 35 / 31.5 / 38 / 31.5)."""
    from rough_terrain_gym.envs.srr.rover import APPENDIX_B_NORMALIZING_DEG
    from rough_terrain_gym.envs.srr.stability import force_angle_stability, normalizing_angles

    weight = np.array([0.0, 0.0, -1.0])
    theirs = np.degrees(force_angle_stability(appendix_b_contacts(params.joint_nominal), np.zeros(3), weight))
    ours = np.degrees(normalizing_angles(params, "nominal"))
    np.testing.assert_allclose(ours, theirs, atol=0.1)
    assert np.all(np.abs(np.asarray(APPENDIX_B_NORMALIZING_DEG) - theirs) > 3.0)
    np.testing.assert_allclose(np.degrees(normalizing_angles(params, "appendix_b")), APPENDIX_B_NORMALIZING_DEG)
    with pytest.raises(ValueError, match="thesis"):
        normalizing_angles(params, "thesis")


def test_partials_kernel_matches_finite_differences(params):
    p = params.as_array()
    rng = np.random.default_rng(1)
    for _ in range(10):
        joints = params.joint_lower + rng.uniform(0.1, 0.9, 5) * (params.joint_upper - params.joint_lower)
        delta = rng.uniform(-0.3, 0.3)
        c, dpsi, ddel, com, dcom = (np.empty((4, 3)), np.empty((4, 2)), np.empty((4, 2)), np.empty(3), np.empty((3, 6)))
        body_geometry_partials(p, joints, delta, c, dpsi, ddel, com, dcom)
        ref_c, ref_contacts, ref_com = np.empty((4, 3)), np.empty((4, 3)), np.empty(3)
        body_frame_geometry(p, joints, delta, np.zeros(4), ref_c, ref_contacts, ref_com)
        np.testing.assert_allclose(c, ref_c, atol=1e-14)
        np.testing.assert_allclose(com, ref_com, atol=1e-14)
        h = 1e-6
        for k, (jidx, is_delta) in enumerate(
            [(0, False), (1, False), (None, True), (2, False), (3, False), (4, False)]
        ):
            q, dl = joints.copy(), delta
            if is_delta:
                dl += h
            else:
                q[jidx] += h
            c2, com2 = np.empty((4, 3)), np.empty(3)
            body_frame_geometry(p, q, dl, np.zeros(4), c2, np.empty((4, 3)), com2)
            np.testing.assert_allclose(dcom[:, k], (com2 - com) / h, atol=1e-6)
            if is_delta:
                np.testing.assert_allclose(ddel, ((c2 - c) / h)[:, [0, 2]], atol=1e-6)
        for jp, wheels in ((0, [0, 3]), (1, [1, 2])):
            q = joints.copy()
            q[jp] += h
            c2 = np.empty((4, 3))
            body_frame_geometry(p, q, delta, np.zeros(4), c2, np.empty((4, 3)), np.empty(3))
            np.testing.assert_allclose(dpsi[wheels], ((c2 - c) / h)[wheels][:, [0, 2]], atol=1e-6)
