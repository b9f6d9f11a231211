"""The thesis's stability-based pose optimizer for the SRR (§2.5, eq 11/12, Appendix B).

The performance index is

    Phi(theta) = sum_j K_j / g(gamma_j / gamma'_j) + sum_i K_{n+i} (theta_i - theta'_i)^2

with gamma_j the force–angle stability angle of tipover axis j, gamma'_j its value in the
nominal pose on level ground (Appendix B divides by these ``theta_k_nom`` so that the weights
compare like with like), and theta' the nominal joints (:mod:`envs.srr.index`).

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
compiled with numba. Appendix B's ``dfunc`` differentiates by finite differences of the whole
model; here the geometry's derivatives are analytic and only the stability angles are
differenced, along the geometry's tangents, which is what makes a call take microseconds.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from envs.srr.index import nominal_stability_angles, stability_terms
from envs.srr.rover import MODES, P_R, RoverParams, attitude_partials, body_geometry_partials
from envs.srr.stability import stability_angles_kernel

_FD_STAB = 1e-7  # step along the analytic geometry tangents for the stability angles' derivative
_ARMIJO = 1e-4
_NO_CAP = 1e300

PRECONDITIONER = np.array([1.0, 1.0, 8.0, 8.0, 8.0])
"""Diagonal of the CG preconditioner: the arm joints' clearance weight is a tenth of the
shoulders' and their curvature correspondingly smaller, so their steps are scaled up."""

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
C_MAXIT = 38  # CG iteration cap
C_GTOL = 39  # projected-gradient tolerance
C_SIZE = 40


@njit(cache=True)
def workspace():
    """Scratch arrays for :func:`evaluate`, allocated once per optimization."""
    return (
        np.empty((4, 3)),
        np.empty((4, 2)),
        np.empty((4, 2)),
        np.empty(3),
        np.empty((3, 6)),
        np.empty((3, 3)),
        np.empty((3, 3)),
        np.empty((3, 3)),
        np.empty((4, 3)),
        np.empty(3),
        np.empty((4, 3)),
        np.empty(3),
        np.empty(4),
    )


@njit(cache=True)
def _dot_rot(rot, x, y, z, a):
    return rot[a, 0] * x + rot[a, 1] * y + rot[a, 2] * z


@njit(cache=True)
def local_model(p, joints, roll, pitch, delta, lam, force, moment, m, ws):
    """Build the local model ``m`` (``M_SIZE``,) of one measured pose.

    Wheel i must keep touching the plane through its contact with normal n_i. Its rim is a disk
    in the body's xz plane, whose centre stands ``r |v|`` off that plane, v = n - (n.e_y) e_y
    (e_y the body's y axis), so the residual is ``(W_i - W_i0).n_i - r (|v| - |v_0|)``;
    S = -(dres/du)^-1 dres/dtheta from the analytic partials. The arm does not move the
    wheels, so its columns of S are zero.
    """
    bc, dpsi, ddel, com, dcom, rot, drr, drp, _c, _m, _tc, _tm, _g = ws
    r_w = p[P_R]
    body_geometry_partials(p, joints, delta, bc, dpsi, ddel, com, dcom)
    attitude_partials(roll, pitch, 0.0, rot, drr, drp)
    m[M_THETA0 : M_THETA0 + 5] = joints
    m[M_U0] = 0.0
    m[M_U0 + 1] = roll
    m[M_U0 + 2] = pitch
    m[M_U0 + 3] = delta
    ju = np.empty((4, 4))
    jt = np.zeros((4, 5))
    for i in range(4):
        # Contact direction in the body's wheel plane is (sin lam, 0, -cos lam); the normal is its opposite.
        bx = -np.sin(lam[i])
        bz = np.cos(lam[i])
        n = _c[i]  # scratch row for this wheel's normal
        for a in range(3):
            n[a] = rot[a, 0] * bx + rot[a, 2] * bz
            m[M_N + 3 * i + a] = n[a]
        x, y, z = bc[i, 0], bc[i, 1], bc[i, 2]
        # The wheel is a disk in the body's xz plane: its centre stands r*|v| off the plane,
        # v the normal's part in the wheel plane, so turning the body about x lowers it.
        ny = n[0] * rot[0, 1] + n[1] * rot[1, 1] + n[2] * rot[2, 1]
        v_len = np.sqrt(max(1.0 - ny * ny, 1e-12))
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
    s = -np.linalg.solve(ju, jt)
    for i in range(4):
        for k in range(5):
            m[M_S + 5 * i + k] = s[i, k]
    m[M_FORCE : M_FORCE + 3] = force
    m[M_MOMENT : M_MOMENT + 3] = moment


@njit(cache=True)
def evaluate(p, c, m, joints, want_grad, active, grad, ws):
    """Phi at ``joints``; with ``want_grad`` also its gradient over ``active`` into ``grad``.

    The pose follows the joints to first order, ``u = u0 + S (theta - theta0)``. The geometry's
    derivatives are analytic; the stability angles are differentiated along those tangents by
    a forward difference, which costs four ``atan2`` per joint instead of a whole model.
    """
    bc, dpsi, ddel, bcom, dcom, rot, drr, drp, contacts, com, tc, tm, gamma = ws
    z = m[M_U0]
    roll = m[M_U0 + 1]
    pitch = m[M_U0 + 2]
    delta = m[M_U0 + 3]
    for k in range(5):
        dk = joints[k] - m[M_THETA0 + k]
        z += m[M_S + k] * dk
        roll += m[M_S + 5 + k] * dk
        pitch += m[M_S + 10 + k] * dk
        delta += m[M_S + 15 + k] * dk
    body_geometry_partials(p, joints, delta, bc, dpsi, ddel, bcom, dcom)
    attitude_partials(roll, pitch, 0.0, rot, drr, drp)
    r_w = p[P_R]
    for i in range(4):
        # Lowest rim point on the local plane: along v = n - (n.e_y) e_y, normalized.
        ny = m[M_N + 3 * i] * rot[0, 1] + m[M_N + 3 * i + 1] * rot[1, 1] + m[M_N + 3 * i + 2] * rot[2, 1]
        v_len = np.sqrt(max(1.0 - ny * ny, 1e-12))
        for a in range(3):
            contacts[i, a] = (
                _dot_rot(rot, bc[i, 0], bc[i, 1], bc[i, 2], a) - r_w * (m[M_N + 3 * i + a] - ny * rot[a, 1]) / v_len
            )
        contacts[i, 2] += z
    for a in range(3):
        com[a] = _dot_rot(rot, bcom[0], bcom[1], bcom[2], a)
    com[2] += z
    force = m[M_FORCE : M_FORCE + 3]
    moment = m[M_MOMENT : M_MOMENT + 3]
    stability_angles_kernel(contacts, com, force, moment, gamma)
    gnom = c[C_GNOM : C_GNOM + 4]
    kstab = c[C_KSTAB : C_KSTAB + 4]
    phi_stab = stability_terms(gamma, gnom, kstab, _NO_CAP)
    phi = phi_stab
    for i in range(5):
        d = joints[i] - c[C_TNOM + i]
        phi += c[C_KCLEAR + i] * d * d
    if not want_grad:
        return phi
    for k in active:
        dz = m[M_S + k]
        dr = m[M_S + 5 + k]
        dp = m[M_S + 10 + k]
        dd = m[M_S + 15 + k]
        # Tangents of the contacts and the CoM: joint k directly, and through the pose it moves.
        for i in range(4):
            own = (k == 0 and (i == 0 or i == 3)) or (k == 1 and (i == 1 or i == 2))
            tx = ddel[i, 0] * dd + (dpsi[i, 0] if own else 0.0)
            tz = ddel[i, 1] * dd + (dpsi[i, 1] if own else 0.0)
            x, y, z = bc[i, 0], bc[i, 1], bc[i, 2]
            # The rim direction turns with the body's y axis: d(v/|v|) = (dv - w (w.dv)) / |v|.
            ny = 0.0
            dny = 0.0
            for a in range(3):
                ny += m[M_N + 3 * i + a] * rot[a, 1]
                dny += m[M_N + 3 * i + a] * (dr * drr[a, 1] + dp * drp[a, 1])
            v_len = np.sqrt(max(1.0 - ny * ny, 1e-12))
            w_dv = 0.0
            for a in range(3):
                dv = -dny * rot[a, 1] - ny * (dr * drr[a, 1] + dp * drp[a, 1])
                w_dv += (m[M_N + 3 * i + a] - ny * rot[a, 1]) / v_len * dv
            for a in range(3):
                w = (m[M_N + 3 * i + a] - ny * rot[a, 1]) / v_len
                dv = -dny * rot[a, 1] - ny * (dr * drr[a, 1] + dp * drp[a, 1])
                tc[i, a] = contacts[i, a] + _FD_STAB * (
                    _dot_rot(rot, tx, 0.0, tz, a)
                    + dr * _dot_rot(drr, x, y, z, a)
                    + dp * _dot_rot(drp, x, y, z, a)
                    - r_w * (dv - w * w_dv) / v_len
                )
            tc[i, 2] += _FD_STAB * dz
        jk = k if k < 2 else k + 1  # dcom's columns: (psi_l, psi_r, delta, yaw, e_u, elbow)
        tmx = dcom[0, jk] + dcom[0, 2] * dd
        tmy = dcom[1, jk] + dcom[1, 2] * dd
        tmz = dcom[2, jk] + dcom[2, 2] * dd
        for a in range(3):
            tm[a] = com[a] + _FD_STAB * (
                _dot_rot(rot, tmx, tmy, tmz, a)
                + dr * _dot_rot(drr, bcom[0], bcom[1], bcom[2], a)
                + dp * _dot_rot(drp, bcom[0], bcom[1], bcom[2], a)
            )
        tm[2] += _FD_STAB * dz
        stability_angles_kernel(tc, tm, force, moment, gamma)
        grad[k] = (stability_terms(gamma, gnom, kstab, _NO_CAP) - phi_stab) / _FD_STAB + 2.0 * c[C_KCLEAR + k] * (
            joints[k] - c[C_TNOM + k]
        )
    return phi


@njit(cache=True)
def index_value(p, c, m, joints):
    """Phi of eq 11/12 at ``joints`` under the local model ``m``."""
    return evaluate(p, c, m, joints, False, np.zeros(0, dtype=np.int64), np.empty(5), workspace())


@njit(cache=True)
def index_gradient(p, c, m, joints, active):
    """The gradient of Phi over ``active`` (the others are zero), shape (5,), per rad."""
    grad = np.zeros(5)
    evaluate(p, c, m, joints, True, active, grad, workspace())
    return grad


@njit(cache=True)
def cg_minimize(x, lo, hi, active, p, c, m, ws):
    """Projected Polak–Ribière CG on the box [lo, hi]; ``x`` (5,) is the start, overwritten.

    Returns ``(phi, iterations, converged)``.
    """
    max_iter = int(c[C_MAXIT])
    gtol = c[C_GTOL]
    precond = c[C_PRE : C_PRE + 5]
    n = x.shape[0]
    g = np.zeros(n)
    gp_old = np.zeros(n)
    g_ls = np.empty(n)
    gp = np.zeros(n)
    d = np.zeros(n)
    trial = np.empty(n)
    for i in range(n):
        x[i] = min(max(x[i], lo[i]), hi[i])
    f = evaluate(p, c, m, x, True, active, g, ws)
    gp_sq_old = 0.0
    f_prev = f + 1.0
    t_last = 0.0
    slope_last = 0.0
    for it in range(max_iter):
        # Projected gradient: a joint pressed against its bound by the gradient is held there.
        gp_sq = 0.0
        gmax = 0.0
        restart = it == 0
        for a in active:
            at_bound = (x[a] <= lo[a] and g[a] > 0.0) or (x[a] >= hi[a] and g[a] < 0.0)
            new = 0.0 if at_bound else g[a]
            if (new == 0.0) != (gp[a] == 0.0):
                restart = True  # the active set changed: conjugacy is lost
            gp[a] = new
            gp_sq += precond[a] * new * new
            gmax = max(gmax, abs(new))
        if gmax < gtol:
            return f, it, True
        beta = 0.0
        if not restart and gp_sq_old > 0.0:
            num = 0.0
            for a in active:
                num += precond[a] * gp[a] * (gp[a] - gp_old[a])
            beta = max(0.0, num / gp_sq_old)
        slope = 0.0
        for a in active:
            d[a] = -precond[a] * gp[a] + beta * d[a]
            if gp[a] == 0.0:
                d[a] = 0.0
            slope += d[a] * gp[a]
        if slope >= 0.0:
            slope = 0.0
            for a in active:
                d[a] = -precond[a] * gp[a]
                slope -= precond[a] * gp[a] * gp[a]
        for a in active:
            gp_old[a] = gp[a]  # keep this iteration's projected gradient for the next beta
        gp_sq_old = gp_sq
        # Projected backtracking line search along P(x + t d): a joint that reaches its bound
        # stops there while the others go on (the next iteration then restarts the conjugacy).
        dmax = 0.0
        for a in active:
            dmax = max(dmax, abs(d[a]))
        if dmax == 0.0:
            return f, it, True
        # First trial step: the last accepted step scaled by the change of slope (Nocedal and
        # Wright, eq 3.60), else 0.05 rad.
        if it == 0 or t_last <= 0.0:
            t = 0.05 / dmax
        else:
            t = min(max(t_last * slope_last / slope, 1e-3 / dmax), 1.0 / dmax)
        slope_last = slope
        f_best = f
        t_best = 0.0
        for _ls in range(40):
            pred = 0.0
            for i in range(n):
                trial[i] = min(max(x[i] + t * d[i], lo[i]), hi[i])
                pred += g[i] * (trial[i] - x[i])
            ft = evaluate(p, c, m, trial, False, active, g_ls, ws)
            if ft <= f + _ARMIJO * pred and pred < 0.0:
                f_best = ft
                t_best = t
                # One quadratic-interpolation refinement toward the line minimum.
                curv = ft - f - slope * t
                if curv > 0.0:
                    tq = min(-slope * t * t / (2.0 * curv), 4.0 * t)
                    if tq > 0.0 and abs(tq - t) > 1e-3 * t:
                        for i in range(n):
                            trial[i] = min(max(x[i] + tq * d[i], lo[i]), hi[i])
                        fq = evaluate(p, c, m, trial, False, active, g_ls, ws)
                        if fq < f_best:
                            f_best = fq
                            t_best = tq
                break
            curv = ft - f - slope * t
            tq = -slope * t * t / (2.0 * curv) if curv > 0.0 else 0.5 * t
            t = min(max(tq, 0.1 * t), 0.5 * t)
        if t_best == 0.0:
            if beta == 0.0:
                return f, it, True  # not even steepest descent decreases Phi: a minimum to rounding
            d[:] = 0.0  # retry from steepest descent
            gp_sq_old = 0.0
            continue
        for i in range(n):
            x[i] = min(max(x[i] + t_best * d[i], lo[i]), hi[i])
        t_last = t_best
        f_prev = f
        f = evaluate(p, c, m, x, True, active, g, ws)
        if f_prev - f <= 1e-13 * (1.0 + abs(f)):
            return f, it + 1, True
    return f, max_iter, False


@njit(cache=True)
def _box(joints, c, active, lo, hi):
    for i in range(5):
        lo[i] = joints[i]
        hi[i] = joints[i]
    for a in active:
        lo[a] = max(c[C_JLO + a], joints[a] - c[C_STEP + a])
        hi[a] = min(c[C_JHI + a], joints[a] + c[C_STEP + a])


@njit(cache=True)
def optimize_pose_kernel(p, c, active, joints, roll, pitch, delta, lam, force, moment, out, m, lo, hi, ws):
    """Optimize one measured pose into ``out`` (5,); ``m``, ``lo``, ``hi``, ``ws`` are scratch. Returns Phi."""
    local_model(p, joints, roll, pitch, delta, lam, force, moment, m, ws)
    _box(joints, c, active, lo, hi)
    out[:] = joints
    phi, _it, _ok = cg_minimize(out, lo, hi, active, p, c, m, ws)
    return phi


@njit(cache=True)
def optimize_single_kernel(p, c, active, joints, roll, pitch, delta, lam, force, moment, out):
    """:func:`optimize_pose_kernel` with its own scratch, for one call from Python."""
    return optimize_pose_kernel(
        p,
        c,
        active,
        joints,
        roll,
        pitch,
        delta,
        lam,
        force,
        moment,
        out,
        np.empty(M_SIZE),
        np.empty(5),
        np.empty(5),
        workspace(),
    )


@njit(cache=True)
def optimize_batch_kernel(p, c, active, joints, roll, pitch, delta, lam, force, moment, out):
    """Optimize N measured poses: ``joints`` (N, 5), ``roll``/``pitch``/``delta`` (N,), ``lam`` (N, 4).

    Writes the optimal joints into ``out`` (N, 5) and returns Phi (N,).
    """
    n = joints.shape[0]
    phis = np.empty(n)
    m = np.empty(M_SIZE)
    lo = np.empty(5)
    hi = np.empty(5)
    ws = workspace()
    for k in range(n):
        phis[k] = optimize_pose_kernel(
            p, c, active, joints[k], roll[k], pitch[k], delta[k], lam[k], force, moment, out[k], m, lo, hi, ws
        )
    return phis


class PoseOptimizer:
    """The constrained optimizer of §2.5 for one rover, built once and called per pose.

    :param params: the rover.
    :param mode: ``"shoulders"``, ``"arm"`` or ``"both"``: which joints move.
    :param max_step: largest change of each joint per call, shape (5,), rad (the local-
        optimization constraint of §2.2); default unbounded.
    :param max_iter: CG iteration cap. :param gtol: projected-gradient tolerance.
    """

    def __init__(
        self,
        params: RoverParams,
        mode: str = "both",
        max_step: np.ndarray | None = None,
        max_iter: int = 60,
        gtol: float = 1e-7,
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
        c[C_GNOM : C_GNOM + 4] = nominal_stability_angles(params)
        c[C_KSTAB : C_KSTAB + 4] = params.stability_weights
        c[C_KCLEAR : C_KCLEAR + 5] = params.clearance_weights
        c[C_TNOM : C_TNOM + 5] = params.joint_nominal
        c[C_STEP : C_STEP + 5] = self.max_step
        c[C_JLO : C_JLO + 5] = params.joint_lower
        c[C_JHI : C_JHI + 5] = params.joint_upper
        c[C_PRE : C_PRE + 5] = PRECONDITIONER
        c[C_MAXIT] = self.max_iter
        c[C_GTOL] = self.gtol
        self._c = c  # the settings above, fixed at construction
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
            workspace(),
        )
        return m

    def _moment(self, moment: np.ndarray | None) -> np.ndarray:
        return self._no_moment if moment is None else np.asarray(moment, dtype=np.float64)

    def index(self, model: np.ndarray, joints: np.ndarray) -> float:
        """Phi at ``joints`` under a :meth:`local_model` (a plain function, for checking the optimizer)."""
        return float(index_value(self._p, self._c, model, np.asarray(joints, dtype=np.float64)))

    def gradient(self, model: np.ndarray, joints: np.ndarray) -> np.ndarray:
        """dPhi/dtheta over this optimizer's joints (zeros elsewhere), shape (5,), per rad."""
        return index_gradient(self._p, self._c, model, np.asarray(joints, dtype=np.float64), self.active)

    def bounds(self, joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The box of one call: joint limits intersected with ``max_step`` of the current joints."""
        lo = np.empty(5)
        hi = np.empty(5)
        _box(np.asarray(joints, dtype=np.float64), self._c, self.active, lo, hi)
        return lo, hi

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
        out = np.empty(5)
        phi = optimize_single_kernel(
            self._p,
            self._c,
            self.active,
            np.asarray(joints, dtype=np.float64),
            float(roll),
            float(pitch),
            float(delta),
            np.asarray(contact_angles, dtype=np.float64),
            np.asarray(force, dtype=np.float64),
            self._moment(moment),
            out,
        )
        return out, phi

    def optimize_batch(
        self,
        joints: np.ndarray,
        roll: np.ndarray,
        pitch: np.ndarray,
        delta: np.ndarray,
        contact_angles: np.ndarray,
        force: np.ndarray,
        moment: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`optimize` over N poses: ``joints`` (N, 5), ``roll``, ``pitch``, ``delta`` (N,),
        ``contact_angles`` (N, 4); returns joints (N, 5) and Phi (N,)."""
        joints = np.ascontiguousarray(joints, dtype=np.float64)
        out = np.empty_like(joints)
        phis = optimize_batch_kernel(
            self._p,
            self._c,
            self.active,
            joints,
            np.ascontiguousarray(roll, dtype=np.float64),
            np.ascontiguousarray(pitch, dtype=np.float64),
            np.ascontiguousarray(delta, dtype=np.float64),
            np.ascontiguousarray(contact_angles, dtype=np.float64),
            np.asarray(force, dtype=np.float64),
            self._moment(moment),
            out,
        )
        return out, phis


__all__ = ["MODES", "PoseOptimizer"]
