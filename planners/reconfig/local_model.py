"""The local model of one measured pose (thesis §2.2): how the body follows the joints.

The SRR is externally reconfigurable: moving a shoulder slides its wheels along the ground and
turns the body. Each wheel is held touching the plane through its contact with the normal its
contact angle gives, its rim a disk in the body's wheel plane, and the body's height, roll,
pitch and differential follow the joints through those four contact constraints, to first
order: ``u = u0 + S (theta - theta0)``, with ``S`` from the constraints' analytic Jacobians at
the measured pose. The model is a flat vector laid out by ``layout.MODEL_FIELDS``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from rough_terrain_gym.envs.srr.rover import P_R, attitude_partials, body_geometry_partials
from rough_terrain_gym.planners.reconfig.layout import M_FORCE, M_MOMENT, M_N, M_S, M_THETA0, M_U0

_SINGULAR = 1e-12  # relative pivot below which the contact constraints do not fix the pose


@njit(cache=True)
def model_workspace():
    """Scratch arrays for :func:`local_model`, allocated once per batch."""
    return (
        np.empty((4, 3)),
        np.empty((4, 2)),
        np.empty((4, 2)),
        np.empty(3),
        np.empty((3, 6)),
        np.empty((3, 3)),
        np.empty((3, 3)),
        np.empty((3, 3)),
        np.empty(3),
        np.empty((4, 4)),
        np.empty((4, 5)),
    )


@njit(cache=True)
def _dot_rot(rot, x, y, z, a):
    return rot[a, 0] * x + rot[a, 1] * y + rot[a, 2] * z


@njit(cache=True, error_model="numpy")
def _solve_in_place(a, b):
    """Overwrite ``b`` with ``a^-1 b`` by Gaussian elimination with partial pivoting (``a`` is
    destroyed). Returns False, leaving ``b`` undefined, when ``a`` is singular."""
    n = a.shape[0]
    scale = 0.0
    for r in range(n):
        for col in range(n):
            scale = max(scale, abs(a[r, col]))
    for col in range(n):
        piv = col
        for r in range(col + 1, n):
            if abs(a[r, col]) > abs(a[piv, col]):
                piv = r
        if not abs(a[piv, col]) > _SINGULAR * scale:
            return False
        for q in range(n):
            a[col, q], a[piv, q] = a[piv, q], a[col, q]
        for q in range(b.shape[1]):
            b[col, q], b[piv, q] = b[piv, q], b[col, q]
        for r in range(col + 1, n):
            f = a[r, col] / a[col, col]
            for q in range(col, n):
                a[r, q] -= f * a[col, q]
            for q in range(b.shape[1]):
                b[r, q] -= f * b[col, q]
    for col in range(n - 1, -1, -1):
        for q in range(b.shape[1]):
            v = b[col, q]
            for r in range(col + 1, n):
                v -= a[col, r] * b[r, q]
            b[col, q] = v / a[col, col]
    return True


@njit(cache=True, error_model="numpy")
def local_model(p, joints, roll, pitch, delta, lam, force, moment, m, ws):
    """Build the local model ``m`` (``M_SIZE``,) of one measured pose.

    Wheel i must keep touching the plane through its contact with normal n_i. Its rim is a disk
    in the body's xz plane, whose centre stands ``r |v|`` off that plane, v = n - (n.e_y) e_y
    (e_y the body's y axis), so the residual is ``(W_i - W_i0).n_i - r (|v| - |v_0|)``;
    S = -(dres/du)^-1 dres/dtheta from the analytic partials. The arm does not move the
    wheels, so its columns of S are zero. Where the four constraints do not fix the pose (a
    singular dres/du, which needs every contact normal horizontal), S is zero: the attitude
    is held, as in Appendix B's sample code.
    """
    bc, dpsi, ddel, com, dcom, rot, drr, drp, n, ju, jt = ws
    r_w = p[P_R]
    body_geometry_partials(p, joints, delta, bc, dpsi, ddel, com, dcom)
    attitude_partials(roll, pitch, 0.0, rot, drr, drp)
    m[M_THETA0 : M_THETA0 + 5] = joints
    m[M_U0] = 0.0
    m[M_U0 + 1] = roll
    m[M_U0 + 2] = pitch
    m[M_U0 + 3] = delta
    jt[:] = 0.0
    for i in range(4):
        # Contact direction in the body's wheel plane is (sin lam, 0, -cos lam); the normal is its opposite.
        bx = -math.sin(lam[i])
        bz = math.cos(lam[i])
        for a in range(3):
            n[a] = rot[a, 0] * bx + rot[a, 2] * bz
            m[M_N + 3 * i + a] = n[a]
        x, y, z = bc[i, 0], bc[i, 1], bc[i, 2]
        # The wheel is a disk in the body's xz plane: its centre stands r*|v| off the plane,
        # v the normal's part in the wheel plane, so turning the body about x lowers it.
        ny = n[0] * rot[0, 1] + n[1] * rot[1, 1] + n[2] * rot[2, 1]
        v_len = math.sqrt(max(1.0 - ny * ny, 1e-12))
        ny_roll = n[0] * drr[0, 1] + n[1] * drr[1, 1] + n[2] * drr[2, 1]
        ny_pitch = n[0] * drp[0, 1] + n[1] * drp[1, 1] + n[2] * drp[2, 1]
        ju[i, 0] = n[2]
        ju[i, 1] = r_w * ny * ny_roll / v_len
        ju[i, 2] = r_w * ny * ny_pitch / v_len
        ju[i, 3] = 0.0
        own = 0 if (i == 0 or i == 3) else 1
        for a in range(3):
            ju[i, 1] += n[a] * _dot_rot(drr, x, y, z, a)
            ju[i, 2] += n[a] * _dot_rot(drp, x, y, z, a)
            ju[i, 3] += n[a] * _dot_rot(rot, ddel[i, 0], 0.0, ddel[i, 1], a)
            jt[i, own] += n[a] * _dot_rot(rot, dpsi[i, 0], 0.0, dpsi[i, 1], a)
    solved = _solve_in_place(ju, jt)
    for i in range(4):
        for k in range(5):
            m[M_S + 5 * i + k] = -jt[i, k] if solved else 0.0
    m[M_FORCE : M_FORCE + 3] = force
    m[M_MOMENT : M_MOMENT + 3] = moment
