"""Kinematic model of JPL's Sample Return Rover (thesis §2.2, §2.6, Appendix A).

Frames
------
Body frame: origin at the midpoint of the two shoulder (rocker) pivots, x forward,
y left, z up. World frame: z up. The body's orientation in the world is
``R = Rz(heading) @ Ry(-pitch) @ Rx(roll)``: positive pitch is nose up, positive roll
lifts the left side.

Joints
------
``joints`` is always the 5-vector ``(psi_left, psi_right, arm_yaw, arm_shoulder, arm_elbow)``
in radians:

* ``psi`` is the shoulder angle of Appendix A: each side's two legs spread by ``+psi``
  (front) and ``-psi`` (rear) from straight down, so 135 deg between the legs is psi = 67.5 deg.
* The manipulator's three joints are Appendix B's ``eta[0..2]``, in its conventions (its
  ``kinema_calc`` centre-of-mass terms fix them):

  - ``arm_yaw`` (``eta[0]``) turns the arm about the body's vertical, 0 = forward and positive
    *clockwise* seen from above (toward the right side): the arm's horizontal reach points
    along ``(cos yaw, -sin yaw)`` in body x, y;
  - ``arm_shoulder`` (``eta[1]``) lifts the upper arm: its elevation above the body's xy plane
    is ``arm_shoulder - arm_shoulder_offset`` (Appendix B's 0.212 rad);
  - ``arm_elbow`` (``eta[2]``) is the angle of the forearm from the *perpendicular* to the
    upper arm: 90 deg holds the arm straight, more bends the forearm up and back, less bends it
    forward and down; the forearm's elevation is
    ``arm_shoulder - arm_shoulder_offset + arm_elbow - 90 deg``.

  Appendix B's nominal ``eta = (0, 90, 90) deg`` is the arm pointing forward and up, straight,
  at 77.85 deg of elevation.

The passive differential ``delta`` turns the left rocker by ``+delta`` and the right one by
``-delta`` about body y (positive = front leg up), so the body pitch is the mean of the rockers.

Wheels are numbered clockwise seen from above, as eq 1 of the thesis requires:
0 front-left, 1 front-right, 2 rear-right, 3 rear-left.

Each leg is Appendix A's chain: the upper (rocker) link ``a_2`` from the pivot to the knee,
then the lower link ``a_3``, which the SRR's parallel linkage holds at a fixed tilt
``theta_10`` to the rocker whatever the shoulder does, to the wheel centre; the contact point
lies one wheel radius from the centre at the contact angle ``lambda`` (0 = straight below the
centre, positive toward +x).

This module never imports gymnasium.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numba import njit

from rough_terrain_gym.envs.params import read_parameter_file, strict_fields

N_JOINTS = 5
N_WHEELS = 4
WHEEL_NAMES = ("front_left", "front_right", "rear_right", "rear_left")
JOINT_NAMES = ("shoulder_left", "shoulder_right", "arm_yaw", "arm_shoulder", "arm_elbow")
# +1 for the left side, -1 for the right, per wheel in clockwise order.
WHEEL_SIDE = np.array([1.0, -1.0, -1.0, 1.0])
# +1 for a front leg (spreads by +psi), -1 for a rear one.
WHEEL_FRONT = np.array([1.0, 1.0, -1.0, -1.0])
MODES = {"shoulders": (0, 1), "arm": (2, 3, 4), "both": (0, 1, 2, 3, 4)}
"""Joints (indices into ``JOINT_NAMES``) that each reconfiguration mode moves."""
APPENDIX_B_NORMALIZING_DEG = (45.7463, 41.5943, 40.9162, 41.5943)
"""Appendix B's hard-coded ``theta_4_nom, theta_1_nom, theta_2_nom, theta_3_nom``, in deg, in
this model's axis order (front FL-FR, right FR-RR, rear RR-RL, left RL-FL; Appendix B numbers
its axes from the left one). Its comment says they came from a MATLAB program; they are not
the stability angles of its own nominal pose (about 35.2, 31.5, 37.8, 31.5 deg), nor of this
model's at any shoulder angle, so by default the index divides by the computed ones instead
(``normalization="nominal"``); ``"appendix_b"`` runs eq 12 with these, as printed."""
NORMALIZATIONS = ("nominal", "appendix_b")
"""What the index divides each stability angle by: the level nominal pose's own angles, or
:data:`APPENDIX_B_NORMALIZING_DEG`."""


@dataclasses.dataclass(frozen=True)
class RoverParams:
    """Geometry, masses, joint limits and optimizer weights of the SRR.

    Defaults are the thesis's (Appendix B constants and §2.6); masses split the 115.27 N of
    Appendix B's ``weight`` among body, links and arm so that each leg carries the 7.445 % of
    the total mass that Appendix B's centre-of-mass coefficients imply.

    The total follows Appendix B's 115.27 N (11.75 kg), not §2.6's "7 kg" rover plus 2.25 kg
    arm (9.25 kg, which §2.8's "nearly 25 %" arm share matches): the 115.27 N is what the code
    that ran on the SRR used, and its centre-of-mass coefficients are fractions of one total.
    Those coefficients, not the masses, fix every stability angle (the force-angle measure
    sees only the CoM and the force's direction), so the arm's 2.25 kg (19 % of 11.75 kg) sets
    only its link lengths: the ones that give Appendix B's arm moments. With 9.25 kg the same
    moments would need links of 0.154 and 0.246 m, and no stability angle would change.
    """

    gravity: float = 9.81
    """Gravitational acceleration, in m/s² (Earth: the thesis's tests ran on Earth)."""
    wheel_radius: float = 0.1008
    """Wheel radius r, in m (Appendix B)."""
    half_width: float = 0.2119
    """Lateral distance d_2 from the body centre line to each wheel plane, in m."""
    upper_link: float = 0.2544
    """Rocker (upper leg) link a_2, from shoulder pivot to knee, in m."""
    lower_link: float = 0.1555
    """Lower leg link a_3, from knee to wheel centre, in m."""
    lower_link_tilt_deg: float = 7.735
    """Fixed outward tilt theta_10 of the lower link from the rocker's down axis, in deg (0.135 rad)."""
    shoulder_nominal_deg: float = 67.5
    """Nominal shoulder angle psi' (half of 135 deg between legs), in deg."""
    shoulder_range_deg: float = 45.0
    """Shoulder joint limit either side of nominal, in deg (§2.8: +-45 deg)."""
    differential_limit_deg: float = 35.0
    """Travel of the passive differential either way, in deg."""
    body_mass: float = 6.0
    """Mass of the body (chassis, electronics, differential), in kg."""
    body_com: tuple[float, float] = (-0.0385, -0.0005)
    """Body centre of mass (x, z) in the body frame, in m."""
    upper_link_mass: float = 0.22
    """Mass of each rocker link, at its midpoint, in kg."""
    wheel_mass: float = 0.655
    """Mass of each lower link with its wheel and motors, at the wheel centre, in kg."""
    body_half_length: float = 0.20
    """Half-length of the body box, in m (for belly contact)."""
    body_half_width: float = 0.15
    """Half-width of the body box, in m (for belly contact)."""
    body_bottom: float = -0.06
    """Height of the body's belly in the body frame, in m."""
    arm_mount: tuple[float, float] = (0.12, 0.06)
    """Manipulator base (x, z) in the body frame, in m. Appendix B folds it into its constant
    terms with the body's centre of mass, so only the drawing and the ``body_com`` fit see it."""
    arm_upper_length: float = 0.1961
    """Manipulator upper-arm length, in m: Appendix B's upper-arm moment 0.02796 of the total
    mass = (arm_upper_mass / 2 + arm_fore_mass) * arm_upper_length / total_mass."""
    arm_fore_length: float = 0.3128
    """Manipulator forearm length, in m: Appendix B's forearm moment 0.01464 of the total mass =
    arm_fore_mass * arm_fore_length / 2 / total_mass."""
    arm_upper_mass: float = 1.15
    """Manipulator upper-arm mass, at its midpoint, in kg."""
    arm_fore_mass: float = 1.10
    """Manipulator forearm mass (with the gripper), at its midpoint, in kg."""
    arm_shoulder_offset_deg: float = 12.1467
    """Appendix B's 0.212 rad, in deg: the upper arm's elevation is ``arm_shoulder`` minus this."""
    arm_nominal_deg: tuple[float, float, float] = (0.0, 90.0, 90.0)
    """Nominal (yaw, shoulder, elbow) of the manipulator, in deg: Appendix B's ``eta``, the arm
    straight, forward, 77.85 deg up."""
    arm_lower_deg: tuple[float, float, float] = (-180.0, 12.1467, 0.0)
    """Lower joint limits of the manipulator (yaw, shoulder, elbow), in deg: the upper arm no
    lower than the deck it is mounted on (elevation 0), the forearm at most 90 deg down from
    the upper arm's line."""
    arm_upper_deg: tuple[float, float, float] = (180.0, 102.1467, 180.0)
    """Upper joint limits of the manipulator (yaw, shoulder, elbow), in deg: the upper arm at
    most vertical (past it the yaw reaches the same directions, as a turret's azimuth and
    elevation do), the forearm at most 90 deg up and back from the upper arm's line."""
    stability_weights: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    """K_1..K_4 of eq 12, one per tipover axis (Appendix B: A1..A4 = 1)."""
    shoulder_weight: float = 10.0
    """K_5, K_6 of eq 12 on (psi - psi')², per rad² (Appendix B: A5 = 10)."""
    arm_weight: float = 1.0
    """Clearance weight on each arm joint's (eta - eta')², per rad² (eq 11's general n-joint form)."""

    def __post_init__(self) -> None:
        positive = (
            "gravity wheel_radius half_width upper_link lower_link body_mass upper_link_mass "
            "wheel_mass body_half_length body_half_width arm_upper_length arm_fore_length "
            "arm_upper_mass arm_fore_mass"
        ).split()
        for name in positive:
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"rover parameter {name!r} must be a positive finite number, got {value!r}")
        for name, lo, hi in (
            ("shoulder_nominal_deg", 1.0, 179.0),
            ("shoulder_range_deg", 0.0, 89.0),
            ("differential_limit_deg", 0.0, 89.0),
            ("lower_link_tilt_deg", -45.0, 45.0),
            ("arm_shoulder_offset_deg", -90.0, 90.0),
        ):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and lo <= value <= hi):
                raise ValueError(f"rover parameter {name!r} must lie in [{lo}, {hi}], got {value!r}")
        lo_s = self.shoulder_nominal_deg - self.shoulder_range_deg
        hi_s = self.shoulder_nominal_deg + self.shoulder_range_deg
        if lo_s <= 0.0 or hi_s >= 180.0:
            raise ValueError(
                f"shoulder range [{lo_s}, {hi_s}] deg must stay inside (0, 180): "
                "check 'shoulder_nominal_deg' and 'shoulder_range_deg'"
            )
        for name in ("body_com", "arm_mount"):
            _check_vector(name, getattr(self, name), 2)
        for name in ("arm_nominal_deg", "arm_lower_deg", "arm_upper_deg"):
            _check_vector(name, getattr(self, name), 3)
        _check_vector("stability_weights", self.stability_weights, 4)
        if any(w <= 0 for w in self.stability_weights):
            raise ValueError(f"rover parameter 'stability_weights' must be positive, got {self.stability_weights!r}")
        for name in ("shoulder_weight", "arm_weight"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ValueError(f"rover parameter {name!r} must be a non-negative number, got {value!r}")
        for k, (lo, nom, hi) in enumerate(zip(self.arm_lower_deg, self.arm_nominal_deg, self.arm_upper_deg)):
            if not lo <= nom <= hi:
                raise ValueError(
                    f"arm joint {JOINT_NAMES[2 + k]!r}: nominal {nom} deg lies outside its limits [{lo}, {hi}]"
                )
        if not self.body_bottom < 0:
            raise ValueError(f"rover parameter 'body_bottom' must be below the pivots (< 0), got {self.body_bottom!r}")

    # ------------------------------------------------------------------ loading
    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> RoverParams:
        """Build from a mapping, refusing unknown keys (a typo must not fall back to a default)."""
        return cls(**strict_fields(cls, values, "rover"))

    @classmethod
    def from_yaml(cls, path: str | Path | None = None) -> RoverParams:
        """Load a YAML parameter set; ``None`` loads the shipped ``configs/srr_rover.yml``."""
        if path is None:
            text = resources.files("rough_terrain_gym.configs").joinpath("srr_rover.yml").read_text()
        else:
            text = read_parameter_file(path, "rover")
        try:
            data = yaml.safe_load(text) or {}
        except yaml.YAMLError as err:
            raise ValueError(f"rover parameter file is not valid YAML: {str(err).splitlines()[0]}") from None
        if not isinstance(data, dict):
            raise ValueError("a rover parameter file must hold a mapping of name: value")
        return cls.from_dict(data)

    def replace(self, **overrides: Any) -> RoverParams:
        """A copy with some values changed, validated like a fresh load."""
        merged = dataclasses.asdict(self)
        known = set(merged)
        unknown = sorted(set(overrides) - known)
        if unknown:
            raise ValueError(f"unknown rover parameter(s) {unknown}")
        merged.update(overrides)
        return RoverParams.from_dict(merged)

    # ------------------------------------------------------------------ derived
    @property
    def total_mass(self) -> float:
        """Total mass, in kg."""
        return self.body_mass + 4 * (self.upper_link_mass + self.wheel_mass) + self.arm_upper_mass + self.arm_fore_mass

    @property
    def weight(self) -> float:
        """Total weight, in N (Appendix B: 115.27 N)."""
        return self.total_mass * self.gravity

    @property
    def joint_lower(self) -> np.ndarray:
        """Lower joint limits, shape (5,), in rad."""
        lo = math.radians(self.shoulder_nominal_deg - self.shoulder_range_deg)
        return np.array([lo, lo, *np.radians(self.arm_lower_deg)])

    @property
    def joint_upper(self) -> np.ndarray:
        """Upper joint limits, shape (5,), in rad."""
        hi = math.radians(self.shoulder_nominal_deg + self.shoulder_range_deg)
        return np.array([hi, hi, *np.radians(self.arm_upper_deg)])

    @property
    def joint_nominal(self) -> np.ndarray:
        """Nominal joints theta', shape (5,), in rad."""
        s = math.radians(self.shoulder_nominal_deg)
        return np.array([s, s, *np.radians(self.arm_nominal_deg)])

    @property
    def clearance_weights(self) -> np.ndarray:
        """Weights of the clearance terms K (theta - theta')², shape (5,), per rad²."""
        return np.array([self.shoulder_weight] * 2 + [self.arm_weight] * 3)

    def as_array(self) -> np.ndarray:
        """The flat float64 vector the compiled kernels read (layout: the ``P_*`` indices)."""
        v = np.zeros(P_SIZE)
        v[P_R] = self.wheel_radius
        v[P_D2] = self.half_width
        v[P_A2] = self.upper_link
        v[P_A3] = self.lower_link
        v[P_TILT] = math.radians(self.lower_link_tilt_deg)
        v[P_M_BODY] = self.body_mass
        v[P_BX], v[P_BZ] = self.body_com
        v[P_M_UPPER] = self.upper_link_mass
        v[P_M_WHEEL] = self.wheel_mass
        v[P_MX], v[P_MZ] = self.arm_mount
        v[P_L_AU] = self.arm_upper_length
        v[P_L_AF] = self.arm_fore_length
        v[P_M_AU] = self.arm_upper_mass
        v[P_M_AF] = self.arm_fore_mass
        v[P_M_TOTAL] = self.total_mass
        v[P_ARM_OFFSET] = math.radians(self.arm_shoulder_offset_deg)
        v[P_COS_TILT] = math.cos(v[P_TILT])  # the kernels' trigonometry is their cost: do it once
        v[P_SIN_TILT] = math.sin(v[P_TILT])
        return v


def _check_vector(name: str, value: Any, length: int) -> None:
    try:
        values = [float(x) for x in value]
    except (TypeError, ValueError):
        raise ValueError(f"rover parameter {name!r} must be a list of {length} numbers, got {value!r}") from None
    if len(values) != length or not all(math.isfinite(x) for x in values):
        raise ValueError(f"rover parameter {name!r} must be {length} finite numbers, got {value!r}")


# Layout of RoverParams.as_array(), read by the compiled kernels.
(
    P_R,
    P_D2,
    P_A2,
    P_A3,
    P_TILT,
    P_M_BODY,
    P_BX,
    P_BZ,
    P_M_UPPER,
    P_M_WHEEL,
    P_MX,
    P_MZ,
    P_L_AU,
    P_L_AF,
    P_M_AU,
    P_M_AF,
    P_M_TOTAL,
    P_COS_TILT,
    P_SIN_TILT,
    P_ARM_OFFSET,
) = range(20)
P_SIZE = 20


@njit(cache=True)
def body_frame_geometry(p, joints, delta, contact_angles, wheel_centres, contacts, com):
    """Wheel centres, contact points and centre of mass in the body frame (compiled kernel).

    :param p: ``RoverParams.as_array()``.
    :param joints: shape (5,), rad.
    :param delta: differential angle, rad.
    :param contact_angles: shape (4,), rad, in the wheel plane from straight down toward +x.
    :param wheel_centres: out, shape (4, 3), m.
    :param contacts: out, shape (4, 3), m.
    :param com: out, shape (3,), m.
    """
    r = p[P_R]
    a2 = p[P_A2]
    a3 = p[P_A3]
    tilt = p[P_TILT]
    m_up = p[P_M_UPPER]
    m_wh = p[P_M_WHEEL]
    mx = p[P_M_BODY] * p[P_BX]
    mz = p[P_M_BODY] * p[P_BZ]
    my = 0.0
    for i in range(4):
        side = 1.0 if (i == 0 or i == 3) else -1.0
        front = 1.0 if i < 2 else -1.0
        psi = joints[0] if side > 0 else joints[1]
        rocker = side * delta
        # Upper link: spreads by +-psi from straight down, turned with its rocker.
        ang_u = front * psi + rocker
        kx = a2 * math.sin(ang_u)
        kz = -a2 * math.cos(ang_u)
        # Lower link: the parallel linkage keeps it at +-tilt to the rocker, whatever psi is.
        ang_l = front * tilt + rocker
        cx = kx + a3 * math.sin(ang_l)
        cz = kz - a3 * math.cos(ang_l)
        cy = side * p[P_D2]
        wheel_centres[i, 0] = cx
        wheel_centres[i, 1] = cy
        wheel_centres[i, 2] = cz
        lam = contact_angles[i]
        contacts[i, 0] = cx + r * math.sin(lam)
        contacts[i, 1] = cy
        contacts[i, 2] = cz - r * math.cos(lam)
        mx += m_up * 0.5 * kx + m_wh * cx
        my += (m_up + m_wh) * cy
        mz += m_up * 0.5 * kz + m_wh * cz
    # Manipulator (Appendix B's eta): its mass moment about the mount.
    amx, amy, amz = arm_moment_at(arm_constants(p), joints)[0:3]
    m_arm = p[P_M_AU] + p[P_M_AF]
    mx += m_arm * p[P_MX] + amx
    my += amy
    mz += m_arm * p[P_MZ] + amz
    m = p[P_M_TOTAL]
    com[0] = mx / m
    com[1] = my / m
    com[2] = mz / m


@njit(cache=True)
def rotation_matrix(roll, pitch, heading, out):
    """``R = Rz(heading) Ry(-pitch) Rx(roll)`` into ``out`` (3, 3): body to world."""
    attitude_partials(roll, pitch, heading, out, np.empty((3, 3)), np.empty((3, 3)))


@dataclasses.dataclass(frozen=True)
class RoverGeometry:
    """Forward-kinematics result; all arrays in metres.

    :ivar wheel_centres: shape (4, 3).
    :ivar contacts: shape (4, 3), wheel–ground contact points.
    :ivar com: shape (3,), centre of mass.
    """

    wheel_centres: np.ndarray
    contacts: np.ndarray
    com: np.ndarray


def forward_kinematics(
    params: RoverParams,
    joints: np.ndarray,
    delta: float = 0.0,
    contact_angles: np.ndarray | None = None,
    *,
    position: np.ndarray | None = None,
    roll: float = 0.0,
    pitch: float = 0.0,
    heading: float = 0.0,
) -> RoverGeometry:
    """Wheel centres, contact points and centre of mass.

    With the default pose arguments the result is in the body frame; give ``position``
    (the pivot midpoint in the world, shape (3,)) and the attitude for the world frame.

    :param joints: shape (5,), rad (see the module docstring for their order).
    :param delta: differential angle, rad.
    :param contact_angles: shape (4,), rad; default 0 (contact straight below each centre).
    """
    joints = np.asarray(joints, dtype=np.float64)
    if joints.shape != (N_JOINTS,):
        raise ValueError(f"joints must have shape (5,), got {joints.shape}")
    lam = np.zeros(N_WHEELS) if contact_angles is None else np.asarray(contact_angles, dtype=np.float64)
    if lam.shape != (N_WHEELS,):
        raise ValueError(f"contact_angles must have shape (4,), got {lam.shape}")
    centres = np.empty((4, 3))
    contacts = np.empty((4, 3))
    com = np.empty(3)
    body_frame_geometry(params.as_array(), joints, float(delta), lam, centres, contacts, com)
    if position is None and roll == 0.0 and pitch == 0.0 and heading == 0.0:
        return RoverGeometry(centres, contacts, com)
    rot = np.empty((3, 3))
    rotation_matrix(float(roll), float(pitch), float(heading), rot)
    origin = np.zeros(3) if position is None else np.asarray(position, dtype=np.float64)
    return RoverGeometry(centres @ rot.T + origin, contacts @ rot.T + origin, rot @ com + origin)


def link_points(params: RoverParams, joints: np.ndarray, delta: float = 0.0) -> dict[str, np.ndarray]:
    """Joint positions for drawing, in the body frame, m.

    :return: ``pivots`` (2, 3) left then right, ``knees`` (4, 3), ``wheel_centres`` (4, 3),
        ``arm`` (3, 3): base, elbow, tip.
    """
    joints = np.asarray(joints, dtype=np.float64)
    geo = forward_kinematics(params, joints, delta)
    d2 = params.half_width
    knees = np.empty((4, 3))
    for i in range(4):
        side, front = WHEEL_SIDE[i], WHEEL_FRONT[i]
        psi = joints[0] if side > 0 else joints[1]
        ang = front * psi + side * delta
        knees[i] = [params.upper_link * math.sin(ang), side * d2, -params.upper_link * math.cos(ang)]
    yaw = joints[2]
    e_u, e_f = arm_link_elevations(arm_constants(params.as_array()), joints[3], joints[4])
    # Appendix B's yaw is clockwise seen from above: the reach points along (cos yaw, -sin yaw).
    direction_u = np.array([math.cos(e_u) * math.cos(yaw), -math.cos(e_u) * math.sin(yaw), math.sin(e_u)])
    direction_f = np.array([math.cos(e_f) * math.cos(yaw), -math.cos(e_f) * math.sin(yaw), math.sin(e_f)])
    base = np.array([params.arm_mount[0], 0.0, params.arm_mount[1]])
    elbow = base + params.arm_upper_length * direction_u
    tip = elbow + params.arm_fore_length * direction_f
    return {
        "pivots": np.array([[0.0, d2, 0.0], [0.0, -d2, 0.0]]),
        "knees": knees,
        "wheel_centres": geo.wheel_centres,
        "arm": np.array([base, elbow, tip]),
    }


@njit(cache=True, inline="always")
def leg_constants(p):
    """The leg's fixed dimensions as :func:`leg_partials` takes them: ``(a2, a3, cos tilt, sin tilt)``."""
    return p[P_A2], p[P_A3], p[P_COS_TILT], p[P_SIN_TILT]


@njit(cache=True, inline="always")
def leg_partials(link, side, front, cos_psi, sin_psi, cos_delta, sin_delta):
    """One leg's wheel centre and knee in the body's xz plane, with their partials.

    Takes the leg's dimensions (:func:`leg_constants`) and sines and cosines, not angles, so
    that a caller vectorizing over poses can hoist the one and supply its own of the other.
    ``side`` is +1 left, -1 right; ``front`` +1 for a front leg, -1 for a rear one.

    :return: ``(x, z, knee_x, knee_z, dx_dpsi, dz_dpsi, dx_ddelta, dz_ddelta)``, m and m/rad.
        The knee moves with psi exactly as the centre does; its delta partial is
        ``side * front`` times its psi partial.
    """
    a2, a3, ct, st = link
    # sin/cos of (front*psi + side*delta) and (front*tilt + side*delta) by angle addition.
    s_u = front * sin_psi * cos_delta + side * cos_psi * sin_delta
    c_u = cos_psi * cos_delta - front * side * sin_psi * sin_delta
    s_l = front * st * cos_delta + side * ct * sin_delta
    c_l = ct * cos_delta - front * side * st * sin_delta
    kx = a2 * s_u
    kz = -a2 * c_u
    return (
        kx + a3 * s_l,
        kz - a3 * c_l,
        kx,
        kz,
        front * a2 * c_u,
        front * a2 * s_u,
        side * (a2 * c_u + a3 * c_l),
        side * (a2 * s_u + a3 * s_l),
    )


@njit(cache=True, inline="always")
def arm_constants(p):
    """The manipulator as :func:`arm_moment_partials` takes it:
    ``(l_upper, l_fore, m_upper, m_fore, shoulder_offset)``, m, kg and rad."""
    return p[P_L_AU], p[P_L_AF], p[P_M_AU], p[P_M_AF], p[P_ARM_OFFSET]


@njit(cache=True, inline="always")
def arm_link_elevations(arm, shoulder, elbow):
    """The upper arm's and the forearm's elevations above the body's xy plane, rad, from
    Appendix B's shoulder and elbow angles (``eta[1]``, ``eta[2]``): ``eta[1] - 0.212`` and
    ``eta[1] - 0.212 + eta[2] - pi/2``. Both grow with either angle at unit rate, which
    :func:`arm_moment_partials`'s partials assume."""
    up = shoulder - arm[4]
    return up, up + elbow - 0.5 * math.pi


@njit(cache=True, inline="always")
def arm_moment_partials(arm, cos_yaw, sin_yaw, cos_up, sin_up, cos_fore, sin_fore):
    """The manipulator's mass moment about its mount, body frame, with its partials.

    ``arm`` is :func:`arm_constants`; ``up`` and ``fore`` are :func:`arm_link_elevations`.
    Takes sines and cosines, not angles, so that a caller vectorizing over poses can supply
    its own. Divided by the total mass these are Appendix B's centre-of-mass terms in
    ``eta``: ``0.02796 cos(up) + 0.01464 sin(eta[1] + eta[2] - 0.212)`` of reach, along
    ``(cos eta[0], -sin eta[0])``, and ``0.02795 sin(up) - 0.01464 cos(...)`` of height.

    :return: 12 numbers, kg m and kg m/rad: the moment ``(x, y, z)``, then its partials over
        ``arm_yaw``, ``arm_shoulder`` and ``arm_elbow``, each ``(x, y, z)``.
    """
    lu, lf, m_au, m_af, _offset = arm
    a = (0.5 * m_au + m_af) * lu  # the upper arm's own half and the forearm carried at its end
    b = 0.5 * m_af * lf
    horiz = a * cos_up + b * cos_fore
    vert = a * sin_up + b * sin_fore
    # The shoulder turns both links (d horiz = -vert, d vert = horiz); the elbow the forearm only.
    dh_el = -b * sin_fore
    dv_el = b * cos_fore
    # Appendix B's yaw is clockwise seen from above: the reach points along (cos yaw, -sin yaw).
    return (
        cos_yaw * horiz, -sin_yaw * horiz, vert,
        -sin_yaw * horiz, -cos_yaw * horiz, 0.0,
        -cos_yaw * vert, sin_yaw * vert, horiz,
        cos_yaw * dh_el, -sin_yaw * dh_el, dv_el,
    )  # fmt: skip


@njit(cache=True, inline="always")
def arm_moment_at(arm, joints):
    """:func:`arm_moment_partials` at the pose ``joints`` (the 5-vector), for scalar callers."""
    up, fore = arm_link_elevations(arm, joints[3], joints[4])
    return arm_moment_partials(
        arm, math.cos(joints[2]), math.sin(joints[2]), math.cos(up), math.sin(up), math.cos(fore), math.sin(fore)
    )


@njit(cache=True)
def body_geometry_partials(p, joints, delta, centres, d_centres_psi, d_centres_delta, com, d_com):
    """Body-frame wheel centres and CoM with their partial derivatives (compiled kernel).

    Contact points are not included: the optimizer places them from the contact normals.

    :param centres: out (4, 3), m. :param d_centres_psi: out (4, 2): d(x, z)/d(own psi), m/rad.
    :param d_centres_delta: out (4, 2): d(x, z)/d(delta), m/rad. :param com: out (3,), m.
    :param d_com: out (3, 6): dCoM/d(psi_l, psi_r, delta, arm_yaw, arm_shoulder, arm_elbow), m/rad.
    """
    m_up = p[P_M_UPPER]
    m_wh = p[P_M_WHEEL]
    mtot = p[P_M_TOTAL]
    cd = math.cos(delta)
    sd = math.sin(delta)
    cos_psi = (math.cos(joints[0]), math.cos(joints[1]))
    sin_psi = (math.sin(joints[0]), math.sin(joints[1]))
    mx = p[P_M_BODY] * p[P_BX]
    my = 0.0
    mz = p[P_M_BODY] * p[P_BZ]
    for r in range(3):
        for k in range(6):
            d_com[r, k] = 0.0
    link = leg_constants(p)
    for i in range(4):
        side = 1.0 if (i == 0 or i == 3) else -1.0
        front = 1.0 if i < 2 else -1.0
        jp = 0 if side > 0 else 1
        x, z, kx, kz, dx_psi, dz_psi, dx_del, dz_del = leg_partials(link, side, front, cos_psi[jp], sin_psi[jp], cd, sd)
        centres[i, 0] = x
        centres[i, 1] = side * p[P_D2]
        centres[i, 2] = z
        d_centres_psi[i, 0] = dx_psi
        d_centres_psi[i, 1] = dz_psi
        d_centres_delta[i, 0] = dx_del
        d_centres_delta[i, 1] = dz_del
        mx += 0.5 * m_up * kx + m_wh * x
        my += (m_up + m_wh) * centres[i, 1]
        mz += 0.5 * m_up * kz + m_wh * z
        d_com[0, jp] += (0.5 * m_up + m_wh) * dx_psi / mtot
        d_com[2, jp] += (0.5 * m_up + m_wh) * dz_psi / mtot
        d_com[0, 2] += (0.5 * m_up * side * front * dx_psi + m_wh * dx_del) / mtot
        d_com[2, 2] += (0.5 * m_up * side * front * dz_psi + m_wh * dz_del) / mtot
    mom = arm_moment_at(arm_constants(p), joints)
    mx += (p[P_M_AU] + p[P_M_AF]) * p[P_MX] + mom[0]
    my += mom[1]
    mz += (p[P_M_AU] + p[P_M_AF]) * p[P_MZ] + mom[2]
    com[0] = mx / mtot
    com[1] = my / mtot
    com[2] = mz / mtot
    for k in range(3):
        for r in range(3):
            d_com[r, 3 + k] = mom[3 + 3 * k + r] / mtot


@njit(cache=True, inline="always")
def tilt_partials(cos_roll, sin_roll, cos_pitch, sin_pitch):
    """``Ry(-pitch) Rx(roll)`` and its partials over roll and pitch, from sines and cosines.

    :return: 27 numbers: the matrix, then d/droll, then d/dpitch, each row-major (3, 3).
    """
    cr = cos_roll
    sr = sin_roll
    cp = cos_pitch
    sp = sin_pitch
    return (
        cp, -sp * sr, -sp * cr, 0.0, cr, -sr, sp, cp * sr, cp * cr,
        0.0, -sp * cr, sp * sr, 0.0, -sr, -cr, 0.0, cp * cr, -cp * sr,
        -sp, -cp * sr, -cp * cr, 0.0, 0.0, 0.0, cp, -sp * sr, -sp * cr,
    )  # fmt: skip


@njit(cache=True)
def attitude_partials(roll, pitch, heading, rot, d_roll, d_pitch):
    """``R = Rz(heading) Ry(-pitch) Rx(roll)`` and its partials over roll and pitch, each (3, 3)."""
    t = tilt_partials(math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch))
    ch = math.cos(heading)
    sh = math.sin(heading)
    # Rz(heading) mixes rows 0 and 1 of the tilt and of its partials.
    for c in range(3):
        rot[0, c] = ch * t[c] - sh * t[3 + c]
        rot[1, c] = sh * t[c] + ch * t[3 + c]
        rot[2, c] = t[6 + c]
        d_roll[0, c] = ch * t[9 + c] - sh * t[12 + c]
        d_roll[1, c] = sh * t[9 + c] + ch * t[12 + c]
        d_roll[2, c] = t[15 + c]
        d_pitch[0, c] = ch * t[18 + c] - sh * t[21 + c]
        d_pitch[1, c] = sh * t[18 + c] + ch * t[21 + c]
        d_pitch[2, c] = t[24 + c]
