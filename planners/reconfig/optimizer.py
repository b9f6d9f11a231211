"""The batch driver and :class:`PoseOptimizer`, the optimizer of §2.5 built once and called per pose.

Poses are optimized side by side, one to each of ``LANES`` lanes: a round evaluates every
lane's trial (``evaluator``), then advances each lane's CG (``cg``). A lane whose pose has
converged takes the next pose of the batch, so the lanes stay full however many iterations
each pose needs. A single call is a batch of one, so both go through the same code.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from rough_terrain_gym.envs.srr.rover import MODES, RoverParams
from rough_terrain_gym.envs.srr.stability import normalizing_angles
from rough_terrain_gym.planners.reconfig.cg import advance_lanes
from rough_terrain_gym.planners.reconfig.evaluator import evaluate_lanes
from rough_terrain_gym.planners.reconfig.layout import (
    C_ACTIVE,
    C_GNOM,
    C_GTOL,
    C_JHI,
    C_JLO,
    C_KCLEAR,
    C_KSTAB,
    C_MAXIT,
    C_PRE,
    C_SIZE,
    C_STEP,
    C_TNOM,
    LANES,
    M_SIZE,
    R_B2,
    R_GRAD,
    R_PHI,
    R_SIZE,
    ROW,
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
    S_LO,
    S_SIZE,
    S_SLOPE,
    S_START,
    S_STEEP,
    S_T,
    S_TRIAL,
    S_X,
)
from rough_terrain_gym.planners.reconfig.local_model import local_model, model_workspace

PRECONDITIONER = np.array([1.0, 1.0, 8.0, 8.0, 8.0])
"""Diagonal preconditioner for a point where the Gauss–Newton Hessian is not positive definite
to working precision: the arm joints' clearance weight is a tenth of the shoulders' and their
curvature correspondingly smaller, so their steps are scaled up."""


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
        # The results into ST, so that ``advance_lanes`` touches one array (see there).
        for r in range(R_SIZE - R_B2):
            for s in range(active):
                ST[(S_EVALUATED + r) * ROW + s] = SC[(R_B2 + r) * ROW + s]
        advance_lanes(c, active, ST)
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
