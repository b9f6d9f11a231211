"""Settling the SRR on terrain (thesis §2.2: the SRR is externally reconfigurable).

Given the plan position and heading of the pivot midpoint and the joint angles, solve the
body height, roll, pitch and passive differential angle that put all four wheels on the
ground. Moving a shoulder moves its contact points, so this is solved again after every
reconfiguration.

Each wheel is a disk of radius r in the body's xz plane (the rocker plane), so it tilts with
the roll: on a 30 deg cross-slope its contact lies r·sin(30 deg) = 5 cm uphill of the point
below its centre, which narrows the support on the downhill side. A wheel's residual is the
smallest height of its rim above the terrain (zero in contact); the lowest rim point is the
contact point, and its rim angle the contact angle. Four such residuals in four unknowns are
solved by Newton's method. Where the solution would need more differential
travel than the joint allows, the rover cannot keep four contacts: the differential is held
at its limit, the three-contact pose that carries the weight is solved, and the lifted wheel
is reported. A pose is never returned as four-contact unless it is one.

This module never imports gymnasium.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from numba import njit

from rough_terrain_gym.envs.srr.rover import N_JOINTS, P_R, RoverParams, attitude_partials, body_geometry_partials
from rough_terrain_gym.envs.srr.terrain import Heightmap, terrain_height, terrain_height_gradient

RIM_SAMPLES = 25
"""Samples of the wheel rim's lower half (7 deg apart: 1.2 cm of rim at r = 0.1008 m)."""
RIM_HALF_ANGLE = math.radians(84.0)
"""Rim angles searched either side of the body's down axis."""

_GOLDEN = 0.6180339887498949
_GOLDEN_STEPS = 12  # shrinks the bracket of two samples to 0.3 % of it
_REFINE_WINDOW = 2e-3  # m: local maxima this close to the best sample are refined too

STATUS_OK = 0
STATUS_WHEEL_LIFTED = 1
STATUS_NOT_CONVERGED = 2
STATUS_NAMES = {STATUS_OK: "ok", STATUS_WHEEL_LIFTED: "wheel_lifted", STATUS_NOT_CONVERGED: "not_converged"}

_TOL = 1e-9  # m: residual at which Newton stops
_ACCEPT = 1e-4  # m: residual still counted as touching when Newton cycles on a kink (the envelope's own sampling error)


_SAMPLE_ANGLES = np.array(
    [-RIM_HALF_ANGLE + k * (2.0 * RIM_HALF_ANGLE / (RIM_SAMPLES - 1)) for k in range(RIM_SAMPLES)]
)
"""The rim angles sampled, rad, as the search has always computed them."""
# The C library's sine and cosine, as the kernels call them: numpy's own can differ in the last
# bit on some CPUs (AVX-512), and a table must hold what the kernel would have computed.
_SAMPLE_SIN = np.array([math.sin(a) for a in _SAMPLE_ANGLES])
_SAMPLE_COS = np.array([math.cos(a) for a in _SAMPLE_ANGLES])
"""Their sines and cosines, computed once: half the settle's trigonometry was these 25."""

_GOLDEN_TABLE_STEPS = 6
"""Golden-section steps whose points' sines and cosines are tabulated (a 50 KB table)."""


def _golden_table() -> np.ndarray:
    """Sine and cosine of both points of every bracket the first :data:`_GOLDEN_TABLE_STEPS`
    golden-section steps can reach from each sample's bracket, shape (samples, nodes, 4):
    (sin m1, cos m1, sin m2, cos m2). Node 0 is the first bracket; node i's children are
    2i + 1 (``hi = m2``) and 2i + 2 (``lo = m1``). The points are computed in the kernel's
    floating-point operations and order, so every tabulated value is the one it would compute.
    """
    n = RIM_SAMPLES
    dphi = 2.0 * RIM_HALF_ANGLE / (n - 1)
    table = np.empty((n, 2**_GOLDEN_TABLE_STEPS - 1, 4))
    for k in range(n):
        brackets = [(0, -RIM_HALF_ANGLE + max(k - 1, 0) * dphi, -RIM_HALF_ANGLE + min(k + 1, n - 1) * dphi, 0)]
        while brackets:
            node, lo, hi, depth = brackets.pop()
            m1 = hi - _GOLDEN * (hi - lo)
            m2 = lo + _GOLDEN * (hi - lo)
            table[k, node] = math.sin(m1), math.cos(m1), math.sin(m2), math.cos(m2)
            if depth + 1 < _GOLDEN_TABLE_STEPS:
                brackets += [(2 * node + 1, lo, m2, depth + 1), (2 * node + 2, m1, hi, depth + 1)]
    return table


_GOLDEN_TABLE = _golden_table()


@njit(cache=True)
def _rim_point_gap(heights, x0, y0, inv_res, c, ex, ez, r, phi, point):
    """Height of the rim point at angle ``phi`` above the terrain; writes the point."""
    return _rim_point_gap_at(heights, x0, y0, inv_res, c, ex, ez, r, math.sin(phi), math.cos(phi), point)


@njit(cache=True, inline="always")
def _rim_point_gap_at(heights, x0, y0, inv_res, c, ex, ez, r, s, k, point):
    """:func:`_rim_point_gap` at the rim angle whose sine is ``s`` and cosine ``k``."""
    for a in range(3):
        point[a] = c[a] + r * (s * ex[a] - k * ez[a])
    return point[2] - terrain_height(heights, x0, y0, inv_res, point[0], point[1])


@njit(cache=True)
def _rim_clearance_into(heights, x0, y0, inv_res, c, ex, ez, r, contact, point, vals):
    """:func:`rim_clearance` with its scratch (``point``: 3, ``vals``: :data:`RIM_SAMPLES`) given."""
    n = RIM_SAMPLES
    dphi = 2.0 * RIM_HALF_ANGLE / (n - 1)
    raw_best = 1e300
    for k in range(n):
        vals[k] = _rim_point_gap_at(heights, x0, y0, inv_res, c, ex, ez, r, _SAMPLE_SIN[k], _SAMPLE_COS[k], point)
        raw_best = min(raw_best, vals[k])
    # Refine every sampled local minimum near the lowest by golden-section search: the true
    # clearance is continuous, while refining only the raw argmin jumps when two bumps under
    # the wheel swap rank, and Newton cannot cross a jump.
    best = 1e300
    phi_best = 0.0
    for k in range(n):
        if vals[k] > raw_best + _REFINE_WINDOW:
            continue
        if (k > 0 and vals[k - 1] < vals[k]) or (k < n - 1 and vals[k + 1] < vals[k]):
            continue
        lo = -RIM_HALF_ANGLE + max(k - 1, 0) * dphi
        hi = -RIM_HALF_ANGLE + min(k + 1, n - 1) * dphi
        node = 0
        for step in range(_GOLDEN_STEPS):
            m1 = hi - _GOLDEN * (hi - lo)
            m2 = lo + _GOLDEN * (hi - lo)
            if step < _GOLDEN_TABLE_STEPS:
                sc = _GOLDEN_TABLE[k, node]
                gap1 = _rim_point_gap_at(heights, x0, y0, inv_res, c, ex, ez, r, sc[0], sc[1], point)
                gap2 = _rim_point_gap_at(heights, x0, y0, inv_res, c, ex, ez, r, sc[2], sc[3], point)
            else:
                gap1 = _rim_point_gap(heights, x0, y0, inv_res, c, ex, ez, r, m1, point)
                gap2 = _rim_point_gap(heights, x0, y0, inv_res, c, ex, ez, r, m2, point)
            if gap1 <= gap2:
                hi = m2
                node = 2 * node + 1
            else:
                lo = m1
                node = 2 * node + 2
        phi = 0.5 * (lo + hi)
        value = _rim_point_gap(heights, x0, y0, inv_res, c, ex, ez, r, phi, point)
        if vals[k] < value:
            value = vals[k]
            phi = _SAMPLE_ANGLES[k]
        if value < best:
            best = value
            phi_best = phi
    _rim_point_gap(heights, x0, y0, inv_res, c, ex, ez, r, phi_best, contact)
    return best, phi_best


@njit(cache=True)
def rim_clearance(heights, x0, y0, inv_res, c, ex, ez, r, contact):
    """Smallest height of a wheel's rim above the terrain, and the rim angle where it occurs.

    The wheel is the disk of radius ``r`` about ``c`` in the plane of the body's x and z axes
    (``ex``, ``ez``, world frame): it tilts with the body's roll, so on a cross-slope its
    contact moves uphill of the point below the centre. Rim angle 0 is straight down the
    body's -z, positive toward +x. Writes the contact point (the lowest rim point).
    """
    return _rim_clearance_into(heights, x0, y0, inv_res, c, ex, ez, r, contact, np.empty(3), np.empty(RIM_SAMPLES))


@njit(cache=True)
def _scratch():
    """The buffers one settle reuses across its evaluations of the rims (about 4 in a step,
    up to hundreds when Newton backtracks), instead of allocating them at every evaluation."""
    return (
        np.empty((3, 3)),  # 0 d rot / d roll
        np.empty((3, 3)),  # 1 d rot / d pitch
        np.empty((4, 3)),  # 2 wheel centres, body frame
        np.empty((4, 2)),  # 3 d centres / d psi
        np.empty((4, 2)),  # 4 d centres / d delta
        np.empty(3),  # 5 CoM, body frame
        np.empty((3, 6)),  # 6 d CoM / d joints
        np.empty(3),  # 7 a contact point
        np.empty(3),  # 8 a wheel centre
        np.empty(3),  # 9 a contact, body frame
        np.empty(3),  # 10 rim point
        np.empty(RIM_SAMPLES),  # 11 rim samples
        np.empty(3),  # 12 d contact / d roll
        np.empty(3),  # 13 d contact / d pitch
        np.empty(3),  # 14 d contact / d delta
    )


@njit(cache=True)
def _residuals(p, ground, px, py, heading, joints, u, res, contacts_w, centres_w, com_w, angles, jac, rot, scratch):
    """Rim clearances of the four wheels at pose ``u`` = (z, roll, pitch, delta), and their Jacobian.

    ``jac[i, k]`` = d(clearance_i)/d(u_k), taken at the lowest rim point (the clearance is a
    minimum over the rim, so by the envelope theorem only the point's motion counts).
    Writes the attitude into ``rot`` (3, 3); ``scratch`` is :func:`_scratch`'s.
    """
    z, roll, pitch, delta = u[0], u[1], u[2], u[3]
    heights, x0, y0, inv_res = ground
    drr, drp, centres, dpsi, ddel, com, dcom = scratch[:7]
    contact, centre, b, point, vals, d_roll, d_pitch, d_delta = scratch[7:]
    attitude_partials(roll, pitch, heading, rot, drr, drp)
    body_geometry_partials(p, joints, delta, centres, dpsi, ddel, com, dcom)
    r = p[P_R]
    for i in range(4):
        for a in range(3):
            base = px if a == 0 else (py if a == 1 else z)
            centre[a] = base + rot[a, 0] * centres[i, 0] + rot[a, 1] * centres[i, 1] + rot[a, 2] * centres[i, 2]
            centres_w[i, a] = centre[a]
        # The body's x and z axes in the world are the attitude's first and third columns.
        res[i], angles[i] = _rim_clearance_into(
            heights, x0, y0, inv_res, centre, rot[:, 0], rot[:, 2], r, contact, point, vals
        )
        contacts_w[i, 0] = contact[0]
        contacts_w[i, 1] = contact[1]
        contacts_w[i, 2] = contact[2]
        # The contact's body-frame position, and how it moves with each unknown.
        b[0] = centres[i, 0] + r * math.sin(angles[i])
        b[1] = centres[i, 1]
        b[2] = centres[i, 2] - r * math.cos(angles[i])
        _h, hx, hy = terrain_height_gradient(heights, x0, y0, inv_res, contact[0], contact[1])
        jac[i, 0] = 1.0
        for a in range(3):
            d_roll[a] = drr[a, 0] * b[0] + drr[a, 1] * b[1] + drr[a, 2] * b[2]
            d_pitch[a] = drp[a, 0] * b[0] + drp[a, 1] * b[1] + drp[a, 2] * b[2]
            d_delta[a] = rot[a, 0] * ddel[i, 0] + rot[a, 2] * ddel[i, 1]
        jac[i, 1] = d_roll[2] - hx * d_roll[0] - hy * d_roll[1]
        jac[i, 2] = d_pitch[2] - hx * d_pitch[0] - hy * d_pitch[1]
        jac[i, 3] = d_delta[2] - hx * d_delta[0] - hy * d_delta[1]
    com_w[0] = px + rot[0, 0] * com[0] + rot[0, 1] * com[1] + rot[0, 2] * com[2]
    com_w[1] = py + rot[1, 0] * com[0] + rot[1, 1] * com[1] + rot[1, 2] * com[2]
    com_w[2] = z + rot[2, 0] * com[0] + rot[2, 1] * com[1] + rot[2, 2] * com[2]


@njit(cache=True)
def _newton(p, ground, px, py, heading, joints, u, free, wheels, max_iter, res, cw, ctr, com, ang, jac4, rot, scratch):
    """Newton on the unknowns flagged in ``free`` (z, roll, pitch, delta) against ``wheels``.

    Its last evaluation is at the ``u`` it leaves, so the residuals, contacts, centres, CoM,
    contact angles, Jacobian and attitude it leaves in ``res`` to ``rot`` are the pose's own.
    """
    n = 0
    for k in range(4):
        if free[k]:
            n += 1
    jac = np.empty((n, n))
    rhs = np.empty(n)
    trial = u.copy()
    _residuals(p, ground, px, py, heading, joints, u, res, cw, ctr, com, ang, jac4, rot, scratch)
    worst = 0.0
    for m in range(n):
        worst = max(worst, abs(res[wheels[m]]))
    for _ in range(max_iter):
        if worst < _TOL:
            return True
        for m in range(n):
            rhs[m] = -res[wheels[m]]
            col = 0
            for k in range(4):
                if free[k]:
                    jac[m, col] = jac4[wheels[m], k]
                    col += 1
        step = np.linalg.solve(jac, rhs)
        # Damp large steps, then backtrack on the worst residual: a wheel's clearance over
        # rocks has kinks where its contact jumps, and a full Newton step can cycle across them.
        scale = 1.0
        col = 0
        for k in range(4):
            if not free[k]:
                continue
            limit = 0.1 if k == 0 else 0.2
            if abs(step[col]) * scale > limit:
                scale = limit / abs(step[col])
            col += 1
        worst_new = worst
        for _bt in range(12):
            col = 0
            for k in range(4):
                if free[k]:
                    trial[k] = u[k] + scale * step[col]
                    col += 1
            _residuals(p, ground, px, py, heading, joints, trial, res, cw, ctr, com, ang, jac4, rot, scratch)
            worst_new = 0.0
            for m in range(n):
                worst_new = max(worst_new, abs(res[wheels[m]]))
            if worst_new < worst:
                break
            scale *= 0.5
        u[:] = trial
        worst = worst_new
    # Out of iterations: accept a pose whose wheels all lie within the contact tolerance.
    return worst < _ACCEPT


@njit(cache=True)
def settle_kernel(
    p, ground, px, py, heading, joints, u, delta_limit, belly, out_contacts, out_centres, out_com, out_rot, out_angles
):
    """Compiled settle on ``ground`` = (heights, x0, y0, 1 / resolution) of a :class:`Heightmap`.

    ``u`` (z, roll, pitch, delta) is the warm start, overwritten with the pose;
    the contact points, wheel centres, CoM, attitude and contact angles are written out.

    Returns ``(status, lifted_wheel, belly_contact)``; ``lifted_wheel`` is -1 when all four touch.
    """
    free = np.array([True, True, True, True])
    all_wheels = np.array([0, 1, 2, 3])
    jac4 = np.empty((4, 4))
    res = np.empty(4)
    scratch = _scratch()
    start = u.copy()
    outputs = (res, out_contacts, out_centres, out_com, out_angles, jac4, out_rot, scratch)
    ok = _newton(p, ground, px, py, heading, joints, u, free, all_wheels, 40, *outputs)
    status = STATUS_OK
    lifted = -1
    if not ok:
        status = STATUS_NOT_CONVERGED
    elif abs(u[3]) > delta_limit:
        # Four contacts would need more differential travel than the joint has: hold it at the
        # limit and find the three-contact pose whose support triangle carries the weight.
        status = STATUS_WHEEL_LIFTED
        sign = 1.0 if u[3] > 0 else -1.0
        free3 = np.array([True, True, True, False])
        best_u = u.copy()
        best_score = -1e300
        for omit in range(4):
            trial = start.copy()
            trial[3] = sign * delta_limit
            wheels = np.empty(3, dtype=np.int64)
            m = 0
            for w in range(4):
                if w != omit:
                    wheels[m] = w
                    m += 1
            if not _newton(p, ground, px, py, heading, joints, trial, free3, wheels, 40, *outputs):
                continue
            if res[omit] < -_TOL:
                continue  # the omitted wheel would be underground: not this triangle
            # Of the admissible triangles, the one whose edges the gravity line falls inside
            # (the largest minimum lever arm of the CoM about its three edges) carries the rover.
            score = 1e300
            for e in range(3):
                a = wheels[e]
                b = wheels[(e + 1) % 3]
                ex = out_contacts[b, 0] - out_contacts[a, 0]
                ey = out_contacts[b, 1] - out_contacts[a, 1]
                cx = out_com[0] - out_contacts[a, 0]
                cy = out_com[1] - out_contacts[a, 1]
                # Clockwise order seen from above puts the inside to the right of each edge.
                side = (ex * cy - ey * cx) / math.sqrt(ex * ex + ey * ey)
                score = min(score, -side)
            if score > best_score:
                best_score = score
                best_u[:] = trial
                lifted = omit
        u[:] = best_u
        # The outputs hold the last triangle tried: evaluate the chosen pose again.
        _residuals(p, ground, px, py, heading, joints, u, *outputs)
    rot = out_rot
    belly_contact = False
    for k in range(belly.shape[0]):
        bx = px + rot[0, 0] * belly[k, 0] + rot[0, 1] * belly[k, 1] + rot[0, 2] * belly[k, 2]
        by = py + rot[1, 0] * belly[k, 0] + rot[1, 1] * belly[k, 1] + rot[1, 2] * belly[k, 2]
        bz = u[0] + rot[2, 0] * belly[k, 0] + rot[2, 1] * belly[k, 1] + rot[2, 2] * belly[k, 2]
        if bz < terrain_height(ground[0], ground[1], ground[2], ground[3], bx, by):
            belly_contact = True
    return status, lifted, belly_contact


def belly_points(params: RoverParams) -> np.ndarray:
    """Corners and centre of the body's underside in the body frame, shape (5, 3), m."""
    hl, hw, zb = params.body_half_length, params.body_half_width, params.body_bottom
    return np.array([[hl, hw, zb], [hl, -hw, zb], [-hl, -hw, zb], [-hl, hw, zb], [0.0, 0.0, zb]])


@dataclasses.dataclass(frozen=True)
class SettledPose:
    """The rover at rest on the terrain.

    :ivar position: shape (3,), pivot midpoint in the world, m.
    :ivar roll, pitch, delta: body roll, body pitch and differential angle, rad.
    :ivar contacts: shape (4, 3), wheel–ground contact points (world), m.
    :ivar wheel_centres: shape (4, 3), m. :ivar com: shape (3,), m.
    :ivar contact_angles: shape (4,), rad, in the body's wheel planes (see ``rover``).
    :ivar four_contact: all four wheels on the ground.
    :ivar lifted_wheel: index of the wheel off the ground, or None.
    :ivar belly_contact: the body's underside touches the terrain.
    :ivar status: ``"ok"``, ``"wheel_lifted"`` or ``"not_converged"``.
    """

    position: np.ndarray
    roll: float
    pitch: float
    delta: float
    contacts: np.ndarray
    wheel_centres: np.ndarray
    com: np.ndarray
    contact_angles: np.ndarray
    four_contact: bool
    lifted_wheel: int | None
    belly_contact: bool
    status: str


def settle_on_terrain(
    params: RoverParams,
    terrain: Heightmap,
    x: float,
    y: float,
    heading: float,
    joints: np.ndarray,
    initial: tuple[float, float, float, float] | None = None,
) -> SettledPose:
    """Solve the pose in which all four wheels touch the terrain.

    :param x, y: plan position of the pivot midpoint, m. :param heading: rad about z.
    :param joints: shape (5,), rad. :param initial: warm start (z, roll, pitch, delta).
    """
    joints = np.asarray(joints, dtype=np.float64)
    if joints.shape != (N_JOINTS,) or not np.all(np.isfinite(joints)):
        raise ValueError(f"joints must be 5 finite angles, got {joints!r}")
    for name, value in (("x", x), ("y", y), ("heading", heading)):
        if not math.isfinite(value):
            raise ValueError(f"settle_on_terrain: {name} must be finite, got {value!r}")
    p = params.as_array()
    if initial is None:
        z0 = float(terrain.height(x, y)) + params.wheel_radius + params.lower_link + params.upper_link * 0.5
        initial = (z0, 0.0, 0.0, 0.0)
    u = np.array(initial, dtype=np.float64)
    contacts = np.empty((4, 3))
    centres = np.empty((4, 3))
    com = np.empty(3)
    rot = np.empty((3, 3))
    angles = np.empty(4)
    status, lifted, belly = settle_kernel(
        p,
        (terrain.heights, terrain.x0, terrain.y0, 1.0 / terrain.resolution),
        float(x),
        float(y),
        float(heading),
        joints,
        u,
        math.radians(params.differential_limit_deg),
        belly_points(params),
        contacts,
        centres,
        com,
        rot,
        angles,
    )
    return SettledPose(
        position=np.array([x, y, u[0]]),
        roll=float(u[1]),
        pitch=float(u[2]),
        delta=float(u[3]),
        contacts=contacts,
        wheel_centres=centres,
        com=com,
        contact_angles=angles,
        four_contact=status == STATUS_OK,
        lifted_wheel=None if lifted < 0 else int(lifted),
        belly_contact=bool(belly),
        status=STATUS_NAMES[int(status)],
    )
