"""The SRR parameter set and forward kinematics."""

import math

import numpy as np
import pytest

from rough_terrain_gym.envs.srr.rover import (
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


def appendix_b_contacts(psi_l, psi_r, phi_r=0.0, eta=(0.0, math.pi / 2, math.pi / 2)):
    """Appendix B's ``kinema_calc`` contact vectors (CoM to contact), transcribed for wheels A, B."""
    a_2, a_3, d_2, r, t10 = 0.2544, 0.1555, 0.2119, 0.1008, 0.1350
    e0, e1, e2 = eta
    g = -math.pi / 2
    ax = (
        0.003313
        + 0.01398 * math.cos(e1 - 0.212 - e0)
        + 0.01398 * math.cos(e1 - 0.212 + e0)
        + 0.007320 * math.sin(e0 + e2 + e1 - 0.212)
        + 0.007320 * math.sin(-e0 + e2 + e1 - 0.212)
    )
    ay = -0.02642 - 0.02795 * math.sin(e1 - 0.212) + 0.01464 * math.cos(e2 + e1 - 0.212) + 0.04589 * math.cos(phi_r)
    pa = (
        r * math.cos(-phi_r + g)
        - math.sin(phi_r + t10) * a_3
        - 1.074 * math.sin(phi_r + psi_l) * a_2
        + ax
        - 0.07445 * math.sin(phi_r - psi_l) * a_2
        + 0.07445 * math.sin(phi_r + psi_r) * a_2
        + 0.07445 * math.sin(phi_r - psi_r) * a_2,
        r * math.sin(-phi_r + g)
        - math.cos(phi_r + t10) * a_3
        - 0.9256 * math.cos(phi_r + psi_l) * a_2
        + ay
        + 0.07445 * math.cos(phi_r - psi_l) * a_2
        + 0.07445 * math.cos(phi_r + psi_r) * a_2
        + 0.07445 * math.cos(phi_r - psi_r) * a_2,
    )
    pb = (
        r * math.cos(-phi_r + g)
        + math.sin(-phi_r + t10) * a_3
        - 1.074 * math.sin(phi_r - psi_l) * a_2
        + ax
        - 0.07445 * math.sin(phi_r + psi_l) * a_2
        + 0.07445 * math.sin(phi_r + psi_r) * a_2
        + 0.07445 * math.sin(phi_r - psi_r) * a_2,
        r * math.sin(-phi_r + g)
        - math.cos(-phi_r + t10) * a_3
        - 0.9256 * math.cos(phi_r - psi_l) * a_2
        + ay
        + 0.07445 * math.cos(phi_r + psi_l) * a_2
        + 0.07445 * math.cos(phi_r + psi_r) * a_2
        + 0.07445 * math.cos(phi_r - psi_r) * a_2,
    )
    # Appendix B's frame: [0] points backward (A, the arm's side, is the front wheel), [1] up.
    return np.array([[-pa[0], d_2, pa[1]], [-pb[0], d_2, pb[1]]])


def test_appendix_b_cross_check_level_body(params):
    """Appendix B's closed form against this model for the level body, left side (FL = A, RL = B).

    At the nominal pose they agree within 0.5 mm (0.13 mm measured): the body's CoM offset was
    fitted to Appendix B's constant terms. Over the shoulders' range they part by up to 7 mm
    (6.5 mm at 107.5 / 107.5 deg), growing with the distance from nominal, because Appendix B
    lumps each leg as 7.445 % of the mass at its knee, with a sign that moves the CoM with the
    leg along x but against it along z (its 1.074 and 0.9256 factors), whereas this model puts
    the link and wheel masses where they are.
    """
    worst = 0.0
    for psi_l in np.radians([27.5, 47.5, 67.5, 87.5, 107.5]):
        for psi_r in np.radians([27.5, 67.5, 107.5]):
            joints = np.array([psi_l, psi_r, *params.joint_nominal[2:]])
            geo = forward_kinematics(params, joints)
            ours = geo.contacts[[0, 3]] - geo.com
            theirs = appendix_b_contacts(psi_l, psi_r)
            gap = np.abs(ours - theirs).max()
            if psi_l == psi_r == params.joint_nominal[0]:
                assert gap < 5e-4
            worst = max(worst, gap)
    assert worst < 0.007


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
