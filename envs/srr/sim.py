"""A batch of Sample Return Rovers, each on its own terrain: the quasi-static step of thesis §2.6.

:class:`RoverSim` owns the physical state of ``N`` rovers and steps them together in compiled
loops: place a rover on a terrain, move its joints toward targets under their rate limits,
drive it 10 cm, settle it with the passive differential (:mod:`envs.srr.settle`), compute its
force–angle stability angles (:mod:`envs.srr.stability`), sample the terrain ahead and name
its failure, if any. The single env is a thin MDP over ``RoverSim(N=1)`` and the native vector
env over ``RoverSim(N)``: both run this code, so they agree bit for bit.

This module never imports gymnasium.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numba import njit

from rough_terrain_gym.envs.srr.rover import N_JOINTS, RoverParams
from rough_terrain_gym.envs.srr.settle import STATUS_OK, STATUS_WHEEL_LIFTED, belly_points, settle_kernel
from rough_terrain_gym.envs.srr.stability import stability_angles_kernel
from rough_terrain_gym.envs.srr.terrain import Heightmap, terrain_height

LOOKAHEAD_AHEAD = (0.3, 0.4, 0.5, 0.6, 0.7)
"""Distances ahead of the pivot midpoint of the terrain samples, in m (the front wheels touch
about 0.26 m ahead)."""
LOOKAHEAD_LATERAL = (1.0, 0.0, -1.0)
"""Lateral positions of the terrain samples, in units of the wheel half-width (left, centre, right)."""
N_LOOKAHEAD = len(LOOKAHEAD_AHEAD) * len(LOOKAHEAD_LATERAL)
LOOKAHEAD_LIMIT = 1.0
"""Terrain samples are clipped to +-this, in m, relative to the mean contact height."""

START_HEIGHT = 0.35
"""Newton's first guess of the pivot midpoint's height above the ground under it, in m. The
settled pose does not depend on it (Newton converges to the same contacts from 0.35 m or
:func:`settle_on_terrain`'s 0.3835 m); it is kept so that every episode settles exactly as
SRRReconfig-v0 always has."""

NO_FAILURE, TIPOVER, WHEEL_LIFTED, BODY_CONTACT, NUMERICAL = range(5)
FAILURE_NAMES: tuple[str | None, ...] = (None, "tipover", "wheel_lifted", "body_contact", "numerical")
"""``FAILURE_NAMES[code]``: the name of each failure code of :attr:`RoverSim.failure`."""

MAX_ROVERS = 1 << 16
"""Most rovers in one batch: each holds its own terrain (0.73 MB for the default 10 m map)."""


@njit(cache=True)
def _ground(heights, offset, rows, cols, i):
    """Rover ``i``'s heightmap, a (rows, cols) view into the flat buffer."""
    return heights[offset[i] : offset[i] + rows[i] * cols[i]].reshape((rows[i], cols[i]))


@njit(cache=True)
def _finite(v):
    for k in range(v.size):
        if not math.isfinite(v[k]):
            return False
    return True


@njit(cache=True)
def _nan_to_num(v):
    """numpy's ``nan_to_num`` in place: a non-finite pose must not reach the next observation."""
    big = 1.7976931348623157e308
    for k in range(v.size):
        if v[k] != v[k]:
            v[k] = 0.0
        elif v[k] == math.inf:
            v[k] = big
        elif v[k] == -math.inf:
            v[k] = -big


@njit(cache=True)
def _lookahead(heights, x0, y0, inv_res, px, py, heading, half_width, ref, out):
    ch = math.cos(heading)
    sh = math.sin(heading)
    k = 0
    for d in LOOKAHEAD_AHEAD:
        for s in LOOKAHEAD_LATERAL:
            lat = s * half_width
            h = terrain_height(heights, x0, y0, inv_res, px + d * ch - lat * sh, py + d * sh + lat * ch) - ref
            out[k] = min(max(h, -LOOKAHEAD_LIMIT), LOOKAHEAD_LIMIT)
            k += 1


@njit(cache=True)
def _move_kernel(rovers, targets, commanded, max_step, joints, move, x, y, heading, step_length):
    """Each listed rover's commanded joints toward their targets by at most ``max_step``, then forward."""
    for k in range(rovers.size):
        i = rovers[k]
        for j in range(joints.shape[1]):
            if commanded[j]:
                m = min(max(targets[k, j] - joints[i, j], -max_step[j]), max_step[j])
                joints[i, j] += m
                move[i, j] = m
            else:
                move[i, j] = 0.0
        x[i] += step_length * math.cos(heading[i])
        y[i] += step_length * math.sin(heading[i])


@njit(cache=True)
def _settle_kernel(
    rovers,
    p,
    heights,
    offset,
    rows,
    cols,
    x0,
    y0,
    inv_res,
    x,
    y,
    heading,
    joints,
    pose,
    delta_limit,
    belly,
    force,
    moment,
    half_width,
    contacts,
    centres,
    com,
    rot,
    angles,
    gamma,
    lifted,
    failure,
    lookahead,
):
    """Settle each listed rover, then its stability angles, failure and terrain samples ahead."""
    for k in range(rovers.size):
        i = rovers[k]
        ground = _ground(heights, offset, rows, cols, i)
        status, lift, belly_hit = settle_kernel(
            p,
            (ground, x0[i], y0[i], inv_res[i]),
            x[i],
            y[i],
            heading[i],
            joints[i],
            pose[i],
            delta_limit,
            belly,
            contacts[i],
            centres[i],
            com[i],
            rot[i],
            angles[i],
        )
        lifted[i] = lift
        stability_angles_kernel(contacts[i], com[i], force, moment, gamma[i])
        gmin = gamma[i, 0]
        for j in range(1, 4):
            gmin = min(gmin, gamma[i, j])
        if not (_finite(pose[i]) and _finite(gamma[i])):
            _nan_to_num(pose[i])
            _nan_to_num(gamma[i])
            failure[i] = NUMERICAL
        elif status == STATUS_OK and gmin <= 0.0:
            failure[i] = TIPOVER
        elif status == STATUS_WHEEL_LIFTED:
            failure[i] = WHEEL_LIFTED
        elif status != STATUS_OK:
            failure[i] = NUMERICAL
        elif belly_hit:
            failure[i] = BODY_CONTACT
        else:
            failure[i] = NO_FAILURE
        ref = (contacts[i, 0, 2] + contacts[i, 1, 2] + contacts[i, 2, 2] + contacts[i, 3, 2]) / 4.0
        _lookahead(ground, x0[i], y0[i], inv_res[i], x[i], y[i], heading[i], half_width, ref, lookahead[i])


@njit(cache=True)
def _valid_indices(idx, n):
    """Whether every index lies in [0, n) and none repeats."""
    seen = np.zeros(n, dtype=np.bool_)
    for i in idx:
        if i < 0 or i >= n or seen[i]:
            return False
        seen[i] = True
    return True


def _as_rovers(rovers: Any, n: int) -> np.ndarray:
    """``rovers`` (None for all) as an int64 index array of distinct rovers in ``[0, n)``."""
    if rovers is None:
        return np.arange(n, dtype=np.int64)
    idx = rovers if isinstance(rovers, np.ndarray) else np.asarray(rovers)
    if idx.ndim != 1 or (idx.dtype.kind not in "iu" and idx.size):
        raise ValueError(f"rovers must be a 1-D sequence of integer indices, got {rovers!r}")
    idx = idx.astype(np.int64, copy=False)
    if not _valid_indices(idx, n):
        raise ValueError(f"rover indices must be distinct and lie in [0, {n}), got {rovers!r}")
    return idx


class RoverSim:
    """``num_rovers`` SRRs, each on its own terrain, stepped together in compiled loops.

    Every array attribute has the rovers on its first axis (shape ``(N, ...)``, SI units, world
    frame unless named otherwise) and is the simulation's own state: read it, do not write it.

    :ivar x, y, heading: shape (N,): plan position of the pivot midpoint (m) and heading (rad).
    :ivar joints: shape (N, 5): psi_l, psi_r, arm yaw, arm shoulder, arm elbow, rad.
    :ivar pose: shape (N, 4): settled body height (m), roll, pitch and differential angle (rad).
    :ivar contacts, wheel_centres: shape (N, 4, 3), m (wheels FL, FR, RR, RL).
    :ivar com: shape (N, 3), m. :ivar rotation: shape (N, 3, 3), body to world.
    :ivar contact_angles: shape (N, 4), rad. :ivar stability_angles: shape (N, 4), rad (eq 2).
    :ivar lifted_wheel: shape (N,), int: the wheel off the ground, or -1.
    :ivar failure: shape (N,), int: a code of :data:`FAILURE_NAMES` (0: none).
    :ivar lookahead: shape (N, 15): terrain heights ahead (:data:`LOOKAHEAD_AHEAD` by
        :data:`LOOKAHEAD_LATERAL`) above the mean contact height, clipped to +-1 m.
    :ivar move: shape (N, 5): each joint's change in the last step, rad.
    """

    def __init__(
        self,
        params: RoverParams,
        num_rovers: int,
        *,
        max_step: np.ndarray,
        step_length: float,
        force: np.ndarray,
        moment: np.ndarray,
    ) -> None:
        """
        :param params: the rover.
        :param num_rovers: N, in ``[1, MAX_ROVERS]``.
        :param max_step: shape (5,): each joint's largest change per step, rad (its rate limit
            times the step's duration), positive.
        :param step_length: distance driven per step, m, positive.
        :param force: shape (3,): the net external force on the CoM, weight included, N.
        :param moment: shape (3,): the external moment about the CoM, N m.
        """
        if isinstance(num_rovers, bool) or not isinstance(num_rovers, (int, np.integer)):
            raise ValueError(f"num_rovers must be an int, got {num_rovers!r}")
        if not 1 <= num_rovers <= MAX_ROVERS:
            raise ValueError(f"num_rovers must lie in [1, {MAX_ROVERS}], got {num_rovers}")
        max_step = np.array(max_step, dtype=np.float64)
        if max_step.shape != (N_JOINTS,) or not np.all(np.isfinite(max_step)) or np.any(max_step <= 0.0):
            raise ValueError(f"max_step must be 5 positive finite angles, got {max_step!r}")
        if not (math.isfinite(step_length) and step_length > 0.0):
            raise ValueError(f"step_length must be a positive distance, got {step_length!r}")
        for name, vec in (("force", force), ("moment", moment)):
            v = np.asarray(vec, dtype=np.float64)
            if v.shape != (3,) or not np.all(np.isfinite(v)):
                raise ValueError(f"{name} must be 3 finite numbers, got {vec!r}")
        n = int(num_rovers)
        self.params = params
        self.num_rovers = n
        self.max_step = max_step
        self.step_length = float(step_length)
        self.force = np.array(force, dtype=np.float64)
        self.moment = np.array(moment, dtype=np.float64)
        self._p = params.as_array()
        self._belly = belly_points(params)
        self._delta_limit = math.radians(params.differential_limit_deg)

        self.x = np.zeros(n)
        self.y = np.zeros(n)
        self.heading = np.zeros(n)
        self.joints = np.tile(params.joint_nominal, (n, 1))
        self.pose = np.zeros((n, 4))
        self.contacts = np.zeros((n, 4, 3))
        self.wheel_centres = np.zeros((n, 4, 3))
        self.com = np.zeros((n, 3))
        self.rotation = np.tile(np.eye(3), (n, 1, 1))
        self.contact_angles = np.zeros((n, 4))
        self.stability_angles = np.zeros((n, 4))
        self.lifted_wheel = np.full(n, -1, dtype=np.int64)
        self.failure = np.zeros(n, dtype=np.int64)
        self.lookahead = np.zeros((n, N_LOOKAHEAD))
        self.move = np.zeros((n, N_JOINTS))

        # Every rover's heightmap lives in one flat buffer, in a slot of ``_slot_cells`` cells, so
        # that the compiled loops take one array whatever the maps' sizes.
        self._placed = np.zeros(n, dtype=np.bool_)
        self.terrain_names: list[str | None] = [None] * n
        """Each rover's terrain's name (a spec that replays it), None before it is placed."""
        self._slot_cells = 0
        self._heights = np.zeros(0)
        self._offset = np.zeros(n, dtype=np.int64)
        self._rows = np.zeros(n, dtype=np.int64)
        self._cols = np.zeros(n, dtype=np.int64)
        self._x0 = np.zeros(n)
        self._y0 = np.zeros(n)
        self._inv_res = np.ones(n)
        self._resolution = np.ones(n)

    # ------------------------------------------------------------------ terrain
    def _store_terrain(self, i: int, terrain: Heightmap) -> None:
        h = terrain.heights
        if h.size > self._slot_cells:
            # Grow every slot to the new map's size; a batch of same-size maps grows once.
            old_cells, old = self._slot_cells, self._heights
            cells = max(h.size, 2 * old_cells) if old_cells else h.size
            self._heights = np.zeros(cells * self.num_rovers)
            for k in range(self.num_rovers):
                used = self._rows[k] * self._cols[k]
                if used:
                    self._heights[k * cells : k * cells + used] = old[k * old_cells : k * old_cells + used]
            self._slot_cells = cells
            self._offset[:] = np.arange(self.num_rovers) * cells
        start = self._offset[i]
        self._heights[start : start + h.size] = h.ravel()
        self._rows[i], self._cols[i] = h.shape
        self._x0[i] = terrain.x0
        self._y0[i] = terrain.y0
        self._inv_res[i] = 1.0 / terrain.resolution
        self._resolution[i] = terrain.resolution
        # Only the copy in the buffer is kept: a map is 0.73 MB, and a batch holds thousands.
        self.terrain_names[i] = terrain.name
        self._placed[i] = True

    def terrain(self, i: int) -> Heightmap:
        """Rover ``i``'s terrain, as a :class:`Heightmap` over the buffer's copy."""
        if self.terrain_names[i] is None:
            raise RuntimeError(f"rover {i} has not been placed on a terrain")
        heights, x0, y0, _inv = self.ground(i)
        return Heightmap(heights, x0, y0, float(self._resolution[i]), name=self.terrain_names[i])

    def ground(self, i: int) -> tuple[np.ndarray, float, float, float]:
        """Rover ``i``'s terrain as the compiled lookups take it: (heights, x0, y0, 1 / resolution)."""
        rows, cols = int(self._rows[i]), int(self._cols[i])
        start = int(self._offset[i])
        heights = self._heights[start : start + rows * cols].reshape(rows, cols)
        return heights, float(self._x0[i]), float(self._y0[i]), float(self._inv_res[i])

    # ------------------------------------------------------------------ stepping
    def place(self, rovers: Sequence[int] | np.ndarray, terrains: Sequence[Heightmap], joints: np.ndarray) -> None:
        """Put each listed rover at the path's start (x = y = heading = 0) on its terrain with
        ``joints`` (shape (k, 5), rad), and settle it; its failure code says whether it stands."""
        idx = _as_rovers(rovers, self.num_rovers)
        joints = np.asarray(joints, dtype=np.float64)
        if len(terrains) != idx.size or joints.shape != (idx.size, N_JOINTS):
            raise ValueError(
                f"place needs one terrain and 5 joints per rover: {idx.size} rovers, "
                f"{len(terrains)} terrains, joints of shape {joints.shape}"
            )
        if not np.all(np.isfinite(joints)):
            raise ValueError("place: joints must be finite")
        for k, i in enumerate(idx):
            self._store_terrain(int(i), terrains[k])
        self.x[idx] = 0.0
        self.y[idx] = 0.0
        self.heading[idx] = 0.0
        self.joints[idx] = joints
        self.move[idx] = 0.0
        for i in idx:
            heights, x0, y0, inv_res = self.ground(int(i))
            self.pose[i] = (terrain_height(heights, x0, y0, inv_res, 0.0, 0.0) + START_HEIGHT, 0.0, 0.0, 0.0)
        self._settle(idx)

    def step(
        self, targets: np.ndarray, commanded: np.ndarray, rovers: Sequence[int] | np.ndarray | None = None
    ) -> None:
        """Move each listed rover's commanded joints toward ``targets`` (shape (k, 5), rad; one
        row per listed rover) within their rate limits, drive it one step and settle it.

        :param commanded: shape (5,), bool: the joints that follow their targets; the others hold.
        :param rovers: indices of the rovers to step (default all, in order).
        """
        idx = _as_rovers(rovers, self.num_rovers)
        targets = np.asarray(targets, dtype=np.float64)
        commanded = np.asarray(commanded, dtype=np.bool_)
        if targets.shape != (idx.size, N_JOINTS) or commanded.shape != (N_JOINTS,):
            raise ValueError(
                f"step needs targets of shape ({idx.size}, 5) and commanded of shape (5,), "
                f"got {targets.shape} and {commanded.shape}"
            )
        if not self._placed[idx].all():
            raise RuntimeError("place() every rover on a terrain before step()")
        state = (self.joints, self.move, self.x, self.y, self.heading)
        _move_kernel(idx, targets, commanded, self.max_step, *state, self.step_length)
        self._settle(idx)

    def _settle(self, idx: np.ndarray) -> None:
        _settle_kernel(
            idx,
            self._p,
            self._heights,
            self._offset,
            self._rows,
            self._cols,
            self._x0,
            self._y0,
            self._inv_res,
            self.x,
            self.y,
            self.heading,
            self.joints,
            self.pose,
            self._delta_limit,
            self._belly,
            self.force,
            self.moment,
            self.params.half_width,
            self.contacts,
            self.wheel_centres,
            self.com,
            self.rotation,
            self.contact_angles,
            self.stability_angles,
            self.lifted_wheel,
            self.failure,
            self.lookahead,
        )

    def failure_name(self, i: int) -> str | None:
        """Rover ``i``'s failure in the last step: None, or a name of :data:`FAILURE_NAMES`."""
        return FAILURE_NAMES[int(self.failure[i])]

    def rover_pose(self, i: int) -> dict[str, Any]:
        """Rover ``i``'s settled pose (world frame), copied: for renderers, planners and tests."""
        lifted = int(self.lifted_wheel[i])
        return {
            "position": np.array([self.x[i], self.y[i], self.pose[i, 0]]),
            "rotation": self.rotation[i].copy(),
            "contacts": self.contacts[i].copy(),
            "wheel_centres": self.wheel_centres[i].copy(),
            "com": self.com[i].copy(),
            "joints": self.joints[i].copy(),
            "stability_angles": self.stability_angles[i].copy(),
            "delta": float(self.pose[i, 3]),
            "lifted_wheel": None if lifted < 0 else lifted,
        }
