"""Settling the SRR on terrain (thesis §2.2: the SRR is externally reconfigurable).

Given the plan position and heading of the pivot midpoint and the joint angles, solve the
body height, roll, pitch and passive differential angle that put all four wheels on the
ground. Moving a shoulder moves its contact points, so this is solved again after every
reconfiguration.

Each wheel is a disk of radius r in the vertical plane along the heading (the roll tilt of
the wheel plane, at most r·sin(roll) of lateral shift, is neglected). Its centre rests at the
height of the disk's envelope over the terrain, ``max_s h(c + s·t) + sqrt(r² - s²)`` for s in
[-r, r] along the heading t; the maximizing s gives the contact point. Four such residuals in
four unknowns are solved by Newton's method. Where the solution would need more differential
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

from envs.srr.rover import N_JOINTS, P_R, RoverParams, body_frame_geometry, rotation_matrix
from envs.srr.terrain import Heightmap, terrain_height

ENVELOPE_SAMPLES = 15
"""Samples across the wheel's width for its envelope (a 1.4 cm spacing at r = 0.1008 m)."""

_GOLDEN = 0.6180339887498949
_GOLDEN_STEPS = 12  # shrinks the bracket of two samples to 0.3 % of it
_REFINE_WINDOW = 2e-3  # m: local maxima this close to the best sample are refined too

STATUS_OK = 0
STATUS_WHEEL_LIFTED = 1
STATUS_NOT_CONVERGED = 2
STATUS_NAMES = {STATUS_OK: "ok", STATUS_WHEEL_LIFTED: "wheel_lifted", STATUS_NOT_CONVERGED: "not_converged"}

_TOL = 1e-9  # m: residual at which Newton stops
_ACCEPT = 1e-4  # m: residual still counted as touching when Newton cycles on a kink (the envelope's own sampling error)
_FD = 1e-7  # step of the finite-difference Jacobian


@njit(cache=True)
def _envelope(heights, x0, y0, inv_res, cx, cy, ch, sh, r, contact):
    """Height of a wheel centre resting on the terrain at plan (cx, cy); writes the contact point."""
    n = ENVELOPE_SAMPLES
    ds = 2.0 * r / (n - 1)
    vals = np.empty(n)
    for k in range(n):
        s = -r + k * ds
        vals[k] = terrain_height(heights, x0, y0, inv_res, cx + s * ch, cy + s * sh) + math.sqrt(max(r * r - s * s, 0.0))
    raw_best = vals[0]
    for k in range(1, n):
        raw_best = max(raw_best, vals[k])
    # Refine every sampled local maximum near the best one by golden-section search: the true
    # envelope is continuous, while refining only the raw argmax (or fitting parabolas) jumps
    # when two bumps under the wheel swap rank, and Newton cannot cross a jump.
    best = -1e300
    s_best = 0.0
    for k in range(n):
        if vals[k] < raw_best - _REFINE_WINDOW:
            continue
        if (k > 0 and vals[k - 1] > vals[k]) or (k < n - 1 and vals[k + 1] > vals[k]):
            continue
        lo = -r + max(k - 1, 0) * ds
        hi = -r + min(k + 1, n - 1) * ds
        for _ in range(_GOLDEN_STEPS):
            m1 = hi - _GOLDEN * (hi - lo)
            m2 = lo + _GOLDEN * (hi - lo)
            f1 = terrain_height(heights, x0, y0, inv_res, cx + m1 * ch, cy + m1 * sh) + math.sqrt(max(r * r - m1 * m1, 0.0))
            f2 = terrain_height(heights, x0, y0, inv_res, cx + m2 * ch, cy + m2 * sh) + math.sqrt(max(r * r - m2 * m2, 0.0))
            if f1 >= f2:
                hi = m2
            else:
                lo = m1
        sm = 0.5 * (lo + hi)
        value = terrain_height(heights, x0, y0, inv_res, cx + sm * ch, cy + sm * sh) + math.sqrt(max(r * r - sm * sm, 0.0))
        if vals[k] > value:
            value = vals[k]
            sm = -r + k * ds
        if value > best:
            best = value
            s_best = sm
    contact[0] = cx + s_best * ch
    contact[1] = cy + s_best * sh
    contact[2] = best - math.sqrt(max(r * r - s_best * s_best, 0.0))
    return best


@njit(cache=True)
def _residuals(p, heights, x0, y0, inv_res, px, py, heading, joints, z, roll, pitch, delta, res, contacts_w,
               centres_w, com_w):
    rot = np.empty((3, 3))
    rotation_matrix(roll, pitch, heading, rot)
    lam = np.zeros(4)
    centres = np.empty((4, 3))
    contacts = np.empty((4, 3))
    com = np.empty(3)
    body_frame_geometry(p, joints, delta, lam, centres, contacts, com)
    ch = math.cos(heading)
    sh = math.sin(heading)
    pos = np.array([px, py, z])
    contact = np.empty(3)
    for i in range(4):
        for a in range(3):
            centres_w[i, a] = pos[a] + rot[a, 0] * centres[i, 0] + rot[a, 1] * centres[i, 1] + rot[a, 2] * centres[i, 2]
        env = _envelope(heights, x0, y0, inv_res, centres_w[i, 0], centres_w[i, 1], ch, sh, p[P_R], contact)
        res[i] = centres_w[i, 2] - env
        contacts_w[i, 0] = contact[0]
        contacts_w[i, 1] = contact[1]
        contacts_w[i, 2] = contact[2]
    for a in range(3):
        com_w[a] = pos[a] + rot[a, 0] * com[0] + rot[a, 1] * com[1] + rot[a, 2] * com[2]
    return rot


@njit(cache=True)
def _newton(p, heights, x0, y0, inv_res, px, py, heading, joints, u, free, wheels, max_iter):
    """Newton on the unknowns flagged in ``free`` (z, roll, pitch, delta) against ``wheels``."""
    n = 0
    for k in range(4):
        if free[k]:
            n += 1
    res = np.empty(4)
    res2 = np.empty(4)
    cw = np.empty((4, 3))
    ctr = np.empty((4, 3))
    com = np.empty(3)
    jac = np.empty((n, n))
    rhs = np.empty(n)
    for _ in range(max_iter):
        _residuals(p, heights, x0, y0, inv_res, px, py, heading, joints, u[0], u[1], u[2], u[3], res, cw, ctr, com)
        worst = 0.0
        for m in range(n):
            worst = max(worst, abs(res[wheels[m]]))
            rhs[m] = -res[wheels[m]]
        if worst < _TOL:
            return True
        col = 0
        for k in range(4):
            if not free[k]:
                continue
            saved = u[k]
            u[k] = saved + _FD
            _residuals(p, heights, x0, y0, inv_res, px, py, heading, joints, u[0], u[1], u[2], u[3], res2, cw, ctr,
                       com)
            u[k] = saved
            for m in range(n):
                jac[m, col] = (res2[wheels[m]] - res[wheels[m]]) / _FD
            col += 1
        step = np.linalg.solve(jac, rhs)
        # Damp large steps, then backtrack on the worst residual: the envelope of a wheel over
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
        trial = u.copy()
        for _bt in range(12):
            col = 0
            for k in range(4):
                if free[k]:
                    trial[k] = u[k] + scale * step[col]
                    col += 1
            _residuals(p, heights, x0, y0, inv_res, px, py, heading, joints, trial[0], trial[1], trial[2], trial[3],
                       res2, cw, ctr, com)
            worst_new = 0.0
            for m in range(n):
                worst_new = max(worst_new, abs(res2[wheels[m]]))
            if worst_new < worst:
                break
            scale *= 0.5
        u[:] = trial
    # Out of iterations: accept a pose whose wheels all lie within the contact tolerance.
    _residuals(p, heights, x0, y0, inv_res, px, py, heading, joints, u[0], u[1], u[2], u[3], res, cw, ctr, com)
    worst = 0.0
    for m in range(n):
        worst = max(worst, abs(res[wheels[m]]))
    return worst < _ACCEPT


@njit(cache=True)
def settle_kernel(p, heights, x0, y0, inv_res, px, py, heading, joints, u, delta_limit, belly, out_contacts,
                  out_centres, out_com, out_rot):
    """Compiled settle. ``u`` (z, roll, pitch, delta) is the warm start, overwritten with the pose.

    Returns ``(status, lifted_wheel, belly_contact)``; ``lifted_wheel`` is -1 when all four touch.
    """
    free = np.array([True, True, True, True])
    all_wheels = np.array([0, 1, 2, 3])
    start = u.copy()
    ok = _newton(p, heights, x0, y0, inv_res, px, py, heading, joints, u, free, all_wheels, 40)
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
        res = np.empty(4)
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
            if not _newton(p, heights, x0, y0, inv_res, px, py, heading, joints, trial, free3, wheels, 40):
                continue
            _residuals(p, heights, x0, y0, inv_res, px, py, heading, joints, trial[0], trial[1], trial[2], trial[3],
                       res, out_contacts, out_centres, out_com)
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
    res = np.empty(4)
    rot = _residuals(p, heights, x0, y0, inv_res, px, py, heading, joints, u[0], u[1], u[2], u[3], res,
                     out_contacts, out_centres, out_com)
    out_rot[:, :] = rot
    belly_contact = False
    for k in range(belly.shape[0]):
        bx = px + rot[0, 0] * belly[k, 0] + rot[0, 1] * belly[k, 1] + rot[0, 2] * belly[k, 2]
        by = py + rot[1, 0] * belly[k, 0] + rot[1, 1] * belly[k, 1] + rot[1, 2] * belly[k, 2]
        bz = u[0] + rot[2, 0] * belly[k, 0] + rot[2, 1] * belly[k, 1] + rot[2, 2] * belly[k, 2]
        if bz < terrain_height(heights, x0, y0, inv_res, bx, by):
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


def contact_angles_from(rotation: np.ndarray, centres: np.ndarray, contacts: np.ndarray) -> np.ndarray:
    """Contact angles in the body's wheel planes, shape (4,), rad (0 = straight below the centre)."""
    v = (contacts - centres) @ rotation  # world -> body: R^T v
    return np.arctan2(v[:, 0], -v[:, 2])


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
    status, lifted, belly = settle_kernel(
        p, terrain.heights, terrain.x0, terrain.y0, 1.0 / terrain.resolution, float(x), float(y), float(heading),
        joints, u, math.radians(params.differential_limit_deg), belly_points(params), contacts, centres, com, rot,
    )
    return SettledPose(
        position=np.array([x, y, u[0]]),
        roll=float(u[1]),
        pitch=float(u[2]),
        delta=float(u[3]),
        contacts=contacts,
        wheel_centres=centres,
        com=com,
        contact_angles=contact_angles_from(rot, centres, contacts),
        four_contact=status == STATUS_OK,
        lifted_wheel=None if lifted < 0 else int(lifted),
        belly_contact=bool(belly),
        status=STATUS_NAMES[int(status)],
    )
