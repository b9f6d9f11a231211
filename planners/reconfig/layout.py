"""The flat arrays the optimizer's kernels share, each laid out by one table of named fields.

A kernel reads row r of lane s of a lane array at ``r * ROW + s``, and field NAME of a layout X
starts at row ``X_NAME``; a per-pose vector (the local model, the problem constants) is read at
``X_NAME`` directly. Each table below lists its fields in order with their sizes; the offsets
and ``X_SIZE`` are computed from it, so a field is added or resized in one place.

The offsets stay plain module-level ints because numba reads a global int as a compile-time
constant: every row index in a lane loop is then known when compiling, which the vectorizer
needs (see ``ROW``). Numba freezes them into each kernel, and its on-disk cache checks only the
kernel's own file: after editing a table here, delete the ``.nbi`` and ``.nbc`` files in
``planners/reconfig/__pycache__``, or the cached kernels go on with the old offsets.
"""

from __future__ import annotations

LANES = 128
"""Poses optimized side by side. Each round evaluates them all in one vectorized loop; 128
keeps the round's working set (about 1 kB a pose) in the L2 cache."""
ROW = LANES + 4
"""Row stride of the flat lane arrays: row r of lane s is at ``r * ROW + s``. A stride known
when compiling lets LLVM see that rows never overlap, where a run-time stride would have it
check every pair of rows at run time. The 4 extra lanes (32 B) keep any two of 128 rows
from sitting a multiple of 4 kB apart: with a 1 kB stride every fourth row would fall in the
same L1 sets, and the loops read and write dozens of rows at once."""


def field_offsets(fields: tuple[tuple[str, int], ...]) -> dict[str, int]:
    """The offset of each field of ``fields`` ((name, size) pairs, laid end to end in order),
    and ``"SIZE"``, their total.

    :raises ValueError: on a repeated name, a name ``"SIZE"`` or a size below 1.
    """
    offsets: dict[str, int] = {}
    at = 0
    for name, size in fields:
        if name in offsets or name == "SIZE":
            raise ValueError(f"field name {name!r} is repeated or reserved")
        if size < 1:
            raise ValueError(f"field {name!r} has size {size!r}; it must be at least 1")
        offsets[name] = at
        at += size
    offsets["SIZE"] = at
    return offsets


MODEL_FIELDS = (
    # The per-pose local model, one float64 vector built by ``local_model.local_model``; a lane
    # array of M_SIZE rows holds one a lane.
    ("THETA0", 5),  # joints at the measured pose, rad
    ("U0", 4),  # z (= 0), roll, pitch, delta
    ("N", 4 * 3),  # (4, 3) unit contact normals (contact -> centre), world orientation
    ("S", 4 * 5),  # (4, 5) d(u)/d(theta) = -(d res/d u)^-1 (d res/d theta)
    ("FORCE", 3),  # net force, world, N
    ("MOMENT", 3),  # net moment, world, N m
)
_M = field_offsets(MODEL_FIELDS)
CONSTANT_FIELDS = (
    # The problem constants (``PoseOptimizer._c``), fixed when the optimizer is built.
    ("GNOM", 4),  # nominal stability angles, rad
    ("KSTAB", 4),  # stability weights
    ("KCLEAR", 5),  # clearance weights
    ("TNOM", 5),  # nominal joints, rad
    ("STEP", 5),  # largest change of each joint per call, rad
    ("JLO", 5),  # lower joint limits, rad
    ("JHI", 5),  # upper joint limits, rad
    ("PRE", 5),  # diagonal preconditioner
    ("ACTIVE", 5),  # 1 for a joint this optimizer moves, else 0
    ("MAXIT", 1),  # CG iteration cap
    ("GTOL", 1),  # projected-gradient tolerance
)
_C = field_offsets(CONSTANT_FIELDS)
WHEEL_FIELDS = (
    # Per wheel, inside the evaluator's scratch: what the primal pass leaves for the tangent passes.
    ("X", 1),  # wheel centre x, body frame, m
    ("Z", 1),  # wheel centre z, body frame, m
    ("DPSI", 2),  # d(x, z)/dpsi of its own shoulder
    ("DDELTA", 2),  # d(x, z)/ddelta
    ("NY", 1),  # n.e_y: the contact normal along the body's y axis
    ("INV_VLEN", 1),  # 1/|v|, v = n - (n.e_y) e_y
    ("CONTACT", 3),  # contact point, world orientation, m
)
_W = field_offsets(WHEEL_FIELDS)
SCRATCH_FIELDS = (
    # The evaluator's scratch, R_SIZE rows of ROW: what the primal pass leaves for the tangent
    # passes, then the results. The results the CG reads must stay the table's tail, B2 first:
    # it copies rows R_B2.. into its own state as one block (``S_EVALUATED``).
    ("TRIG", 4),  # cos roll, sin roll, cos pitch, sin pitch
    ("WHEEL", 4 * _W["SIZE"]),  # (4, W_SIZE) per wheel, the ``W_*`` fields
    ("COM", 3),  # centre of mass, world orientation, m
    ("BCOM", 3),  # centre of mass, body frame, m
    ("DCOM", 6 * 3),  # (6, 3) dCoM/d(psi_l, psi_r, delta, yaw, shoulder, elbow), body frame, m/rad
    ("ATAN_COS", 4),  # cos_j / (sin_j^2 + cos_j^2) of the stability angles' atan2 arguments
    ("ATAN_SIN", 4),  # sin_j / (sin_j^2 + cos_j^2)
    ("DPHI", 4),  # dPhi/dgamma_j
    ("B2", 4),  # d2Phi/dgamma_j^2
    ("PHI", 1),  # Phi
    ("GRAD", 5),  # dPhi/dtheta, zero off the active joints, per rad
    ("JAC", 5 * 4),  # (5, 4) dgamma_j/dtheta_k at R_JAC + 4 k + j
)
_R = field_offsets(SCRATCH_FIELDS)
STATE_FIELDS = (
    # The lanes' CG state, S_SIZE rows of ROW (flags as 0.0 / 1.0).
    ("TRIAL", 5),  # the joints to evaluate next, rad: the evaluator's X
    ("X", 5),  # current joints, rad
    ("G", 5),  # gradient there
    ("D", 5),  # search direction
    ("GP", 5),  # the projected gradient the direction was built from
    ("LO", 5),  # box, rad
    ("HI", 5),
    ("JAC", 5 * 4),  # dgamma_j/dtheta_k at S_JAC + 4 k + j
    ("B2", 4),  # d2Phi/dgamma_j^2
    ("F", 1),  # Phi
    ("GP_SQ", 1),  # preconditioned |gp|^2 of the last direction
    ("T", 1),  # step of the pending trial
    ("SLOPE", 1),  # dPhi/dt along the direction at t = 0
    ("START", 1),  # 1: the pending trial is the lane's start point
    ("STEEP", 1),  # 1: the direction is steepest descent
    ("BACKTRACKS", 1),
    ("ITERATIONS", 1),
    ("DONE", 1),
    ("EVALUATED", _R["SIZE"] - _R["B2"]),  # the evaluator's results for the trial, rows R_B2.. of its scratch
)
_S = field_offsets(STATE_FIELDS)

M_THETA0 = _M["THETA0"]
M_U0 = _M["U0"]
M_N = _M["N"]
M_S = _M["S"]
M_FORCE = _M["FORCE"]
M_MOMENT = _M["MOMENT"]
M_SIZE = _M["SIZE"]

C_GNOM = _C["GNOM"]
C_KSTAB = _C["KSTAB"]
C_KCLEAR = _C["KCLEAR"]
C_TNOM = _C["TNOM"]
C_STEP = _C["STEP"]
C_JLO = _C["JLO"]
C_JHI = _C["JHI"]
C_PRE = _C["PRE"]
C_ACTIVE = _C["ACTIVE"]
C_MAXIT = _C["MAXIT"]
C_GTOL = _C["GTOL"]
C_SIZE = _C["SIZE"]

W_X = _W["X"]
W_Z = _W["Z"]
W_DPSI = _W["DPSI"]
W_DDELTA = _W["DDELTA"]
W_NY = _W["NY"]
W_INV_VLEN = _W["INV_VLEN"]
W_CONTACT = _W["CONTACT"]
W_SIZE = _W["SIZE"]

R_TRIG = _R["TRIG"]
R_WHEEL = _R["WHEEL"]
R_COM = _R["COM"]
R_BCOM = _R["BCOM"]
R_DCOM = _R["DCOM"]
R_ATAN_COS = _R["ATAN_COS"]
R_ATAN_SIN = _R["ATAN_SIN"]
R_DPHI = _R["DPHI"]
R_B2 = _R["B2"]
R_PHI = _R["PHI"]
R_GRAD = _R["GRAD"]
R_JAC = _R["JAC"]
R_SIZE = _R["SIZE"]

S_TRIAL = _S["TRIAL"]
S_X = _S["X"]
S_G = _S["G"]
S_D = _S["D"]
S_GP = _S["GP"]
S_LO = _S["LO"]
S_HI = _S["HI"]
S_JAC = _S["JAC"]
S_B2 = _S["B2"]
S_F = _S["F"]
S_GP_SQ = _S["GP_SQ"]
S_T = _S["T"]
S_SLOPE = _S["SLOPE"]
S_START = _S["START"]
S_STEEP = _S["STEEP"]
S_BACKTRACKS = _S["BACKTRACKS"]
S_ITERATIONS = _S["ITERATIONS"]
S_DONE = _S["DONE"]
S_EVALUATED = _S["EVALUATED"]
S_SIZE = _S["SIZE"]

LAYOUTS = {"M": MODEL_FIELDS, "C": CONSTANT_FIELDS, "W": WHEEL_FIELDS, "R": SCRATCH_FIELDS, "S": STATE_FIELDS}
"""Each layout's table by the prefix of its constants, for checking that every field is exported."""
