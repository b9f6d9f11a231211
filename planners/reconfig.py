"""The thesis's stability-based pose optimizer for the SRR (§2.5, eq 11/12, Appendix B).

The performance index is

    Phi(theta) = sum_j K_j / g(gamma_j / gamma'_j) + sum_i K_{n+i} (theta_i - theta'_i)^2

with gamma_j the force–angle stability angle of tipover axis j, gamma'_j its value in the
nominal pose on level ground (Appendix B divides by ``theta_k_nom`` so that the weights
compare like with like; its hard-coded values are not its nominal pose's angles, and
``normalization="appendix_b"`` uses them instead), and theta' the nominal joints
(:mod:`envs.srr.index`).

The model is local (§2.2). It knows only what the rover senses: roll, pitch, differential,
joints and contact angles. The SRR is externally reconfigurable: moving a shoulder slides its
wheels along the ground and turns the body, so each wheel is held touching the plane through
its contact normal to its contact direction (the local terrain the contact angle describes),
its rim a disk in the body's wheel plane, and the body's height, roll, pitch and differential
follow the joints through those four contact constraints, to first order:
``u = u0 + S (theta - theta0)`` with ``S`` from the constraint Jacobians at the measured pose
(within 1 % of a full re-settle of Phi for 15 deg shoulder moves). Holding the attitude fixed
instead, as Appendix B's sample code does with its level-body constants, misjudges a
hillside: opening the uphill shoulder would only lift those wheels, not level the body. The
candidate joints are boxed to small changes from the current ones as well as to the joint
limits.

The box-constrained minimum is found by a projected Polak–Ribière conjugate-gradient method,
preconditioned by the Gauss–Newton Hessian of Phi, ``sum_j Phi''(gamma_j) J_j J_j^T + 2 diag(K)``
with J the stability angles' Jacobian (Nocedal and Wright, Algorithm 5.3, with the
preconditioner refreshed at each point): its first step is a Gauss–Newton step, and the
conjugacy makes up for the curvature the Gauss–Newton model leaves out. Each trial step starts
at the minimum of that model along the search direction, with Armijo backtracking behind it.
Appendix B's ``dfunc`` differentiates by finite differences of the whole model; here the
geometry's derivatives are analytic and only the stability angles are differenced, along the
geometry's tangents.

Poses are optimized side by side, one to each of ``LANES`` lanes, and every loop over the
lanes is straight-line code that LLVM compiles to vector instructions: four poses an
instruction on AVX2. A pose that converges hands its lane to the next. A single call is a
batch of one, so both go through the same code.
"""

from __future__ import annotations

import math

import numpy as np
from numba import literally, njit

from rough_terrain_gym.envs.srr.index import barrier_derivatives
from rough_terrain_gym.envs.srr.rover import (
    MODES,
    P_BX,
    P_BZ,
    P_D2,
    P_M_AF,
    P_M_AU,
    P_M_BODY,
    P_M_TOTAL,
    P_M_UPPER,
    P_M_WHEEL,
    P_MX,
    P_MZ,
    P_R,
    RoverParams,
    arm_constants,
    arm_link_elevations,
    arm_moment_partials,
    attitude_partials,
    body_geometry_partials,
    leg_constants,
    leg_partials,
    tilt_partials,
)
from rough_terrain_gym.envs.srr.stability import axis_sin_cos, normalizing_angles
from rough_terrain_gym.planners.lane_math import atan2, sincos

_FD_STAB = 1e-7  # step along the analytic geometry tangents for the stability angles' derivative
_ARMIJO = 1e-4
_MAX_BACKTRACKS = 40
_FIRST_STEP = 0.05  # rad: the largest joint's first move where the model sees no curvature
_SINGULAR = 1e-12  # relative pivot below which the contact constraints do not fix the pose

LANES = 128
"""Poses optimized side by side. Each round evaluates them all in one vectorized loop; 128
keeps the round's working set (about 1 kB a pose) in the L2 cache."""
ROW = LANES + 4
"""Row stride of the flat lane arrays: row r of lane s is at ``r * ROW + s``. A stride known
when compiling lets LLVM see that rows never overlap, where a run-time stride would have it
check every pair of rows at run time. The 4 extra lanes (32 B) keep any two of 128 rows
from sitting a multiple of 4 kB apart: with a 1 kB stride every fourth row would fall in the
same L1 sets, and the loops read and write dozens of rows at once."""

PRECONDITIONER = np.array([1.0, 1.0, 8.0, 8.0, 8.0])
"""Diagonal preconditioner for a point where the Gauss–Newton Hessian is not positive definite
to working precision: the arm joints' clearance weight is a tenth of the shoulders' and their
curvature correspondingly smaller, so their steps are scaled up."""

# Layout of the per-pose local model (one float64 vector, built by ``local_model``).
M_THETA0 = 0  # (5,) joints at the measured pose
M_U0 = 5  # (4,) z (= 0), roll, pitch, delta
M_N = 9  # (4, 3) unit contact normals (contact -> centre), world orientation
M_S = 21  # (4, 5) d(u)/d(theta) = -(d res/d u)^-1 (d res/d theta)
M_FORCE = 41  # (3,) net force, world, N
M_MOMENT = 44  # (3,) net moment, world, N m
M_SIZE = 47

# Layout of the problem constants (``PoseOptimizer._c``).
C_GNOM = 0  # (4,) nominal stability angles
C_KSTAB = 4  # (4,) stability weights
C_KCLEAR = 8  # (5,) clearance weights
C_TNOM = 13  # (5,) nominal joints
C_STEP = 18  # (5,) largest change of each joint per call
C_JLO = 23  # (5,) lower joint limits
C_JHI = 28  # (5,) upper joint limits
C_PRE = 33  # (5,) diagonal preconditioner
C_ACTIVE = 38  # (5,) 1 for a joint this optimizer moves, else 0
C_MAXIT = 43  # CG iteration cap
C_GTOL = 44  # projected-gradient tolerance
C_SIZE = 45

# Layout of the evaluator's scratch, R_SIZE rows of ROW: what the primal pass leaves for
# the tangent passes.
R_TRIG = 0  # (4,) cos roll, sin roll, cos pitch, sin pitch
R_WHEEL = 4  # (4, W_SIZE) per wheel, the ``W_*`` fields below
R_COM = 48  # (3,) centre of mass, world orientation, m
R_BCOM = 51  # (3,) centre of mass, body frame, m
R_DCOM = 54  # (6, 3) dCoM/d(psi_l, psi_r, delta, yaw, shoulder, elbow), body frame, m/rad
R_ATAN_COS = 72  # (4,) cos_j / (sin_j^2 + cos_j^2) of the stability angles' atan2 arguments
R_ATAN_SIN = 76  # (4,) sin_j / (sin_j^2 + cos_j^2)
R_DPHI = 80  # (4,) dPhi/dgamma_j
R_B2 = 84  # (4,) d2Phi/dgamma_j^2
R_PHI = 88  # Phi
R_GRAD = 89  # (5,) dPhi/dtheta, zero off the active joints, per rad
R_JAC = 94  # (5, 4) dgamma_j/dtheta_k at R_JAC + 4 k + j
R_SIZE = 114
# Per wheel: centre x and z (body), d(x, z)/dpsi, d(x, z)/ddelta, n.e_y, 1/|v|, contact (world).
W_X, W_Z, W_DPSI, W_DDELTA, W_NY, W_INV_VLEN, W_CONTACT, W_SIZE = 0, 1, 2, 4, 6, 7, 8, 11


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


# The evaluator. One pass over the lanes computes Phi and leaves its pieces in the scratch;
# then one pass per active joint differentiates the stability angles along that joint's
# tangent. Every pass is straight-line code over the lanes, which LLVM vectorizes: the
# trigonometry is ``lane_math``'s, tuples are only ever unpacked or sliced by constants (an
# index computed at run time becomes a switch), and nothing inside a lane loop allocates.


@njit(cache=True, inline="always", error_model="numpy")
def _rotate(r, x, y, z):
    """The row-major 3x3 matrix ``r`` (a 9-tuple) times (x, y, z)."""
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = r
    return r00 * x + r01 * y + r02 * z, r10 * x + r11 * y + r12 * z, r20 * x + r21 * y + r22 * z


@njit(cache=True, inline="always", error_model="numpy")
def _place_wheel(M, SC, s, i, rot, leg, y, r_wheel, z):
    """Wheel i's contact: the lowest rim point on its contact plane, along v = n - (n.e_y) e_y
    normalized (e_y the body's y axis, in which the rim is a disk). Keeps what the tangent
    passes need in the scratch and returns the contact (3-tuple, world orientation, m)."""
    x, zb, _kx, _kz, dx_psi, dz_psi, dx_del, dz_del = leg
    nx = M[(M_N + 3 * i) * ROW + s]
    ny = M[(M_N + 3 * i + 1) * ROW + s]
    nz = M[(M_N + 3 * i + 2) * ROW + s]
    _r00, ex, _r02, _r10, ey, _r12, _r20, ez, _r22 = rot
    e_n = nx * ex + ny * ey + nz * ez
    # |v| >= 1e-6, written as a select: numba's max() here keeps LLVM from vectorizing the loop.
    v_sq = 1.0 - e_n * e_n
    inv_v = 1.0 / math.sqrt(v_sq if v_sq > 1e-12 else 1e-12)
    rx, ry, rz = _rotate(rot, x, y, zb)
    r_w = r_wheel * inv_v
    contact = (rx - r_w * (nx - e_n * ex), ry - r_w * (ny - e_n * ey), rz - r_w * (nz - e_n * ez) + z)
    b = R_WHEEL + W_SIZE * i
    SC[(b + W_X) * ROW + s] = x
    SC[(b + W_Z) * ROW + s] = zb
    SC[(b + W_DPSI) * ROW + s] = dx_psi
    SC[(b + W_DPSI + 1) * ROW + s] = dz_psi
    SC[(b + W_DDELTA) * ROW + s] = dx_del
    SC[(b + W_DDELTA + 1) * ROW + s] = dz_del
    SC[(b + W_NY) * ROW + s] = e_n
    SC[(b + W_INV_VLEN) * ROW + s] = inv_v
    SC[(b + W_CONTACT) * ROW + s] = contact[0]
    SC[(b + W_CONTACT + 1) * ROW + s] = contact[1]
    SC[(b + W_CONTACT + 2) * ROW + s] = contact[2]
    return contact


@njit(cache=True, inline="always", error_model="numpy")
def _angle_parts(c0, c1, c2, c3, com, force, moment):
    """The four stability angles of contacts c0..c3 (3-tuples, clockwise) about ``com``, as
    ``atan2``'s arguments: ``(sin_0, cos_0, ..., sin_3, cos_3)``."""
    gx, gy, gz = com
    fx, fy, fz = force
    mx, my, mz = moment
    x0, y0, z0 = c0[0] - gx, c0[1] - gy, c0[2] - gz
    x1, y1, z1 = c1[0] - gx, c1[1] - gy, c1[2] - gz
    x2, y2, z2 = c2[0] - gx, c2[1] - gy, c2[2] - gz
    x3, y3, z3 = c3[0] - gx, c3[1] - gy, c3[2] - gz
    s0, k0 = axis_sin_cos(x0, y0, z0, x1, y1, z1, fx, fy, fz, mx, my, mz)
    s1, k1 = axis_sin_cos(x1, y1, z1, x2, y2, z2, fx, fy, fz, mx, my, mz)
    s2, k2 = axis_sin_cos(x2, y2, z2, x3, y3, z3, fx, fy, fz, mx, my, mz)
    s3, k3 = axis_sin_cos(x3, y3, z3, x0, y0, z0, fx, fy, fz, mx, my, mz)
    return s0, k0, s1, k1, s2, k2, s3, k3


@njit(cache=True, inline="always", error_model="numpy")
def _force_moment(M, s):
    return (
        (M[M_FORCE * ROW + s], M[(M_FORCE + 1) * ROW + s], M[(M_FORCE + 2) * ROW + s]),
        (M[M_MOMENT * ROW + s], M[(M_MOMENT + 1) * ROW + s], M[(M_MOMENT + 2) * ROW + s]),
    )


@njit(cache=True, inline="always", error_model="numpy")
def _stability_term(SC, s, j, sin_part, cos_part, g_nom, k_j):
    """K_j barrier(gamma_j / gamma'_j) of gamma_j = atan2(sin_part, cos_part); keeps
    dPhi/dgamma_j, d2Phi/dgamma_j^2 and what turns a move of the parts into one of gamma_j:
    dgamma = (cos d(sin) - sin d(cos)) / (sin^2 + cos^2)."""
    value, slope, curvature = barrier_derivatives(atan2(sin_part, cos_part) / g_nom)
    norm = 1.0 / (sin_part * sin_part + cos_part * cos_part)
    SC[(R_ATAN_COS + j) * ROW + s] = cos_part * norm
    SC[(R_ATAN_SIN + j) * ROW + s] = sin_part * norm
    SC[(R_DPHI + j) * ROW + s] = k_j * slope / g_nom
    SC[(R_B2 + j) * ROW + s] = k_j * curvature / (g_nom * g_nom)
    return k_j * value


@njit(cache=True, inline="always", error_model="numpy")
def _put3(SC, row, s, v):
    SC[row * ROW + s] = v[0]
    SC[(row + 1) * ROW + s] = v[1]
    SC[(row + 2) * ROW + s] = v[2]


@njit(cache=True, error_model="numpy")
def _primal_pass(p, c, M, X, n, SC):
    """Phi at the joints ``X[:, s]`` under the models ``M[:, s]``, for lanes s < n, into the
    scratch ``SC`` with what the tangent passes need, among it the Gauss–Newton curvature
    weights ``d2Phi/dgamma_j^2``.

    Every constant is read before the loop: a load from ``p`` or ``c`` inside it would be one
    more array that LLVM must check at run time against the stores, and past eight such
    checks it does not vectorize.
    """
    m_up = p[P_M_UPPER]
    m_wh = p[P_M_WHEEL]
    mtot = p[P_M_TOTAL]
    m_arm = p[P_M_AU] + p[P_M_AF]
    body_x = p[P_M_BODY] * p[P_BX] + m_arm * p[P_MX]
    body_z = p[P_M_BODY] * p[P_BZ] + m_arm * p[P_MZ]
    link = leg_constants(p)
    arm = arm_constants(p)
    r_wheel = p[P_R]
    d2 = p[P_D2]
    g_nom = (c[C_GNOM], c[C_GNOM + 1], c[C_GNOM + 2], c[C_GNOM + 3])
    k_stab = (c[C_KSTAB], c[C_KSTAB + 1], c[C_KSTAB + 2], c[C_KSTAB + 3])
    k0, k1, k2, k3, k4 = c[C_KCLEAR], c[C_KCLEAR + 1], c[C_KCLEAR + 2], c[C_KCLEAR + 3], c[C_KCLEAR + 4]
    n0, n1, n2, n3, n4 = c[C_TNOM], c[C_TNOM + 1], c[C_TNOM + 2], c[C_TNOM + 3], c[C_TNOM + 4]
    for s in range(n):
        # The pose follows the joints to first order: u = u0 + S (theta - theta0).
        z = M[M_U0 * ROW + s]
        roll = M[(M_U0 + 1) * ROW + s]
        pitch = M[(M_U0 + 2) * ROW + s]
        delta = M[(M_U0 + 3) * ROW + s]
        for k in range(5):
            dk = X[k * ROW + s] - M[(M_THETA0 + k) * ROW + s]
            z += M[(M_S + k) * ROW + s] * dk
            roll += M[(M_S + 5 + k) * ROW + s] * dk
            pitch += M[(M_S + 10 + k) * ROW + s] * dk
            delta += M[(M_S + 15 + k) * ROW + s] * dk
        s_left, c_left = sincos(X[0 * ROW + s])
        s_right, c_right = sincos(X[1 * ROW + s])
        s_del, c_del = sincos(delta)
        s_roll, c_roll = sincos(roll)
        s_pitch, c_pitch = sincos(pitch)
        SC[R_TRIG * ROW + s] = c_roll
        SC[(R_TRIG + 1) * ROW + s] = s_roll
        SC[(R_TRIG + 2) * ROW + s] = c_pitch
        SC[(R_TRIG + 3) * ROW + s] = s_pitch
        rot = tilt_partials(c_roll, s_roll, c_pitch, s_pitch)[0:9]
        leg0 = leg_partials(link, 1.0, 1.0, c_left, s_left, c_del, s_del)
        leg1 = leg_partials(link, -1.0, 1.0, c_right, s_right, c_del, s_del)
        leg2 = leg_partials(link, -1.0, -1.0, c_right, s_right, c_del, s_del)
        leg3 = leg_partials(link, 1.0, -1.0, c_left, s_left, c_del, s_del)
        c0 = _place_wheel(M, SC, s, 0, rot, leg0, d2, r_wheel, z)
        c1 = _place_wheel(M, SC, s, 1, rot, leg1, -d2, r_wheel, z)
        c2 = _place_wheel(M, SC, s, 2, rot, leg2, -d2, r_wheel, z)
        c3 = _place_wheel(M, SC, s, 3, rot, leg3, d2, r_wheel, z)
        # Centre of mass in the body frame, summed as in ``body_geometry_partials``; the
        # upper links' delta partial is side * front times their psi partial.
        x0, z0, kx0, kz0, dxp0, dzp0, dxd0, dzd0 = leg0
        x1, z1, kx1, kz1, dxp1, dzp1, dxd1, dzd1 = leg1
        x2, z2, kx2, kz2, dxp2, dzp2, dxd2, dzd2 = leg2
        x3, z3, kx3, kz3, dxp3, dzp3, dxd3, dzd3 = leg3
        mx = body_x + 0.5 * m_up * (kx0 + kx1 + kx2 + kx3) + m_wh * (x0 + x1 + x2 + x3)
        mz = body_z + 0.5 * m_up * (kz0 + kz1 + kz2 + kz3) + m_wh * (z0 + z1 + z2 + z3)
        s_yaw, c_yaw = sincos(X[2 * ROW + s])
        up, fore = arm_link_elevations(arm, X[3 * ROW + s], X[4 * ROW + s])
        s_up, c_up = sincos(up)
        s_fore, c_fore = sincos(fore)
        mom = arm_moment_partials(arm, c_yaw, s_yaw, c_up, s_up, c_fore, s_fore)
        bcom = ((mx + mom[0]) / mtot, mom[1] / mtot, (mz + mom[2]) / mtot)
        w = (0.5 * m_up + m_wh) / mtot
        _put3(SC, R_DCOM, s, (w * (dxp0 + dxp3), 0.0, w * (dzp0 + dzp3)))
        _put3(SC, R_DCOM + 3, s, (w * (dxp1 + dxp2), 0.0, w * (dzp1 + dzp2)))
        d_del_x = 0.5 * m_up * (dxp0 - dxp1 + dxp2 - dxp3) + m_wh * (dxd0 + dxd1 + dxd2 + dxd3)
        d_del_z = 0.5 * m_up * (dzp0 - dzp1 + dzp2 - dzp3) + m_wh * (dzd0 + dzd1 + dzd2 + dzd3)
        _put3(SC, R_DCOM + 6, s, (d_del_x / mtot, 0.0, d_del_z / mtot))
        _put3(SC, R_DCOM + 9, s, (mom[3] / mtot, mom[4] / mtot, mom[5] / mtot))
        _put3(SC, R_DCOM + 12, s, (mom[6] / mtot, mom[7] / mtot, mom[8] / mtot))
        _put3(SC, R_DCOM + 15, s, (mom[9] / mtot, mom[10] / mtot, mom[11] / mtot))
        gx, gy, gz = _rotate(rot, bcom[0], bcom[1], bcom[2])
        com = (gx, gy, gz + z)
        _put3(SC, R_BCOM, s, bcom)
        _put3(SC, R_COM, s, com)
        force, moment = _force_moment(M, s)
        s0, k0_, s1, k1_, s2, k2_, s3, k3_ = _angle_parts(c0, c1, c2, c3, com, force, moment)
        e0, e1, e2, e3, e4 = (
            X[0 * ROW + s] - n0,
            X[1 * ROW + s] - n1,
            X[2 * ROW + s] - n2,
            X[3 * ROW + s] - n3,
            X[4 * ROW + s] - n4,
        )
        SC[R_PHI * ROW + s] = (
            _stability_term(SC, s, 0, s0, k0_, g_nom[0], k_stab[0])
            + _stability_term(SC, s, 1, s1, k1_, g_nom[1], k_stab[1])
            + _stability_term(SC, s, 2, s2, k2_, g_nom[2], k_stab[2])
            + _stability_term(SC, s, 3, s3, k3_, g_nom[3], k_stab[3])
            + k0 * e0 * e0
            + k1 * e1 * e1
            + k2 * e2 * e2
            + k3 * e3 * e3
            + k4 * e4 * e4
        )


@njit(cache=True, inline="always", error_model="numpy")
def _moved_contact(M, SC, s, i, y, r_wheel, own, rot, drr, drp, dz, dr, dp, dd, h):
    """Wheel i's contact moved by ``h`` along a joint's tangent: the leg's own partials
    (``own`` = 1 when the joint is this leg's shoulder) and the pose's (dz, droll, dpitch,
    ddelta) through the model's S."""
    b = R_WHEEL + W_SIZE * i
    x = SC[(b + W_X) * ROW + s]
    zb = SC[(b + W_Z) * ROW + s]
    nx = M[(M_N + 3 * i) * ROW + s]
    ny = M[(M_N + 3 * i + 1) * ROW + s]
    nz = M[(M_N + 3 * i + 2) * ROW + s]
    e_n = SC[(b + W_NY) * ROW + s]
    inv_v = SC[(b + W_INV_VLEN) * ROW + s]
    tx = SC[(b + W_DDELTA) * ROW + s] * dd + own * SC[(b + W_DPSI) * ROW + s]
    tz = SC[(b + W_DDELTA + 1) * ROW + s] * dd + own * SC[(b + W_DPSI + 1) * ROW + s]
    # The rim direction w = v/|v| turns with the body's y axis: dw = (dv - w (w.dv)) / |v|.
    _r00, ex, _r02, _r10, ey, _r12, _r20, ez, _r22 = rot
    _a00, drx, _a02, _a10, dry, _a12, _a20, drz, _a22 = drr
    _b00, dpx, _b02, _b10, dpy, _b12, _b20, dpz, _b22 = drp
    dex = dr * drx + dp * dpx
    dey = dr * dry + dp * dpy
    dez = dr * drz + dp * dpz
    de_n = nx * dex + ny * dey + nz * dez
    wx = (nx - e_n * ex) * inv_v
    wy = (ny - e_n * ey) * inv_v
    wz = (nz - e_n * ez) * inv_v
    dvx = -de_n * ex - e_n * dex
    dvy = -de_n * ey - e_n * dey
    dvz = -de_n * ez - e_n * dez
    w_dv = wx * dvx + wy * dvy + wz * dvz
    ax, ay, az = _rotate(rot, tx, 0.0, tz)
    rx, ry, rz = _rotate(drr, x, y, zb)
    px, py, pz = _rotate(drp, x, y, zb)
    r_w = r_wheel * inv_v
    q = b + W_CONTACT
    return (
        SC[q * ROW + s] + h * (ax + dr * rx + dp * px - r_w * (dvx - wx * w_dv)),
        SC[(q + 1) * ROW + s] + h * (ay + dr * ry + dp * py - r_w * (dvy - wy * w_dv)),
        SC[(q + 2) * ROW + s] + h * (az + dr * rz + dp * pz - r_w * (dvz - wz * w_dv) + dz),
    )


@njit(cache=True, inline="always", error_model="numpy")
def _contact(SC, s, i):
    q = R_WHEEL + W_SIZE * i + W_CONTACT
    return SC[q * ROW + s], SC[(q + 1) * ROW + s], SC[(q + 2) * ROW + s]


@njit(cache=True, inline="always", error_model="numpy")
def _angle_derivative(SC, s, k, j, sin_part, cos_part, h):
    # (cos sin' - sin cos') / (sin^2 + cos^2) = sin(gamma' - gamma) |v'| / |v| = dgamma + O(h^2)
    d_gamma = (SC[(R_ATAN_COS + j) * ROW + s] * sin_part - SC[(R_ATAN_SIN + j) * ROW + s] * cos_part) / h
    SC[(R_JAC + 4 * k + j) * ROW + s] = d_gamma
    return SC[(R_DPHI + j) * ROW + s] * d_gamma


@njit(cache=True, error_model="numpy")
def _tangent_pass(p, c, M, X, n, k, SC):
    """dgamma/dtheta_k and dPhi/dtheta_k into ``SC``, for lanes s < n, by a forward difference
    of the stability angles along the analytic geometry tangent (constants read before the
    loop, as in :func:`_primal_pass`)."""
    k = literally(k)
    h = _FD_STAB
    r_wheel = p[P_R]
    d2 = p[P_D2]
    k_clear = c[C_KCLEAR + k]
    t_nom = c[C_TNOM + k]
    own_left = 1.0 if k == 0 else 0.0
    own_right = 1.0 if k == 1 else 0.0
    col = R_DCOM + 3 * (k if k < 2 else k + 1)  # dcom's columns skip delta's
    for s in range(n):
        dz = M[(M_S + k) * ROW + s]
        dr = M[(M_S + 5 + k) * ROW + s]
        dp = M[(M_S + 10 + k) * ROW + s]
        dd = M[(M_S + 15 + k) * ROW + s]
        t = tilt_partials(
            SC[R_TRIG * ROW + s],
            SC[(R_TRIG + 1) * ROW + s],
            SC[(R_TRIG + 2) * ROW + s],
            SC[(R_TRIG + 3) * ROW + s],
        )
        rot = t[0:9]
        drr = t[9:18]
        drp = t[18:27]
        if k >= 2:  # the arm moves no wheel (its columns of S are zero): only the CoM moves
            c0 = _contact(SC, s, 0)
            c1 = _contact(SC, s, 1)
            c2 = _contact(SC, s, 2)
            c3 = _contact(SC, s, 3)
        else:
            c0 = _moved_contact(M, SC, s, 0, d2, r_wheel, own_left, rot, drr, drp, dz, dr, dp, dd, h)
            c1 = _moved_contact(M, SC, s, 1, -d2, r_wheel, own_right, rot, drr, drp, dz, dr, dp, dd, h)
            c2 = _moved_contact(M, SC, s, 2, -d2, r_wheel, own_right, rot, drr, drp, dz, dr, dp, dd, h)
            c3 = _moved_contact(M, SC, s, 3, d2, r_wheel, own_left, rot, drr, drp, dz, dr, dp, dd, h)
        bx = SC[R_BCOM * ROW + s]
        by = SC[(R_BCOM + 1) * ROW + s]
        bz = SC[(R_BCOM + 2) * ROW + s]
        ax, ay, az = _rotate(
            rot,
            SC[col * ROW + s] + SC[(R_DCOM + 6) * ROW + s] * dd,
            SC[(col + 1) * ROW + s] + SC[(R_DCOM + 7) * ROW + s] * dd,
            SC[(col + 2) * ROW + s] + SC[(R_DCOM + 8) * ROW + s] * dd,
        )
        rx, ry, rz = _rotate(drr, bx, by, bz)
        px, py, pz = _rotate(drp, bx, by, bz)
        com = (
            SC[R_COM * ROW + s] + h * (ax + dr * rx + dp * px),
            SC[(R_COM + 1) * ROW + s] + h * (ay + dr * ry + dp * py),
            SC[(R_COM + 2) * ROW + s] + h * (az + dr * rz + dp * pz + dz),
        )
        force, moment = _force_moment(M, s)
        s0, k0, s1, k1, s2, k2, s3, k3 = _angle_parts(c0, c1, c2, c3, com, force, moment)
        SC[(R_GRAD + k) * ROW + s] = (
            2.0 * k_clear * (X[k * ROW + s] - t_nom)
            + _angle_derivative(SC, s, k, 0, s0, k0, h)
            + _angle_derivative(SC, s, k, 1, s1, k1, h)
            + _angle_derivative(SC, s, k, 2, s2, k2, h)
            + _angle_derivative(SC, s, k, 3, s3, k3, h)
        )


@njit(cache=True, error_model="numpy")
def evaluate_lanes(p, c, M, X, n, SC):
    """At the joints ``X`` (5 rows of ``ROW``) under the models ``M``, for lanes s < n: Phi
    and the curvature weights, its gradient (zero off the active joints) and the stability
    angles' Jacobian into ``SC`` (rows ``R_PHI``, ``R_B2``, ``R_GRAD``, ``R_JAC``)."""
    _primal_pass(p, c, M, X, n, SC)
    # One tangent loop per joint, compiled for that joint (``literally``): every row it touches
    # is then a constant, as the vectorizer needs.
    if c[C_ACTIVE] > 0.0:
        _tangent_pass(p, c, M, X, n, 0, SC)
    if c[C_ACTIVE + 1] > 0.0:
        _tangent_pass(p, c, M, X, n, 1, SC)
    if c[C_ACTIVE + 2] > 0.0:
        _tangent_pass(p, c, M, X, n, 2, SC)
    if c[C_ACTIVE + 3] > 0.0:
        _tangent_pass(p, c, M, X, n, 3, SC)
    if c[C_ACTIVE + 4] > 0.0:
        _tangent_pass(p, c, M, X, n, 4, SC)
    for k in range(5):
        if not c[C_ACTIVE + k] > 0.0:
            for s in range(n):  # loops, not slices: a slice costs more than a short loop
                SC[(R_GRAD + k) * ROW + s] = 0.0
                for j in range(4):
                    SC[(R_JAC + 4 * k + j) * ROW + s] = 0.0


# The batch driver: projected Polak–Ribière CG, one pose a lane. A round evaluates every lane's
# trial point in one call of ``evaluate_lanes``, then ``_advance_lanes`` lets each lane accept
# or backtrack and plan its next trial, in straight-line code that is vectorized like the
# evaluator. A lane whose pose has converged takes the next pose of the batch, so the lanes
# stay full however many iterations each pose needs.

# Layout of the lanes' CG state, S_SIZE rows of ROW (flags as 0.0 / 1.0).
S_TRIAL = 0  # (5,) the joints to evaluate next, rad: the evaluator's X
S_X = 5  # (5,) current joints, rad
S_G = 10  # (5,) gradient there
S_D = 15  # (5,) search direction
S_GP = 20  # (5,) the projected gradient the direction was built from
S_LO = 25  # (5,) box, rad
S_HI = 30  # (5,)
S_JAC = 35  # (20,) dgamma_j/dtheta_k at S_JAC + 4 k + j
S_B2 = 55  # (4,) d2Phi/dgamma_j^2
S_F = 59  # Phi
S_GP_SQ = 60  # preconditioned |gp|^2 of the last direction
S_T = 61  # step of the pending trial
S_SLOPE = 62  # dPhi/dt along the direction at t = 0
S_START = 63  # 1: the pending trial is the lane's start point
S_STEEP = 64  # 1: the direction is steepest descent
S_BACKTRACKS = 65
S_ITERATIONS = 66
S_DONE = 67
S_EVALUATED = 68  # (R_SIZE - R_B2,) the evaluator's results for the trial, rows R_B2.. of its scratch
S_SIZE = S_EVALUATED + R_SIZE - R_B2


# Five-vectors as tuples, for the lane loops: unpacked, never indexed (see the evaluator's note).


@njit(cache=True, inline="always", error_model="numpy")
def _sel(flag, a, b):
    return a if flag else b


@njit(cache=True, inline="always", error_model="numpy")
def _get5(A, row, stride, s):
    L = ROW
    return (
        A[row * L + s],
        A[(row + stride) * L + s],
        A[(row + 2 * stride) * L + s],
        A[(row + 3 * stride) * L + s],
        A[(row + 4 * stride) * L + s],
    )


@njit(cache=True, inline="always", error_model="numpy")
def _put5(A, row, stride, s, v):
    L = ROW
    v0, v1, v2, v3, v4 = v
    A[row * L + s] = v0
    A[(row + stride) * L + s] = v1
    A[(row + 2 * stride) * L + s] = v2
    A[(row + 3 * stride) * L + s] = v3
    A[(row + 4 * stride) * L + s] = v4


@njit(cache=True, inline="always", error_model="numpy")
def _sel5(flag, a, b):
    a0, a1, a2, a3, a4 = a
    b0, b1, b2, b3, b4 = b
    return (_sel(flag, a0, b0), _sel(flag, a1, b1), _sel(flag, a2, b2), _sel(flag, a3, b3), _sel(flag, a4, b4))


@njit(cache=True, inline="always", error_model="numpy")
def _dot5(a, b):
    a0, a1, a2, a3, a4 = a
    b0, b1, b2, b3, b4 = b
    return a0 * b0 + a1 * b1 + a2 * b2 + a3 * b3 + a4 * b4


@njit(cache=True, inline="always", error_model="numpy")
def _max_abs5(a):
    a0, a1, a2, a3, a4 = a
    m = _sel(abs(a0) > abs(a1), abs(a0), abs(a1))
    m = _sel(abs(a2) > m, abs(a2), m)
    m = _sel(abs(a3) > m, abs(a3), m)
    return _sel(abs(a4) > m, abs(a4), m)


@njit(cache=True, inline="always", error_model="numpy")
def _clamp(x, lo, hi):
    x = _sel(x > lo, x, lo)
    return _sel(x < hi, x, hi)


@njit(cache=True, inline="always", error_model="numpy")
def _trial5(x, t, d, lo, hi):
    """P(x + t d): the step projected on the box."""
    x0, x1, x2, x3, x4 = x
    d0, d1, d2, d3, d4 = d
    l0, l1, l2, l3, l4 = lo
    h0, h1, h2, h3, h4 = hi
    return (
        _clamp(x0 + t * d0, l0, h0),
        _clamp(x1 + t * d1, l1, h1),
        _clamp(x2 + t * d2, l2, h2),
        _clamp(x3 + t * d3, l3, h3),
        _clamp(x4 + t * d4, l4, h4),
    )


@njit(cache=True, inline="always", error_model="numpy")
def _projected(x, g, lo, hi):
    """The projected gradient of one joint: zero where the gradient presses it against its bound."""
    return _sel(((x <= lo) & (g > 0.0)) | ((x >= hi) & (g < 0.0)), 0.0, g)


@njit(cache=True, inline="always", error_model="numpy")
def _projected5(x, g, lo, hi):
    x0, x1, x2, x3, x4 = x
    g0, g1, g2, g3, g4 = g
    l0, l1, l2, l3, l4 = lo
    h0, h1, h2, h3, h4 = hi
    return (
        _projected(x0, g0, l0, h0),
        _projected(x1, g1, l1, h1),
        _projected(x2, g2, l2, h2),
        _projected(x3, g3, l3, h3),
        _projected(x4, g4, l4, h4),
    )


@njit(cache=True, inline="always", error_model="numpy")
def _free_set_changed(gp, gp_old):
    """Whether a joint came to, or left, its bound: then conjugacy is lost."""
    a0, a1, a2, a3, a4 = gp
    b0, b1, b2, b3, b4 = gp_old
    return (
        ((a0 == 0.0) != (b0 == 0.0))
        | ((a1 == 0.0) != (b1 == 0.0))
        | ((a2 == 0.0) != (b2 == 0.0))
        | ((a3 == 0.0) != (b3 == 0.0))
        | ((a4 == 0.0) != (b4 == 0.0))
    )


@njit(cache=True, inline="always", error_model="numpy")
def _direction5(gp, z, beta, d_old):
    """-z + beta d_old, zero on the joints held at a bound."""
    g0, g1, g2, g3, g4 = gp
    z0, z1, z2, z3, z4 = z
    d0, d1, d2, d3, d4 = d_old
    return (
        _sel(g0 == 0.0, 0.0, -z0 + beta * d0),
        _sel(g1 == 0.0, 0.0, -z1 + beta * d1),
        _sel(g2 == 0.0, 0.0, -z2 + beta * d2),
        _sel(g3 == 0.0, 0.0, -z3 + beta * d3),
        _sel(g4 == 0.0, 0.0, -z4 + beta * d4),
    )


@njit(cache=True, inline="always", error_model="numpy")
def _outer5(b, v):
    """The 15 entries of b v v^T on and below the diagonal: (00, 11, 22, 33, 44, 10, 20, 30, 40,
    21, 31, 41, 32, 42, 43)."""
    v0, v1, v2, v3, v4 = v
    return (
        b * v0 * v0, b * v1 * v1, b * v2 * v2, b * v3 * v3, b * v4 * v4,
        b * v1 * v0, b * v2 * v0, b * v3 * v0, b * v4 * v0,
        b * v2 * v1, b * v3 * v1, b * v4 * v1, b * v3 * v2, b * v4 * v2, b * v4 * v3,
    )  # fmt: skip


@njit(cache=True, inline="always", error_model="numpy")
def _gauss_newton_step(jac0, jac1, jac2, jac3, b, kc, gp, fallback):
    """H^-1 gp over the free joints (those with gp != 0; zero elsewhere), H the Gauss–Newton
    Hessian ``sum_j Phi''(gamma_j) J_j J_j^T + 2 diag(K)``, by Cholesky written out for 5 x 5.
    Where H is not positive definite to working precision: ``fallback * gp``."""
    g0, g1, g2, g3, g4 = gp
    k0, k1, k2, k3, k4 = kc
    f0, f1, f2, f3, f4 = fallback
    m0 = _sel(g0 != 0.0, 1.0, 0.0)
    m1 = _sel(g1 != 0.0, 1.0, 0.0)
    m2 = _sel(g2 != 0.0, 1.0, 0.0)
    m3 = _sel(g3 != 0.0, 1.0, 0.0)
    m4 = _sel(g4 != 0.0, 1.0, 0.0)
    b0, b1, b2, b3 = b
    a = _outer5(b0, jac0)
    c = _outer5(b1, jac1)
    e = _outer5(b2, jac2)
    q = _outer5(b3, jac3)
    # A held joint's row and column become the identity's, so its component of the step is 0.
    h00 = m0 * (a[0] + c[0] + e[0] + q[0] + 2.0 * k0) + (1.0 - m0)
    h11 = m1 * (a[1] + c[1] + e[1] + q[1] + 2.0 * k1) + (1.0 - m1)
    h22 = m2 * (a[2] + c[2] + e[2] + q[2] + 2.0 * k2) + (1.0 - m2)
    h33 = m3 * (a[3] + c[3] + e[3] + q[3] + 2.0 * k3) + (1.0 - m3)
    h44 = m4 * (a[4] + c[4] + e[4] + q[4] + 2.0 * k4) + (1.0 - m4)
    h10 = m1 * m0 * (a[5] + c[5] + e[5] + q[5])
    h20 = m2 * m0 * (a[6] + c[6] + e[6] + q[6])
    h30 = m3 * m0 * (a[7] + c[7] + e[7] + q[7])
    h40 = m4 * m0 * (a[8] + c[8] + e[8] + q[8])
    h21 = m2 * m1 * (a[9] + c[9] + e[9] + q[9])
    h31 = m3 * m1 * (a[10] + c[10] + e[10] + q[10])
    h41 = m4 * m1 * (a[11] + c[11] + e[11] + q[11])
    h32 = m3 * m2 * (a[12] + c[12] + e[12] + q[12])
    h42 = m4 * m2 * (a[13] + c[13] + e[13] + q[13])
    h43 = m4 * m3 * (a[14] + c[14] + e[14] + q[14])
    tiny = 1e-12 * (h00 + h11 + h22 + h33 + h44)
    # Cholesky H = L L^T; each pivot is checked, and replaced by 1 where it fails.
    p0 = h00
    i0 = 1.0 / math.sqrt(_sel(p0 > tiny, p0, 1.0))
    l10 = h10 * i0
    l20 = h20 * i0
    l30 = h30 * i0
    l40 = h40 * i0
    p1 = h11 - l10 * l10
    i1 = 1.0 / math.sqrt(_sel(p1 > tiny, p1, 1.0))
    l21 = (h21 - l20 * l10) * i1
    l31 = (h31 - l30 * l10) * i1
    l41 = (h41 - l40 * l10) * i1
    p2 = h22 - l20 * l20 - l21 * l21
    i2 = 1.0 / math.sqrt(_sel(p2 > tiny, p2, 1.0))
    l32 = (h32 - l30 * l20 - l31 * l21) * i2
    l42 = (h42 - l40 * l20 - l41 * l21) * i2
    p3 = h33 - l30 * l30 - l31 * l31 - l32 * l32
    i3 = 1.0 / math.sqrt(_sel(p3 > tiny, p3, 1.0))
    l43 = (h43 - l40 * l30 - l41 * l31 - l42 * l32) * i3
    p4 = h44 - l40 * l40 - l41 * l41 - l42 * l42 - l43 * l43
    i4 = 1.0 / math.sqrt(_sel(p4 > tiny, p4, 1.0))
    positive = (p0 > tiny) & (p1 > tiny) & (p2 > tiny) & (p3 > tiny) & (p4 > tiny)
    y0 = g0 * i0
    y1 = (g1 - l10 * y0) * i1
    y2 = (g2 - l20 * y0 - l21 * y1) * i2
    y3 = (g3 - l30 * y0 - l31 * y1 - l32 * y2) * i3
    y4 = (g4 - l40 * y0 - l41 * y1 - l42 * y2 - l43 * y3) * i4
    z4 = y4 * i4
    z3 = (y3 - l43 * z4) * i3
    z2 = (y2 - l32 * z3 - l42 * z4) * i2
    z1 = (y1 - l21 * z2 - l31 * z3 - l41 * z4) * i1
    z0 = (y0 - l10 * z1 - l20 * z2 - l30 * z3 - l40 * z4) * i0
    return (
        _sel(positive, z0 * m0, f0 * g0),
        _sel(positive, z1 * m1, f1 * g1),
        _sel(positive, z2 * m2, f2 * g2),
        _sel(positive, z3 * m3, f3 * g3),
        _sel(positive, z4 * m4, f4 * g4),
    )


@njit(cache=True, error_model="numpy")
def _advance_lanes(c, n, ST):
    """One CG step of every lane s < n after its trial was evaluated: accept the trial (the
    start point, or an Armijo step) or backtrack, then plan the next search direction and
    trial. Sets ``S_DONE`` on a lane that has converged or hit the iteration cap.

    It reads and writes ``ST`` alone (the evaluator's results copied in): with a second array
    LLVM checks at run time that the two do not overlap, and gives up on vectorizing.
    """
    E = S_EVALUATED - R_B2  # the evaluator's row r is ST's row E + r
    max_iter = c[C_MAXIT]
    gtol = c[C_GTOL]
    pre_fixed = (c[C_PRE], c[C_PRE + 1], c[C_PRE + 2], c[C_PRE + 3], c[C_PRE + 4])
    k0, k1, k2, k3, k4 = c[C_KCLEAR], c[C_KCLEAR + 1], c[C_KCLEAR + 2], c[C_KCLEAR + 3], c[C_KCLEAR + 4]
    L = ROW
    for s in range(n):
        start = ST[S_START * L + s] > 0.0
        f_old = ST[S_F * L + s]
        f_trial = ST[(E + R_PHI) * L + s]
        x_old = _get5(ST, S_X, 1, s)
        g_old = _get5(ST, S_G, 1, s)
        x_trial = _get5(ST, S_TRIAL, 1, s)
        xt0, xt1, xt2, xt3, xt4 = x_trial
        xo0, xo1, xo2, xo3, xo4 = x_old
        pred = _dot5(g_old, (xt0 - xo0, xt1 - xo1, xt2 - xo2, xt3 - xo3, xt4 - xo4))
        accept = start | ((f_trial <= f_old + _ARMIJO * pred) & (pred < 0.0))
        x = _sel5(accept, x_trial, x_old)
        g = _sel5(accept, _get5(ST, E + R_GRAD, 1, s), g_old)
        # The Jacobian by stability angle j: (dgamma_j/dtheta_0, ..., dgamma_j/dtheta_4).
        jac0 = _sel5(accept, _get5(ST, E + R_JAC, 4, s), _get5(ST, S_JAC, 4, s))
        jac1 = _sel5(accept, _get5(ST, E + R_JAC + 1, 4, s), _get5(ST, S_JAC + 1, 4, s))
        jac2 = _sel5(accept, _get5(ST, E + R_JAC + 2, 4, s), _get5(ST, S_JAC + 2, 4, s))
        jac3 = _sel5(accept, _get5(ST, E + R_JAC + 3, 4, s), _get5(ST, S_JAC + 3, 4, s))
        b0 = _sel(accept, ST[(E + R_B2) * L + s], ST[S_B2 * L + s])
        b1 = _sel(accept, ST[(E + R_B2 + 1) * L + s], ST[(S_B2 + 1) * L + s])
        b2 = _sel(accept, ST[(E + R_B2 + 2) * L + s], ST[(S_B2 + 2) * L + s])
        b3 = _sel(accept, ST[(E + R_B2 + 3) * L + s], ST[(S_B2 + 3) * L + s])
        f = _sel(accept, f_trial, f_old)
        stepped = accept & (not start)
        iterations = ST[S_ITERATIONS * L + s] + _sel(stepped, 1.0, 0.0)
        stalled = stepped & ((f_old - f <= 1e-13 * (1.0 + abs(f))) | (iterations >= max_iter))
        backtracks = _sel(accept, 0.0, ST[S_BACKTRACKS * L + s] + 1.0)
        exhausted = backtracks > _MAX_BACKTRACKS
        steep = ST[S_STEEP * L + s] > 0.0
        # A failed steepest descent means a minimum to rounding; a failed conjugate direction
        # is retried as steepest descent.
        given_up = exhausted & steep
        restart = start | exhausted

        # The next direction, from the (new) current point, preconditioned by the Gauss–Newton
        # Hessian: z = H^-1 gp, d = -z + beta d_old (Nocedal and Wright, Algorithm 5.3). Its
        # first direction is a Gauss–Newton step, and the conjugacy carries what the
        # Gauss–Newton model leaves out of Phi's curvature.
        lo = _get5(ST, S_LO, 1, s)
        hi = _get5(ST, S_HI, 1, s)
        gp = _projected5(x, g, lo, hi)
        gp_old = _get5(ST, S_GP, 1, s)
        g0, g1, g2, g3, g4 = gp
        o0, o1, o2, o3, o4 = gp_old
        z = _gauss_newton_step(jac0, jac1, jac2, jac3, (b0, b1, b2, b3), (k0, k1, k2, k3, k4), gp, pre_fixed)
        gp_sq = _dot5(z, gp)
        num = _dot5(z, (g0 - o0, g1 - o1, g2 - o2, g3 - o3, g4 - o4))
        gp_sq_old = ST[S_GP_SQ * L + s]
        conjugate = (not (restart | _free_set_changed(gp, gp_old))) & (gp_sq_old > 0.0)
        beta = _sel(conjugate, num / _sel(gp_sq_old > 0.0, gp_sq_old, 1.0), 0.0)
        beta = _sel(beta > 0.0, beta, 0.0)  # Polak–Ribière+
        d_old = _get5(ST, S_D, 1, s)
        d_conj = _direction5(gp, z, beta, d_old)
        slope_conj = _dot5(d_conj, gp)
        d_steep = _direction5(gp, z, 0.0, d_old)
        descent = slope_conj < 0.0  # else the preconditioned steepest descent instead
        d_new = _sel5(descent, d_conj, d_steep)
        slope = _sel(descent, slope_conj, _dot5(d_steep, gp))
        beta = _sel(descent, beta, 0.0)
        d_max = _max_abs5(d_new)
        # First trial: the minimum along d of the Gauss–Newton model of Phi, whose curvature is
        # sum_j Phi''(gamma_j) (J d)_j^2 + 2 sum_i K_i d_i^2; the line search rarely moves it.
        e0, e1, e2, e3, e4 = d_new
        j0 = _dot5(jac0, d_new)
        j1 = _dot5(jac1, d_new)
        j2 = _dot5(jac2, d_new)
        j3 = _dot5(jac3, d_new)
        curvature = (
            b0 * j0 * j0
            + b1 * j1 * j1
            + b2 * j2 * j2
            + b3 * j3 * j3
            + 2.0 * (k0 * e0 * e0 + k1 * e1 * e1 + k2 * e2 * e2 + k3 * e3 * e3 + k4 * e4 * e4)
        )
        t_new = _sel(
            curvature > 0.0,
            -slope / _sel(curvature > 0.0, curvature, 1.0),
            _FIRST_STEP / _sel(d_max > 0.0, d_max, 1.0),
        )
        plan = (accept & (not stalled)) | (exhausted & (not steep))
        none_left = (_max_abs5(gp) < gtol) | (d_max == 0.0)
        done = stalled | given_up | (plan & none_left)
        plan = plan & (not none_left)

        # Backtrack: the minimum of the quadratic through f, the slope and the failed trial.
        t_old = ST[S_T * L + s]
        slope_old = ST[S_SLOPE * L + s]
        excess = f_trial - f_old - slope_old * t_old
        t_quad = _sel(excess > 0.0, -slope_old * t_old * t_old / (2.0 * _sel(excess > 0.0, excess, 1.0)), 0.5 * t_old)
        t_back = _clamp(t_quad, 0.1 * t_old, 0.5 * t_old)

        t = _sel(plan, t_new, t_back)
        d = _sel5(plan, d_new, d_old)
        _put5(ST, S_X, 1, s, x)
        _put5(ST, S_G, 1, s, g)
        _put5(ST, S_JAC, 4, s, jac0)
        _put5(ST, S_JAC + 1, 4, s, jac1)
        _put5(ST, S_JAC + 2, 4, s, jac2)
        _put5(ST, S_JAC + 3, 4, s, jac3)
        ST[S_B2 * L + s] = b0
        ST[(S_B2 + 1) * L + s] = b1
        ST[(S_B2 + 2) * L + s] = b2
        ST[(S_B2 + 3) * L + s] = b3
        ST[S_F * L + s] = f
        ST[S_ITERATIONS * L + s] = iterations
        _put5(ST, S_D, 1, s, d)
        _put5(ST, S_GP, 1, s, _sel5(plan, gp, gp_old))
        _put5(ST, S_TRIAL, 1, s, _trial5(x, t, d, lo, hi))
        ST[S_GP_SQ * L + s] = _sel(plan, gp_sq, gp_sq_old)
        ST[S_SLOPE * L + s] = _sel(plan, slope, slope_old)
        ST[S_STEEP * L + s] = _sel(plan, _sel(beta == 0.0, 1.0, 0.0), ST[S_STEEP * L + s])
        ST[S_T * L + s] = t
        ST[S_BACKTRACKS * L + s] = _sel(plan, 0.0, backtracks)
        ST[S_START * L + s] = 0.0
        ST[S_DONE * L + s] = _sel(done, 1.0, 0.0)


@njit(cache=True)
def joint_box(c, a, joint):
    """``(lo, hi)`` of joint a in one call, rad: its limits intersected with its largest step
    from ``joint``; a joint the optimizer does not move is held where it is."""
    if c[C_ACTIVE + a] > 0.0:
        return max(c[C_JLO + a], joint - c[C_STEP + a]), min(c[C_JHI + a], joint + c[C_STEP + a])
    return joint, joint


@njit(cache=True, error_model="numpy")
def _start_lane(p, c, s, k, joints, roll, pitch, delta, lam, force, moment, m, ws, M, ST, pose_of_lane):
    """Give lane s pose k: its local model, its box, and its start as the first trial."""
    local_model(p, joints[k], roll[k], pitch[k], delta[k], lam[k], force, moment, m, ws)
    for r in range(M_SIZE):
        M[r * ROW + s] = m[r]
    # The rows that the first round computes with before it writes them. Zeros, not whatever
    # the memory held: arithmetic on a stale bit pattern that reads as a subnormal number takes
    # the CPU's slow path: a batch after single calls ran about 20 % slower.
    for r in (S_F, S_GP_SQ, S_T, S_SLOPE, S_STEEP, S_BACKTRACKS, S_ITERATIONS, S_DONE):
        ST[r * ROW + s] = 0.0
    for a in range(5):
        ST[(S_X + a) * ROW + s] = 0.0
        ST[(S_G + a) * ROW + s] = 0.0
        ST[(S_D + a) * ROW + s] = 0.0
        ST[(S_GP + a) * ROW + s] = 0.0
    for a in range(5):
        lo, hi = joint_box(c, a, joints[k, a])
        ST[(S_LO + a) * ROW + s] = lo
        ST[(S_HI + a) * ROW + s] = hi
        ST[(S_TRIAL + a) * ROW + s] = min(max(joints[k, a], lo), hi)
    ST[S_START * ROW + s] = 1.0
    pose_of_lane[s] = k


@njit(cache=True)
def lane_workspace():
    """The arrays of :func:`optimize_batch_kernel`: the lanes' models, the evaluator's scratch,
    the CG state (each lane's rows are zeroed when it takes a pose), the pose in each lane,
    and the local model's scratch."""
    return (
        np.empty(M_SIZE * ROW),
        np.empty(R_SIZE * ROW),
        np.empty(S_SIZE * ROW),
        np.zeros(LANES, dtype=np.int64),
        np.empty(M_SIZE),
        model_workspace(),
    )


@njit(cache=True, error_model="numpy")
def optimize_batch_kernel(p, c, joints, roll, pitch, delta, lam, force, moment, out, phis, iterations, lanes):
    """Optimize N measured poses: ``joints`` (N, 5), ``roll``/``pitch``/``delta`` (N,), ``lam`` (N, 4).

    Writes the optimal joints into ``out`` (N, 5), Phi into ``phis`` (N,) and each pose's CG
    iterations into ``iterations`` (N,; ``C_MAXIT`` where the cap stopped it). ``lanes`` is
    :func:`lane_workspace`, reused from call to call.
    """
    n = joints.shape[0]
    M, SC, ST, pose_of_lane, m, ws = lanes
    active = 0
    next_pose = 0
    while active < LANES and next_pose < n:
        _start_lane(p, c, active, next_pose, joints, roll, pitch, delta, lam, force, moment, m, ws, M, ST, pose_of_lane)
        active += 1
        next_pose += 1
    while active > 0:
        evaluate_lanes(p, c, M, ST, active, SC)  # the trial joints are ST's first rows
        # The results into ST, so that ``_advance_lanes`` touches one array (see there).
        for r in range(R_SIZE - R_B2):
            for s in range(active):
                ST[(S_EVALUATED + r) * ROW + s] = SC[(R_B2 + r) * ROW + s]
        _advance_lanes(c, active, ST)
        # Retire the converged lanes: the next pose takes the lane, or, once none waits, the
        # last busy lane moves into it.
        s = 0
        while s < active:
            if ST[S_DONE * ROW + s] == 0.0:
                s += 1
                continue
            k = pose_of_lane[s]
            for a in range(5):
                out[k, a] = ST[(S_X + a) * ROW + s]
            phis[k] = ST[S_F * ROW + s]
            iterations[k] = int(ST[S_ITERATIONS * ROW + s])
            if next_pose < n:
                _start_lane(
                    p, c, s, next_pose, joints, roll, pitch, delta, lam, force, moment, m, ws, M, ST, pose_of_lane
                )
                next_pose += 1
                s += 1
                continue
            active -= 1
            last = active
            if s < last:
                for r in range(M_SIZE):
                    M[r * ROW + s] = M[r * ROW + last]
                for r in range(S_SIZE):
                    ST[r * ROW + s] = ST[r * ROW + last]
                pose_of_lane[s] = pose_of_lane[last]


@njit(cache=True)
def _all_finite(joints, roll, pitch, delta, lam, force, moment):
    """Whether every input of a batch is finite (one compiled pass; a single call's budget is µs)."""
    for values in (joints.ravel(), roll, pitch, delta, lam.ravel(), force, moment):
        for v in values:
            if not np.isfinite(v):
                return False
    return True


class PoseOptimizer:
    """The constrained optimizer of §2.5 for one rover, built once and called per pose.

    :param params: the rover.
    :param mode: ``"shoulders"``, ``"arm"`` or ``"both"``: which joints move.
    :param max_step: largest change of each joint per call, shape (5,), rad (the local-
        optimization constraint of §2.2); default unbounded.
    :param max_iter: CG iteration cap. :param gtol: projected-gradient tolerance.
    :param normalization: what each stability angle is divided by (:func:`normalizing_angles`):
        ``"nominal"`` (default), the level nominal pose's angles; ``"appendix_b"``, Appendix B's
        hard-coded constants, to run eq 12 as printed.
    """

    def __init__(
        self,
        params: RoverParams,
        mode: str = "both",
        max_step: np.ndarray | None = None,
        max_iter: int = 60,
        gtol: float = 1e-7,
        normalization: str = "nominal",
    ) -> None:
        if mode not in MODES:
            raise ValueError(f"unknown reconfiguration mode {mode!r}; choose from {sorted(MODES)}")
        self.params = params
        self.mode = mode
        self.active = np.array(MODES[mode], dtype=np.int64)
        self.max_step = np.full(5, 2 * np.pi) if max_step is None else np.asarray(max_step, dtype=np.float64)
        if self.max_step.shape != (5,) or np.any(self.max_step < 0):
            raise ValueError(f"max_step must be 5 non-negative angles, got {max_step!r}")
        self.max_iter = int(max_iter)
        self.gtol = float(gtol)
        self._p = params.as_array()
        c = np.empty(C_SIZE)
        self.normalization = normalization
        c[C_GNOM : C_GNOM + 4] = normalizing_angles(params, normalization)
        c[C_KSTAB : C_KSTAB + 4] = params.stability_weights
        c[C_KCLEAR : C_KCLEAR + 5] = params.clearance_weights
        c[C_TNOM : C_TNOM + 5] = params.joint_nominal
        c[C_STEP : C_STEP + 5] = self.max_step
        c[C_JLO : C_JLO + 5] = params.joint_lower
        c[C_JHI : C_JHI + 5] = params.joint_upper
        c[C_PRE : C_PRE + 5] = PRECONDITIONER
        c[C_ACTIVE : C_ACTIVE + 5] = 0.0
        c[C_ACTIVE + self.active] = 1.0
        c[C_MAXIT] = self.max_iter
        c[C_GTOL] = self.gtol
        self._c = c  # the settings above, fixed at construction
        self._lanes = lane_workspace()  # reused by every call: one optimizer, one caller at a time
        self._no_moment = np.zeros(3)

    def local_model(
        self,
        joints: np.ndarray,
        roll: float,
        pitch: float,
        delta: float,
        contact_angles: np.ndarray,
        force: np.ndarray,
        moment: np.ndarray | None = None,
    ) -> np.ndarray:
        """The local model of one measured pose (an opaque vector for :meth:`index`)."""
        m = np.empty(M_SIZE)
        local_model(
            self._p,
            np.asarray(joints, dtype=np.float64),
            float(roll),
            float(pitch),
            float(delta),
            np.asarray(contact_angles, dtype=np.float64),
            np.asarray(force, dtype=np.float64),
            self._moment(moment),
            m,
            model_workspace(),
        )
        return m

    def _moment(self, moment: np.ndarray | None) -> np.ndarray:
        return self._no_moment if moment is None else np.asarray(moment, dtype=np.float64)

    def _evaluate(self, model: np.ndarray, joints: np.ndarray) -> tuple[float, np.ndarray]:
        # Lane 0 of the flat lane arrays (see ``ROW``).
        lanes_model = np.zeros((M_SIZE, ROW))
        lanes_model[:, 0] = model
        lanes_joints = np.zeros((5, ROW))
        lanes_joints[:, 0] = joints
        scratch = np.empty((R_SIZE, ROW))
        evaluate_lanes(self._p, self._c, lanes_model.ravel(), lanes_joints.ravel(), 1, scratch.ravel())
        return float(scratch[R_PHI, 0]), scratch[R_GRAD : R_GRAD + 5, 0].copy()

    def index(self, model: np.ndarray, joints: np.ndarray) -> float:
        """Phi at ``joints`` under a :meth:`local_model` (a plain function, for checking the optimizer)."""
        return self._evaluate(model, joints)[0]

    def gradient(self, model: np.ndarray, joints: np.ndarray) -> np.ndarray:
        """dPhi/dtheta over this optimizer's joints (zeros elsewhere), shape (5,), per rad."""
        return self._evaluate(model, joints)[1]

    def bounds(self, joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The box of one call: joint limits intersected with ``max_step`` of the current joints."""
        box = [joint_box(self._c, a, float(joint)) for a, joint in enumerate(joints)]
        return np.array([lo for lo, _hi in box]), np.array([hi for _lo, hi in box])

    def optimize(
        self,
        joints: np.ndarray,
        roll: float,
        pitch: float,
        delta: float,
        contact_angles: np.ndarray,
        force: np.ndarray,
        moment: np.ndarray | None = None,
    ) -> tuple[np.ndarray, float]:
        """Optimal joints (5,) and their Phi for one measured pose (angles in rad, force in N)."""
        out, phis, _iterations = self._run(
            np.ascontiguousarray(joints, dtype=np.float64)[None],
            np.array([roll], dtype=np.float64),
            np.array([pitch], dtype=np.float64),
            np.array([delta], dtype=np.float64),
            np.ascontiguousarray(contact_angles, dtype=np.float64)[None],
            force,
            moment,
        )
        return out[0], float(phis[0])

    def optimize_batch(
        self,
        joints: np.ndarray,
        roll: np.ndarray,
        pitch: np.ndarray,
        delta: np.ndarray,
        contact_angles: np.ndarray,
        force: np.ndarray,
        moment: np.ndarray | None = None,
        *,
        return_iterations: bool = False,
    ) -> tuple[np.ndarray, np.ndarray] | tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`optimize` over N poses: ``joints`` (N, 5), ``roll``, ``pitch``, ``delta`` (N,),
        ``contact_angles`` (N, 4); returns joints (N, 5) and Phi (N,), and with
        ``return_iterations`` each pose's CG iterations (N,) as well."""
        out, phis, iterations = self._run(
            np.ascontiguousarray(joints, dtype=np.float64),
            np.ascontiguousarray(roll, dtype=np.float64),
            np.ascontiguousarray(pitch, dtype=np.float64),
            np.ascontiguousarray(delta, dtype=np.float64),
            np.ascontiguousarray(contact_angles, dtype=np.float64),
            force,
            moment,
        )
        return (out, phis, iterations) if return_iterations else (out, phis)

    def _run(self, joints, roll, pitch, delta, contact_angles, force, moment):
        # The compiled kernel indexes without bounds checks: shapes are checked here, once.
        force = np.ascontiguousarray(force, dtype=np.float64)
        moment = np.ascontiguousarray(self._moment(moment))
        n = joints.shape[0] if joints.ndim == 2 else -1
        arrays = (joints, roll, pitch, delta, contact_angles, force, moment)
        shapes = ((n, 5), (n,), (n,), (n,), (n, 4), (3,), (3,))
        if n < 0 or any(a.shape != shape for a, shape in zip(arrays, shapes)) or not _all_finite(*arrays):
            names = ("joints", "roll", "pitch", "delta", "contact_angles", "force", "moment")
            for name, value, shape in zip(names, arrays, shapes):
                if n < 0 or value.shape != shape:
                    raise ValueError(f"{name} must have shape {shape if n >= 0 else '(N, 5)'}, got {value.shape}")
                if not np.all(np.isfinite(value)):
                    raise ValueError(f"{name} must be finite, got {value[~np.isfinite(value)][:3]}")
        out = np.empty((n, 5))
        phis = np.empty(n)
        iterations = np.empty(n, dtype=np.int64)
        optimize_batch_kernel(
            self._p,
            self._c,
            joints,
            roll,
            pitch,
            delta,
            contact_angles,
            force,
            moment,
            out,
            phis,
            iterations,
            self._lanes,
        )
        return out, phis, iterations


__all__ = ["LANES", "MODES", "PoseOptimizer"]
