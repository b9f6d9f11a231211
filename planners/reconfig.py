"""The thesis's stability-based pose optimizer for the SRR (§2.5, eq 11/12, Appendix B).

The performance index is

    Phi(theta) = sum_j K_j / g(gamma_j / gamma'_j) + sum_i K_{n+i} (theta_i - theta'_i)^2

with gamma_j the force–angle stability angle of tipover axis j, gamma'_j its value in the
nominal pose on level ground (Appendix B divides by these ``theta_k_nom`` so that the weights
compare like with like), and theta' the nominal joints. ``g`` is the identity above
``BARRIER_EPS`` and a quadratic continuation below it, so that Phi stays finite and smooth
where an angle reaches zero (the thesis's 1/gamma has a pole there).

As in Appendix B the model is local (§2.2): the measured roll, pitch, differential and
contact angles are held while the joints move, and the candidate joints are boxed to small
changes from the current ones as well as to the joint limits. The box-constrained minimum is
found by a projected Polak–Ribière conjugate-gradient method with forward-difference
gradients (Appendix B's ``dfunc`` also differentiates numerically), compiled with numba.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from envs.srr.rover import RoverParams, body_frame_geometry, forward_kinematics
from envs.srr.stability import stability_angles_kernel

BARRIER_EPS = 0.05
"""Normalized stability angle below which 1/gamma is continued quadratically."""
_FD = 1e-7  # rad, forward-difference step of the gradient
_ARMIJO = 1e-4


def nominal_stability_angles(params: RoverParams) -> np.ndarray:
    """gamma'_j: stability angles of the nominal pose on level ground, shape (4,), rad."""
    from envs.srr.stability import force_angle_stability

    geo = forward_kinematics(params, params.joint_nominal)
    return force_angle_stability(geo.contacts, geo.com, np.array([0.0, 0.0, -params.weight]))


@njit(cache=True)
def _barrier(g):
    if g >= BARRIER_EPS:
        return 1.0 / g
    e = BARRIER_EPS
    d = g - e
    return 1.0 / e - d / (e * e) + d * d / (e * e * e)


@njit(cache=True)
def index_value(p, joints, delta, lam, force_body, moment_body, gamma_nom, k_stab, k_clear, theta_nom, centres,
                contacts, com, gamma):
    """Phi of eq 11/12 for one candidate ``joints`` (scratch arrays passed in, ``gamma`` written)."""
    body_frame_geometry(p, joints, delta, lam, centres, contacts, com)
    stability_angles_kernel(contacts, com, force_body, moment_body, gamma)
    phi = 0.0
    for j in range(4):
        phi += k_stab[j] * _barrier(gamma[j] / gamma_nom[j])
    for i in range(5):
        d = joints[i] - theta_nom[i]
        phi += k_clear[i] * d * d
    return phi


@njit(cache=True)
def _value_grad(x, active, p, delta, lam, fb, mb, gnom, ks, kc, tnom, centres, contacts, com, gamma, grad):
    f0 = index_value(p, x, delta, lam, fb, mb, gnom, ks, kc, tnom, centres, contacts, com, gamma)
    for i in range(grad.shape[0]):
        grad[i] = 0.0
    for a in active:
        saved = x[a]
        x[a] = saved + _FD
        grad[a] = (index_value(p, x, delta, lam, fb, mb, gnom, ks, kc, tnom, centres, contacts, com, gamma) - f0) / _FD
        x[a] = saved
    return f0


@njit(cache=True)
def cg_minimize(x, lo, hi, active, p, delta, lam, fb, mb, gnom, ks, kc, tnom, max_iter, gtol):
    """Projected Polak–Ribière CG on the box [lo, hi]; ``x`` (5,) is the start, overwritten.

    Returns ``(phi, iterations, converged)``.
    """
    n = x.shape[0]
    centres = np.empty((4, 3))
    contacts = np.empty((4, 3))
    com = np.empty(3)
    gamma = np.empty(4)
    g = np.empty(n)
    gp_old = np.zeros(n)
    gp = np.zeros(n)
    d = np.zeros(n)
    trial = np.empty(n)
    for i in range(n):
        x[i] = min(max(x[i], lo[i]), hi[i])
    f = _value_grad(x, active, p, delta, lam, fb, mb, gnom, ks, kc, tnom, centres, contacts, com, gamma, g)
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
            ft = index_value(p, trial, delta, lam, fb, mb, gnom, ks, kc, tnom, centres, contacts, com, gamma)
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
                        fq = index_value(p, trial, delta, lam, fb, mb, gnom, ks, kc, tnom, centres, contacts, com,
                                         gamma)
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
        f = _value_grad(x, active, p, delta, lam, fb, mb, gnom, ks, kc, tnom, centres, contacts, com, gamma, g)
        if f_prev - f <= 1e-13 * (1.0 + abs(f)):
            return f, it + 1, True
    return f, max_iter, False


@njit(cache=True)
def _rotate_into_body(rot, v, out):
    for a in range(3):
        out[a] = rot[0, a] * v[0] + rot[1, a] * v[1] + rot[2, a] * v[2]


@njit(cache=True)
def _box(joints, step, jlo, jhi, active, lo, hi):
    for i in range(5):
        lo[i] = joints[i]
        hi[i] = joints[i]
    for a in active:
        lo[a] = max(jlo[a], joints[a] - step[a])
        hi[a] = min(jhi[a], joints[a] + step[a])


@njit(cache=True)
def optimize_pose_kernel(p, joints, delta, lam, rot, force, moment, step, jlo, jhi, active, gnom, ks, kc, tnom,
                         max_iter, gtol, out):
    """Optimize one pose; ``rot`` is the body's attitude (world from body). Returns Phi."""
    fb = np.empty(3)
    mb = np.empty(3)
    _rotate_into_body(rot, force, fb)
    _rotate_into_body(rot, moment, mb)
    lo = np.empty(5)
    hi = np.empty(5)
    _box(joints, step, jlo, jhi, active, lo, hi)
    out[:] = joints
    phi, _it, _ok = cg_minimize(out, lo, hi, active, p, delta, lam, fb, mb, gnom, ks, kc, tnom, max_iter, gtol)
    return phi


@njit(cache=True)
def optimize_batch_kernel(p, joints, delta, lam, rot, force, moment, step, jlo, jhi, active, gnom, ks, kc, tnom,
                          max_iter, gtol, out):
    """:func:`optimize_pose_kernel` over a batch: ``joints`` (N, 5), ``rot`` (N, 3, 3), ..."""
    n = joints.shape[0]
    phis = np.empty(n)
    for k in range(n):
        phis[k] = optimize_pose_kernel(p, joints[k], delta[k], lam[k], rot[k], force, moment, step, jlo, jhi, active,
                                       gnom, ks, kc, tnom, max_iter, gtol, out[k])
    return phis


MODES = {"shoulders": (0, 1), "arm": (2, 3, 4), "both": (0, 1, 2, 3, 4)}
"""Which joints each reconfiguration mode moves."""


class PoseOptimizer:
    """The constrained optimizer of §2.5 for one rover, built once and called per pose.

    :param params: the rover.
    :param mode: ``"shoulders"``, ``"arm"`` or ``"both"``: which joints move.
    :param max_step: largest change of each joint per call, shape (5,), rad (the local-
        optimization constraint of §2.2).
    :param max_iter: CG iteration cap. :param gtol: projected-gradient tolerance.
    """

    def __init__(self, params: RoverParams, mode: str = "both", max_step: np.ndarray | None = None,
                 max_iter: int = 60, gtol: float = 1e-7) -> None:
        if mode not in MODES:
            raise ValueError(f"unknown reconfiguration mode {mode!r}; choose from {sorted(MODES)}")
        self.params = params
        self.mode = mode
        self.active = np.array(MODES[mode], dtype=np.int64)
        self.max_step = np.full(5, np.pi) if max_step is None else np.asarray(max_step, dtype=np.float64)
        if self.max_step.shape != (5,) or np.any(self.max_step < 0):
            raise ValueError(f"max_step must be 5 non-negative angles, got {max_step!r}")
        self.max_iter = int(max_iter)
        self.gtol = float(gtol)
        self._p = params.as_array()
        self._gnom = nominal_stability_angles(params)
        self._ks = np.asarray(params.stability_weights, dtype=np.float64)
        self._kc = params.clearance_weights
        self._tnom = params.joint_nominal
        self._jlo = params.joint_lower
        self._jhi = params.joint_upper

    def _args(self):
        return (self.max_step, self._jlo, self._jhi, self.active, self._gnom, self._ks, self._kc, self._tnom,
                self.max_iter, self.gtol)

    def index(self, joints: np.ndarray, delta: float, contact_angles: np.ndarray, rotation: np.ndarray,
              force: np.ndarray, moment: np.ndarray | None = None) -> float:
        """Phi at ``joints`` for the measured pose (a plain function, for checking the optimizer)."""
        fb = rotation.T @ np.asarray(force, dtype=np.float64)
        mb = rotation.T @ (np.zeros(3) if moment is None else np.asarray(moment, dtype=np.float64))
        return float(index_value(self._p, np.asarray(joints, dtype=np.float64), float(delta),
                                 np.asarray(contact_angles, dtype=np.float64), fb, mb, self._gnom, self._ks, self._kc,
                                 self._tnom, np.empty((4, 3)), np.empty((4, 3)), np.empty(3), np.empty(4)))

    def bounds(self, joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The box of this call: joint limits intersected with ``max_step`` of the current joints."""
        lo = np.empty(5)
        hi = np.empty(5)
        _box(np.asarray(joints, dtype=np.float64), self.max_step, self._jlo, self._jhi, self.active, lo, hi)
        return lo, hi

    def optimize(self, joints: np.ndarray, delta: float, contact_angles: np.ndarray, rotation: np.ndarray,
                 force: np.ndarray, moment: np.ndarray | None = None) -> tuple[np.ndarray, float]:
        """Optimal joints (5,) and their Phi, for one measured pose."""
        out = np.empty(5)
        phi = optimize_pose_kernel(self._p, np.asarray(joints, dtype=np.float64), float(delta),
                                   np.asarray(contact_angles, dtype=np.float64), np.asarray(rotation, dtype=np.float64),
                                   np.asarray(force, dtype=np.float64),
                                   np.zeros(3) if moment is None else np.asarray(moment, dtype=np.float64),
                                   *self._args(), out)
        return out, float(phi)

    def optimize_batch(self, joints: np.ndarray, delta: np.ndarray, contact_angles: np.ndarray,
                       rotation: np.ndarray, force: np.ndarray, moment: np.ndarray | None = None
                       ) -> tuple[np.ndarray, np.ndarray]:
        """Vectorized :meth:`optimize`: ``joints`` (N, 5), ``delta`` (N,), ``contact_angles`` (N, 4),
        ``rotation`` (N, 3, 3); returns joints (N, 5) and Phi (N,)."""
        joints = np.ascontiguousarray(joints, dtype=np.float64)
        out = np.empty_like(joints)
        phis = optimize_batch_kernel(self._p, joints, np.ascontiguousarray(delta, dtype=np.float64),
                                     np.ascontiguousarray(contact_angles, dtype=np.float64),
                                     np.ascontiguousarray(rotation, dtype=np.float64),
                                     np.asarray(force, dtype=np.float64),
                                     np.zeros(3) if moment is None else np.asarray(moment, dtype=np.float64),
                                     *self._args(), out)
        return out, phis


def attitude(roll: float, pitch: float) -> np.ndarray:
    """World-from-body rotation for a measured roll and pitch (heading does not change stability)."""
    from envs.srr.rover import rotation_matrix

    rot = np.empty((3, 3))
    rotation_matrix(float(roll), float(pitch), 0.0, rot)
    return rot


__all__ = ["BARRIER_EPS", "MODES", "PoseOptimizer", "attitude", "nominal_stability_angles"]
