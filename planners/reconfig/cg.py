"""The projected Polak–Ribière conjugate-gradient step of every lane at once.

A round evaluates every lane's trial point (``evaluator.evaluate_lanes``), then
:func:`advance_lanes` lets each lane accept or backtrack and plan its next trial, in
straight-line code that is vectorized like the evaluator. The directions are preconditioned by
the Gauss–Newton Hessian of Phi, ``sum_j Phi''(gamma_j) J_j J_j^T + 2 diag(K)`` (Nocedal and
Wright, Algorithm 5.3, with the preconditioner refreshed at each point), and each trial step
starts at the minimum of that model along the direction, with Armijo backtracking behind it.
The lanes' state is laid out by ``layout.STATE_FIELDS``.
"""

from __future__ import annotations

import math

from numba import njit

from rough_terrain_gym.planners.reconfig.layout import (
    C_GTOL,
    C_KCLEAR,
    C_MAXIT,
    C_PRE,
    R_B2,
    R_GRAD,
    R_JAC,
    R_PHI,
    ROW,
    S_B2,
    S_BACKTRACKS,
    S_D,
    S_DONE,
    S_EVALUATED,
    S_F,
    S_G,
    S_GP,
    S_GP_SQ,
    S_HI,
    S_ITERATIONS,
    S_JAC,
    S_LO,
    S_SLOPE,
    S_START,
    S_STEEP,
    S_T,
    S_TRIAL,
    S_X,
)

_ARMIJO = 1e-4
_MAX_BACKTRACKS = 40
_FIRST_STEP = 0.05  # rad: the largest joint's first move where the model sees no curvature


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
def advance_lanes(c, n, ST):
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
