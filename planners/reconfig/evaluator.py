"""The evaluator: Phi, its gradient and the stability angles' Jacobian, for every lane at once.

One pass over the lanes computes Phi and leaves its pieces in the scratch (``layout.SCRATCH_FIELDS``);
then one pass per active joint differentiates the stability angles along that joint's
tangent. Every pass is straight-line code over the lanes, which LLVM vectorizes: the
trigonometry is ``lane_math``'s, tuples are only ever unpacked or sliced by constants (an
index computed at run time becomes a switch), and nothing inside a lane loop allocates.

The geometry's derivatives are analytic; only the stability angles are differenced, along the
geometry's tangents (Appendix B's ``dfunc`` differences the whole model instead).
"""

from __future__ import annotations

import math

from numba import literally, njit

from rough_terrain_gym.envs.srr.index import barrier_derivatives
from rough_terrain_gym.envs.srr.rover import (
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
    arm_constants,
    arm_link_elevations,
    arm_moment_partials,
    leg_constants,
    leg_partials,
    tilt_partials,
)
from rough_terrain_gym.envs.srr.stability import axis_sin_cos
from rough_terrain_gym.planners.lane_math import atan2, sincos
from rough_terrain_gym.planners.reconfig.layout import (
    C_ACTIVE,
    C_GNOM,
    C_KCLEAR,
    C_KSTAB,
    C_TNOM,
    M_FORCE,
    M_MOMENT,
    M_N,
    M_S,
    M_THETA0,
    M_U0,
    R_ATAN_COS,
    R_ATAN_SIN,
    R_B2,
    R_BCOM,
    R_COM,
    R_DCOM,
    R_DPHI,
    R_GRAD,
    R_JAC,
    R_PHI,
    R_TRIG,
    R_WHEEL,
    ROW,
    W_CONTACT,
    W_DDELTA,
    W_DPSI,
    W_INV_VLEN,
    W_NY,
    W_SIZE,
    W_X,
    W_Z,
)

_FD_STAB = 1e-7  # step along the analytic geometry tangents for the stability angles' derivative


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
