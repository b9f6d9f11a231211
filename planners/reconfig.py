"""The thesis's stability-based pose optimizer for the SRR (§2.5, eq 11/12, Appendix B).

The performance index is

    Phi(theta) = sum_j K_j / g(gamma_j / gamma'_j) + sum_i K_{n+i} (theta_i - theta'_i)^2

with gamma_j the force–angle stability angle of tipover axis j, gamma'_j its value in the
nominal pose on level ground (Appendix B divides by these ``theta_k_nom`` so that the weights
compare like with like), and theta' the nominal joints (:mod:`envs.srr.index`).

The model is local (§2.2). It knows only what the rover senses: roll, pitch, differential,
joints and contact angles. The SRR is externally reconfigurable: moving a shoulder slides its
wheels along the ground and turns the body, so each wheel centre is held on the plane through
it normal to its contact direction (the local terrain the contact angle describes), and the
body's height, roll, pitch and differential follow the joints through those four contact
constraints. They are solved by a first-order prediction from the constraint Jacobians at the
measured pose plus chord-Newton corrections. (Holding the attitude fixed instead, as
Appendix B's sample code does with its level-body constants, misjudges a hillside: opening
the uphill shoulder would only lift those wheels, not level the body.) The candidate joints
are boxed to small changes from the current ones as well as to the joint limits.

The box-constrained minimum is found by a projected Polak–Ribière conjugate-gradient method
with forward-difference gradients (Appendix B's ``dfunc`` also differentiates numerically),
compiled with numba.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from envs.srr.index import nominal_stability_angles, stability_terms
from envs.srr.rover import MODES, P_R, RoverParams, body_frame_geometry, rotation_matrix
from envs.srr.stability import stability_angles_kernel

_FD = 1e-7  # rad, forward-difference step of the gradient
_FD_POSE = 1e-7  # step of the contact-constraint Jacobians
_ARMIJO = 1e-4
_NO_CAP = 1e300
CHORD_ITERATIONS = 2
"""Chord-Newton corrections of the predicted pose per evaluation of Phi."""

# Layout of the per-pose local model (one float64 vector, built by ``local_model``).
M_THETA0 = 0  # (5,) joints at the measured pose
M_U0 = 5  # (4,) z (= 0), roll, pitch, delta
M_W0 = 9  # (4, 3) wheel centres, pivot-midpoint frame with world orientation
M_N = 21  # (4, 3) unit contact normals (contact -> centre)
M_JINV = 33  # (4, 4) inverse of d(residual)/d(u)
M_S = 49  # (4, 5) d(u)/d(theta) = -Jinv @ d(residual)/d(theta)
M_FORCE = 69  # (3,) net force, world, N
M_MOMENT = 72  # (3,) net moment, world, N m
M_SIZE = 75

# Layout of the problem constants (``PoseOptimizer._c``).
C_GNOM = 0  # (4,) nominal stability angles
C_KSTAB = 4  # (4,) stability weights
C_KCLEAR = 8  # (5,) clearance weights
C_TNOM = 13  # (5,) nominal joints
C_SIZE = 18


@njit(cache=True)
def _centres_world(p, joints, u, rot, centres, contacts, com):
    """Wheel centres (into ``centres``) and CoM (into ``com``), pivot-midpoint frame, world orientation."""
    rotation_matrix(u[1], u[2], 0.0, rot)
    lam = np.zeros(4)
    body_frame_geometry(p, joints, u[3], lam, contacts, centres, com)  # contacts: scratch
    for i in range(4):
        x = rot[0, 0] * contacts[i, 0] + rot[0, 1] * contacts[i, 1] + rot[0, 2] * contacts[i, 2]
        y = rot[1, 0] * contacts[i, 0] + rot[1, 1] * contacts[i, 1] + rot[1, 2] * contacts[i, 2]
        z = rot[2, 0] * contacts[i, 0] + rot[2, 1] * contacts[i, 1] + rot[2, 2] * contacts[i, 2] + u[0]
        centres[i, 0] = x
        centres[i, 1] = y
        centres[i, 2] = z
    cx = rot[0, 0] * com[0] + rot[0, 1] * com[1] + rot[0, 2] * com[2]
    cy = rot[1, 0] * com[0] + rot[1, 1] * com[1] + rot[1, 2] * com[2]
    cz = rot[2, 0] * com[0] + rot[2, 1] * com[1] + rot[2, 2] * com[2] + u[0]
    com[0] = cx
    com[1] = cy
    com[2] = cz


@njit(cache=True)
def _constraint_residual(p, m, joints, u, rot, centres, contacts, com, res):
    _centres_world(p, joints, u, rot, centres, contacts, com)
    for i in range(4):
        r = 0.0
        for a in range(3):
            r += (centres[i, a] - m[M_W0 + 3 * i + a]) * m[M_N + 3 * i + a]
        res[i] = r


@njit(cache=True)
def local_model(p, joints, roll, pitch, delta, lam, force, moment, m):
    """Build the local model ``m`` (``M_SIZE``,) of the measured pose."""
    rot = np.empty((3, 3))
    centres = np.empty((4, 3))
    contacts = np.empty((4, 3))
    com = np.empty(3)
    u = np.array([0.0, roll, pitch, delta])
    m[M_THETA0:M_THETA0 + 5] = joints
    m[M_U0:M_U0 + 4] = u
    _centres_world(p, joints, u, rot, centres, contacts, com)
    for i in range(4):
        # Contact direction in the body's wheel plane, (sin lam, 0, -cos lam); the normal is its opposite.
        bx = -np.sin(lam[i])
        bz = np.cos(lam[i])
        for a in range(3):
            m[M_W0 + 3 * i + a] = centres[i, a]
            m[M_N + 3 * i + a] = rot[a, 0] * bx + rot[a, 2] * bz
    m[M_FORCE:M_FORCE + 3] = force
    m[M_MOMENT:M_MOMENT + 3] = moment
    res0 = np.zeros(4)
    res = np.empty(4)
    ju = np.empty((4, 4))
    for k in range(4):
        u[k] += _FD_POSE
        _constraint_residual(p, m, joints, u, rot, centres, contacts, com, res)
        u[k] -= _FD_POSE
        for i in range(4):
            ju[i, k] = (res[i] - res0[i]) / _FD_POSE
    jinv = np.linalg.inv(ju)
    jt = np.empty((4, 5))
    q = joints.copy()
    for k in range(5):
        q[k] += _FD_POSE
        _constraint_residual(p, m, q, u, rot, centres, contacts, com, res)
        q[k] -= _FD_POSE
        for i in range(4):
            jt[i, k] = (res[i] - res0[i]) / _FD_POSE
    s = -jinv @ jt
    for i in range(4):
        for j in range(4):
            m[M_JINV + 4 * i + j] = jinv[i, j]
        for k in range(5):
            m[M_S + 5 * i + k] = s[i, k]


@njit(cache=True)
def predicted_pose(p, m, joints, u, rot, centres, contacts, com, res):
    """Pose ``u`` that keeps the contacts on their local planes at ``joints``; fills the geometry."""
    for i in range(4):
        v = m[M_U0 + i]
        for k in range(5):
            v += m[M_S + 5 * i + k] * (joints[k] - m[M_THETA0 + k])
        u[i] = v
    for _ in range(CHORD_ITERATIONS):
        _constraint_residual(p, m, joints, u, rot, centres, contacts, com, res)
        for i in range(4):
            v = 0.0
            for j in range(4):
                v += m[M_JINV + 4 * i + j] * res[j]
            u[i] -= v
    _centres_world(p, joints, u, rot, centres, contacts, com)
    r = p[P_R]
    for i in range(4):
        for a in range(3):
            contacts[i, a] = centres[i, a] - r * m[M_N + 3 * i + a]


@njit(cache=True)
def index_value(p, c, m, joints, u, rot, centres, contacts, com, res, gamma):
    """Phi of eq 11/12 at ``joints`` under the local model ``m`` (scratch arrays passed in)."""
    predicted_pose(p, m, joints, u, rot, centres, contacts, com, res)
    stability_angles_kernel(contacts, com, m[M_FORCE:M_FORCE + 3], m[M_MOMENT:M_MOMENT + 3], gamma)
    phi = stability_terms(gamma, c[C_GNOM:C_GNOM + 4], c[C_KSTAB:C_KSTAB + 4], _NO_CAP)
    for i in range(5):
        d = joints[i] - c[C_TNOM + i]
        phi += c[C_KCLEAR + i] * d * d
    return phi


@njit(cache=True)
def _value_grad(x, active, p, c, m, u, rot, centres, contacts, com, res, gamma, grad):
    f0 = index_value(p, c, m, x, u, rot, centres, contacts, com, res, gamma)
    for i in range(grad.shape[0]):
        grad[i] = 0.0
    for a in active:
        saved = x[a]
        x[a] = saved + _FD
        grad[a] = (index_value(p, c, m, x, u, rot, centres, contacts, com, res, gamma) - f0) / _FD
        x[a] = saved
    return f0


@njit(cache=True)
def cg_minimize(x, lo, hi, active, p, c, m, max_iter, gtol):
    """Projected Polak–Ribière CG on the box [lo, hi]; ``x`` (5,) is the start, overwritten.

    Returns ``(phi, iterations, converged)``.
    """
    n = x.shape[0]
    centres = np.empty((4, 3))
    contacts = np.empty((4, 3))
    com = np.empty(3)
    gamma = np.empty(4)
    u = np.empty(4)
    rot = np.empty((3, 3))
    res = np.empty(4)
    g = np.empty(n)
    gp_old = np.zeros(n)
    gp = np.zeros(n)
    d = np.zeros(n)
    trial = np.empty(n)
    for i in range(n):
        x[i] = min(max(x[i], lo[i]), hi[i])
    f = _value_grad(x, active, p, c, m, u, rot, centres, contacts, com, res, gamma, g)
    gp_sq_old = 0.0
    f_prev = f + 1.0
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
            gp_sq += new * new
            gmax = max(gmax, abs(new))
        if gmax < gtol:
            return f, it, True
        beta = 0.0
        if not restart and gp_sq_old > 0.0:
            num = 0.0
            for a in active:
                num += gp[a] * (gp[a] - gp_old[a])
            beta = max(0.0, num / gp_sq_old)
        slope = 0.0
        for a in active:
            d[a] = -gp[a] + beta * d[a]
            if gp[a] == 0.0:
                d[a] = 0.0
            slope += d[a] * gp[a]
        if slope >= 0.0:
            slope = 0.0
            for a in active:
                d[a] = -gp[a]
                slope -= gp[a] * gp[a]
        for a in active:
            gp_old[a] = gp[a]  # keep this iteration's projected gradient for the next beta
        gp_sq_old = gp_sq
        # Longest step before the first free joint meets a bound.
        t_max = 1e300
        dmax = 0.0
        for a in active:
            if d[a] > 0.0:
                t_max = min(t_max, (hi[a] - x[a]) / d[a])
            elif d[a] < 0.0:
                t_max = min(t_max, (lo[a] - x[a]) / d[a])
            dmax = max(dmax, abs(d[a]))
        if dmax == 0.0:
            return f, it, True
        # First trial step: the Nocedal–Wright guess from the last decrease, else 0.05 rad.
        if it == 0 or f_prev <= f:
            t = 0.05 / dmax
        else:
            t = 2.0 * (f - f_prev) / slope
            t = min(max(t, 1e-3 / dmax), 1.0 / dmax)
        t = min(t, t_max) if t_max > 0.0 else t
        f_best = f
        t_best = 0.0
        for _ls in range(30):
            for i in range(n):
                trial[i] = min(max(x[i] + t * d[i], lo[i]), hi[i])
            ft = index_value(p, c, m, trial, u, rot, centres, contacts, com, res, gamma)
            if ft <= f + _ARMIJO * t * slope:
                f_best = ft
                t_best = t
                # One quadratic-interpolation refinement toward the line minimum.
                curv = ft - f - slope * t
                if curv > 0.0:
                    tq = -slope * t * t / (2.0 * curv)
                    tq = min(tq, t_max, 4.0 * t)
                    if tq > 0.0 and abs(tq - t) > 1e-3 * t:
                        for i in range(n):
                            trial[i] = min(max(x[i] + tq * d[i], lo[i]), hi[i])
                        fq = index_value(p, c, m, trial, u, rot, centres, contacts, com, res, gamma)
                        if fq < f_best:
                            f_best = fq
                            t_best = tq
                break
            curv = ft - f - slope * t
            tq = -slope * t * t / (2.0 * curv) if curv > 0.0 else 0.5 * t
            t = min(max(tq, 0.1 * t), 0.5 * t)
        if t_best == 0.0:
            return f, it, True  # no decrease along a descent direction: at the minimum to FD precision
        for i in range(n):
            x[i] = min(max(x[i] + t_best * d[i], lo[i]), hi[i])
        f_prev = f
        f = _value_grad(x, active, p, c, m, u, rot, centres, contacts, com, res, gamma, g)
        if f_prev - f <= 1e-13 * (1.0 + abs(f)):
            return f, it + 1, True
    return f, max_iter, False


@njit(cache=True)
def _box(joints, step, jlo, jhi, active, lo, hi):
    for i in range(5):
        lo[i] = joints[i]
        hi[i] = joints[i]
    for a in active:
        lo[a] = max(jlo[a], joints[a] - step[a])
        hi[a] = min(jhi[a], joints[a] + step[a])


@njit(cache=True)
def optimize_batch_kernel(p, c, joints, roll, pitch, delta, lam, force, moment, step, jlo, jhi, active, max_iter,
                          gtol, out):
    """Optimize N measured poses: ``joints`` (N, 5), ``roll``/``pitch``/``delta`` (N,), ``lam`` (N, 4).

    Writes the optimal joints into ``out`` (N, 5) and returns Phi (N,).
    """
    n = joints.shape[0]
    phis = np.empty(n)
    m = np.empty(M_SIZE)
    lo = np.empty(5)
    hi = np.empty(5)
    for k in range(n):
        local_model(p, joints[k], roll[k], pitch[k], delta[k], lam[k], force, moment, m)
        _box(joints[k], step, jlo, jhi, active, lo, hi)
        out[k, :] = joints[k]
        phis[k], _it, _ok = cg_minimize(out[k], lo, hi, active, p, c, m, max_iter, gtol)
    return phis


class PoseOptimizer:
    """The constrained optimizer of §2.5 for one rover, built once and called per pose.

    :param params: the rover.
    :param mode: ``"shoulders"``, ``"arm"`` or ``"both"``: which joints move.
    :param max_step: largest change of each joint per call, shape (5,), rad (the local-
        optimization constraint of §2.2); default unbounded.
    :param max_iter: CG iteration cap. :param gtol: projected-gradient tolerance.
    """

    def __init__(self, params: RoverParams, mode: str = "both", max_step: np.ndarray | None = None,
                 max_iter: int = 60, gtol: float = 1e-7) -> None:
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
        c[C_GNOM:C_GNOM + 4] = nominal_stability_angles(params)
        c[C_KSTAB:C_KSTAB + 4] = params.stability_weights
        c[C_KCLEAR:C_KCLEAR + 5] = params.clearance_weights
        c[C_TNOM:C_TNOM + 5] = params.joint_nominal
        self._c = c
        self._jlo = params.joint_lower
        self._jhi = params.joint_upper

    def local_model(self, joints: np.ndarray, roll: float, pitch: float, delta: float, contact_angles: np.ndarray,
                    force: np.ndarray, moment: np.ndarray | None = None) -> np.ndarray:
        """The local model of one measured pose (an opaque vector for :meth:`index`)."""
        m = np.empty(M_SIZE)
        local_model(self._p, np.asarray(joints, dtype=np.float64), float(roll), float(pitch), float(delta),
                    np.asarray(contact_angles, dtype=np.float64), np.asarray(force, dtype=np.float64),
                    np.zeros(3) if moment is None else np.asarray(moment, dtype=np.float64), m)
        return m

    def index(self, model: np.ndarray, joints: np.ndarray) -> float:
        """Phi at ``joints`` under a :meth:`local_model` (a plain function, for checking the optimizer)."""
        return float(index_value(self._p, self._c, model, np.asarray(joints, dtype=np.float64), np.empty(4),
                                 np.empty((3, 3)), np.empty((4, 3)), np.empty((4, 3)), np.empty(3), np.empty(4),
                                 np.empty(4)))

    def bounds(self, joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The box of one call: joint limits intersected with ``max_step`` of the current joints."""
        lo = np.empty(5)
        hi = np.empty(5)
        _box(np.asarray(joints, dtype=np.float64), self.max_step, self._jlo, self._jhi, self.active, lo, hi)
        return lo, hi

    def optimize(self, joints: np.ndarray, roll: float, pitch: float, delta: float, contact_angles: np.ndarray,
                 force: np.ndarray, moment: np.ndarray | None = None) -> tuple[np.ndarray, float]:
        """Optimal joints (5,) and their Phi for one measured pose (angles in rad, force in N)."""
        out, phi = self.optimize_batch(np.asarray(joints, dtype=np.float64)[None], np.array([roll]), np.array([pitch]),
                                       np.array([delta]), np.asarray(contact_angles, dtype=np.float64)[None], force,
                                       moment)
        return out[0], float(phi[0])

    def optimize_batch(self, joints: np.ndarray, roll: np.ndarray, pitch: np.ndarray, delta: np.ndarray,
                       contact_angles: np.ndarray, force: np.ndarray, moment: np.ndarray | None = None
                       ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`optimize` over N poses: ``joints`` (N, 5), ``roll``, ``pitch``, ``delta`` (N,),
        ``contact_angles`` (N, 4); returns joints (N, 5) and Phi (N,)."""
        joints = np.ascontiguousarray(joints, dtype=np.float64)
        out = np.empty_like(joints)
        phis = optimize_batch_kernel(
            self._p, self._c, joints, np.ascontiguousarray(roll, dtype=np.float64),
            np.ascontiguousarray(pitch, dtype=np.float64), np.ascontiguousarray(delta, dtype=np.float64),
            np.ascontiguousarray(contact_angles, dtype=np.float64), np.asarray(force, dtype=np.float64),
            np.zeros(3) if moment is None else np.asarray(moment, dtype=np.float64), self.max_step, self._jlo,
            self._jhi, self.active, self.max_iter, self.gtol, out,
        )
        return out, phis


__all__ = ["MODES", "PoseOptimizer"]
