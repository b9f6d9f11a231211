"""``SRRReconfig-v0``: the Sample Return Rover reconfiguring its pose over rough 3D terrain."""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numba import njit

from rough_terrain_gym.envs.common import OwnsRenderer, checked_action, ended_episode_error
from rough_terrain_gym.envs.params import checked_number
from rough_terrain_gym.envs.srr.index import stability_terms
from rough_terrain_gym.envs.srr.rover import JOINT_NAMES, MODES, NORMALIZATIONS, RoverParams
from rough_terrain_gym.envs.srr.sim import (
    LOOKAHEAD_LIMIT,
    N_LOOKAHEAD,
    RoverSim,
)
from rough_terrain_gym.envs.srr.stability import normalizing_angles
from rough_terrain_gym.envs.srr.terrain import TEST_SEEDS, TRAIN_SEEDS, Heightmap, make_terrain

OBS_SIZE = 3 + 5 + 4 + 4 + N_LOOKAHEAD

# Observation layout (see the class docstring).
OBS_ROLL, OBS_PITCH, OBS_DELTA = 0, 1, 2
OBS_JOINTS = slice(3, 8)
OBS_CONTACT_ANGLES = slice(8, 12)
OBS_STABILITY = slice(12, 16)
OBS_LOOKAHEAD = slice(16, OBS_SIZE)
_OBS_JOINTS_AT, _OBS_ANGLES_AT, _OBS_STABILITY_AT, _OBS_LOOKAHEAD_AT = 3, 8, 12, 16  # the slices' starts, for numba

MAX_EXTERNAL_LOAD = 1e4
"""Largest component of ``manipulation_force`` (N) and ``manipulation_moment`` (N m): about a
hundred times the rover's weight, far past any tipover, and far from float overflow."""

HEIGHT_OBS_LIMIT = LOOKAHEAD_LIMIT
"""Terrain samples are clipped to +-this, in m, relative to the mean contact height."""

REWARD_TERMS = ("alive", "stability", "clearance", "effort", "failure")
"""The reward's terms, in the order they are summed and in which ``reward_terms_kernel`` writes them."""


def joint_centre_and_half_range(params: RoverParams) -> tuple[np.ndarray, np.ndarray]:
    """The affine map from normalized actions to joint targets: ``target = centre + a * half``, rad."""
    lo, hi = params.joint_lower, params.joint_upper
    return 0.5 * (lo + hi), 0.5 * (hi - lo)


def joints_to_action(params: RoverParams, mode: str, joints: np.ndarray) -> np.ndarray:
    """The action that commands ``joints`` (shape (..., 5), rad) in ``mode``, float32 in [-1, 1]."""
    centre, half = joint_centre_and_half_range(params)
    idx = list(MODES[mode])
    action = (np.asarray(joints)[..., idx] - centre[idx]) / half[idx]
    return np.clip(action, -1.0, 1.0).astype(np.float32)


@njit(cache=True)
def observation_kernel(rovers, pose, joints, contact_angles, stability_angles, lookahead, low, high, out):
    """Each listed rover's observation (the class docstring's table), clipped to the space, as float32,
    into its row of ``out``."""
    for k in range(rovers.size):
        i = rovers[k]
        row = np.empty(OBS_SIZE)
        row[OBS_ROLL] = pose[i, 1]
        row[OBS_PITCH] = pose[i, 2]
        row[OBS_DELTA] = pose[i, 3]
        for j in range(5):
            row[_OBS_JOINTS_AT + j] = joints[i, j]
        for j in range(4):
            row[_OBS_ANGLES_AT + j] = contact_angles[i, j]
            row[_OBS_STABILITY_AT + j] = stability_angles[i, j]
        for j in range(N_LOOKAHEAD):
            row[_OBS_LOOKAHEAD_AT + j] = lookahead[i, j]
        for j in range(OBS_SIZE):
            out[i, j] = np.float32(min(max(row[j], np.float64(low[j])), np.float64(high[j])))


@njit(cache=True)
def reward_terms_kernel(
    rovers, failure, gamma, gamma_nom, k_stab, cap, joints, theta_nom, k_clear, move, max_step, active, weights, out
):
    """Each listed rover's reward terms in :data:`REWARD_TERMS` order, and their sum in column 5, into
    its row of ``out``.

    ``weights`` = (alive bonus, effort weight, failure penalty); a failed rover earns no bonus.
    """
    for k in range(rovers.size):
        i = rovers[k]
        failed = failure[i] != 0
        clearance = 0.0
        for j in range(5):
            dev = joints[i, j] - theta_nom[j]
            clearance += k_clear[j] * (dev * dev)
        effort = 0.0
        for j in active:
            m = move[i, j] / max_step[j]
            effort += m * m
        out[i, 0] = 0.0 if failed else weights[0]
        out[i, 1] = -stability_terms(gamma[i], gamma_nom, k_stab, cap)
        out[i, 2] = -clearance
        out[i, 3] = -weights[1] * effort
        out[i, 4] = -weights[2] if failed else 0.0
        out[i, 5] = 0.0 + out[i, 0] + out[i, 1] + out[i, 2] + out[i, 3] + out[i, 4]


RANDOM_TERRAINS = ("random", "reversals")
"""Terrain specs drawn anew at each reset: a rough field, or cross-slope reversals."""


def _is_random(spec: Any) -> bool:
    """Whether a terrain spec asks for a random terrain at each reset."""
    return isinstance(spec, str) and spec in RANDOM_TERRAINS


class SRRReconfigEnv(OwnsRenderer, gym.Env):
    """
    ## Description

    JPL's Sample Return Rover (thesis Chapter 2) drives a straight 10 m path over rough 3D
    terrain at its field speed of 6 cm/s and reconfigures every 10 cm (§2.6, §2.8). Each step
    the agent sets targets for the two active shoulder joints, the three manipulator joints, or
    both; the rover moves toward them under joint rate limits, drives 10 cm, and settles on the
    terrain with its passive differential so that all four wheels touch. The aim is the
    thesis's: keep the Papadopoulos–Rey force–angle stability margin high (§2.4) while keeping
    ground clearance (joints near nominal). Dynamics are quasi-static, as in the thesis: at
    6 cm/s inertial effects are negligible (§2.6).

    ## Action Space

    ``Box(-1, 1, (n,), float32)``, ``n`` = 2, 3 or 5 by ``reconfigure``. Action ``a`` sets the
    target ``centre + a * half_range`` of each commanded joint over its limits; each joint then
    moves toward its target by at most its rate limit times the step's duration (1.67 s).

    | Num | Action (``reconfigure="both"``) | Min | Max | Maps to (deg) |
    |-----|---------------------------------|-----|-----|---------------|
    | 0 | left shoulder psi_l target | -1 | 1 | 22.5 to 112.5 |
    | 1 | right shoulder psi_r target | -1 | 1 | 22.5 to 112.5 |
    | 2 | arm base yaw target (clockwise from above) | -1 | 1 | -180 to 180 |
    | 3 | arm shoulder target | -1 | 1 | 12.15 to 102.15 |
    | 4 | arm elbow target | -1 | 1 | 0 to 180 |

    ``"shoulders"`` keeps rows 0–1, ``"arm"`` rows 2–4; the other joints hold their nominal values.
    :class:`~rough_terrain_gym.envs.srr.wrappers.JointDeltaAction` gives the same MDP with actions
    that move the joints instead (``a`` rate steps from where they are), which a learned
    policy finds easier to hold steady.
    The arm's angles are Appendix B's ``eta`` (:mod:`envs.srr.rover`): the upper arm's
    elevation is the shoulder angle less 12.15 deg (horizontal to vertical), the elbow is 90 deg
    when the arm is straight, and the nominal (0, 90, 90) deg points the arm forward, 77.85 deg up.

    ## Observation Space

    ``Box(float32, (31,))``; angles in rad, heights in m.

    | Num | Observation | Min | Max | Unit |
    |-----|-------------|-----|-----|------|
    | 0 | body roll (left side up positive) | -pi | pi | rad |
    | 1 | body pitch (nose up positive) | -pi | pi | rad |
    | 2 | differential angle delta | -pi | pi | rad |
    | 3–7 | joints: psi_l, psi_r, arm yaw, arm shoulder, arm elbow | -pi | pi | rad |
    | 8–11 | wheel–ground contact angles (FL, FR, RR, RL) | -pi | pi | rad |
    | 12–15 | stability angles gamma_1..4 (axes FL-FR, FR-RR, RR-RL, RL-FL) | -pi | pi | rad |
    | 16–30 | terrain 0.3, 0.4, ..., 0.7 m ahead, left/centre/right, above mean contact | -1 | 1 | m |

    ## Rewards

    ``reward = alive + stability + clearance + effort + failure``, each term in ``info``
    as ``reward_<name>``:

    * ``stability = -sum_j K_j / g(gamma_j / gamma'_j)``: eq 12's stability terms, each angle
      divided by ``gamma'_j`` (by default its value in the level nominal pose, what Appendix B's
      ``theta_k_nom`` stand for; ``normalization="appendix_b"`` takes Appendix B's hard-coded
      constants instead), with the barrier continuation ``g`` of :mod:`envs.srr.index` (each
      term capped at ``STABILITY_TERM_CAP``);
    * ``clearance = -sum_i K_i (theta_i - theta'_i)^2``: eq 12's clearance terms;
    * ``effort = -EFFORT_WEIGHT * sum_i (dtheta_i / rate_i)^2``: joint motion per step,
      normalized by the rate limits;
    * ``alive = ALIVE_BONUS`` on every step that does not fail;
    * ``failure = -FAILURE_PENALTY`` on the step that tips over or loses contact.

    So ``alive - reward`` is the thesis's index Phi plus effort, and a policy that minimizes
    Phi greedily (the CG reference policy) maximizes the step reward.

    Bounds, per step: ``stability`` in ``[-STABILITY_TERM_CAP * sum_j K_j, 0]``; ``clearance``
    in ``[-sum_i K_i * d_i^2, 0]``, ``d_i`` the widest deviation from nominal that joint ``i``'s
    limits allow; ``effort`` in ``[-EFFORT_WEIGHT * n, 0]`` for ``n`` commanded joints; ``alive``
    0 or ``ALIVE_BONUS``; ``failure`` 0 or ``-FAILURE_PENALTY``.

    ## Starting State

    The rover stands at the start of the path (x = 0, y = 0, heading 0) with every joint at
    its nominal value plus uniform noise of +-1 deg, settled on a terrain drawn from
    ``np_random`` (random terrains take their seed from the ``terrain_split`` range).

    ## Episode End

    * Termination: tipover (the minimum stability angle is <= 0), lost contact (a wheel off
      the ground: four contacts would need more differential travel than it has), the belly
      touching the terrain, or a settle that failed to converge. ``info["failure"]`` names it:
      ``"tipover"``, ``"wheel_lifted"``, ``"body_contact"`` or ``"numerical"``.
    * Truncation: the registered time limit, 100 steps (the 10 m path). The env itself never
      truncates.
    * After termination, ``step()`` raises RuntimeError until ``reset()``: a tipped rover
      must not carry on.

    ## Arguments

    | Parameter | Type | Default | Description |
    |-----------|------|---------|-------------|
    | ``reconfigure`` | str | ``"both"`` | ``"shoulders"``, ``"arm"`` or ``"both"``: the joints the action commands |
    | ``terrain`` | str, dict or Heightmap | ``"random"`` | ``"random"``, ``"reversals"``, a scenario or a replay spec |
    | ``difficulty`` | float | 0.7 | difficulty of random terrains, 0 to 1 |
    | ``terrain_split`` | str | ``"train"`` | seed range of random terrains: ``"train"`` or held-out ``"test"`` |
    | ``rover`` | dict or None | None | overrides of ``configs/srr_rover.yml`` values |
    | ``manipulation_force`` | 3 floats or None | None | external force, world frame, N (eq 8), each within +-1e4 |
    | ``manipulation_moment`` | 3 floats or None | None | moment about the CoM, N m (eqs 9–10), each within +-1e4 |
    | ``shoulder_rate_deg_s`` | float | 6.0 | shoulder rate limit, deg/s (10 deg per 10 cm step), in [1e-6, 216] |
    | ``arm_rate_deg_s`` | float | 12.0 | manipulator rate limit, deg/s (20 deg per step), in [1e-6, 216] |
    | ``normalization`` | str | ``"nominal"`` | eq 12's gamma'_j: ``"nominal"`` or ``"appendix_b"`` (see Rewards) |
    | ``render_mode`` | str or None | None | ``"rgb_array"`` or ``"human"`` |

    ``terrain`` is ``"random"`` (a seeded rough field drawn at each reset), ``"reversals"``
    (a seeded path of cross-slope reversals drawn at each reset:
    :func:`~rough_terrain_gym.envs.srr.terrain.cross_slope_reversals`), a scenario
    (``"flat"``, ``"hillside"``, ``"ditch_hill"``, ``"forward_descent"``), a replay spec
    ``"random:SEED[:DIFFICULTY]"``, ``{"seed": s, "difficulty": d}`` or ``"reversals:SEED"``,
    or a ``Heightmap``.

    The task where sequence matters (issue 14) is ``terrain="reversals"`` with the joints at a
    quarter of their rates, ``shoulder_rate_deg_s=1.5, arm_rate_deg_s=3.0``: the cross-slope
    flips between +-35 deg over 0.3 m, faster than the joints can follow, so the rover must
    start swinging before a flip, which the observation's terrain lookahead (0.3-0.7 m) shows.
    There the CG policy keeps under a degree of margin where a lookahead search keeps several
    (``scripts/srr-sequence-gap.py``).
    ``reset(options={"terrain": ...})`` takes the same forms; ``info["terrain"]`` holds the spec
    that replays the current terrain.

    Numbers are Python's or numpy's (not bools).

    ## Version History

    * v0: initial release. Revised without a new version, since no valid run changes: stepping
      an ended episode raises, and out-of-range loads and rates are refused (rates below
      1e-6 deg/s too: a joint that slow is locked, and a subnormal rate's step was zero).
    * ``terrain="reversals"`` added without a new version: no earlier valid run changes.
    * The id is ``rough_terrain_gym:SRRReconfig-v0``, formerly ``envs:SRRReconfig-v0``:
      the package installs one import name, and the id carries it, so that ``gym.make``
      imports it in any process.
    * v0, revised with a change to valid runs (2026-12-18, before any published result): the
      arm is Appendix B's (its angles ``eta``, so the shoulder maps to 12.15–102.15 deg and the
      elbow to 0–180 deg; its links and mass), and ``normalization`` was added. Runs on the
      earlier arm do not replay: the shipped model was retrained and ``srr-test-v0``'s replay
      fingerprints re-recorded (its terrains are unchanged). A further change of this kind
      gets a new version.
    * The native vector env (``gym.make_vec``, ``vector_entry_point``) is this env exactly:
      no valid run changes.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 10}

    STEP_LENGTH = 0.10
    """Distance driven between reconfigurations, in m (§2.8)."""
    SPEED = 0.06
    """Driving speed, in m/s (§2.6: operator-limited to 6 cm/s in rough terrain)."""
    ALIVE_BONUS = 8.0
    """Reward per surviving step: twice the index's stability terms in the nominal pose on flat ground."""
    FAILURE_PENALTY = 100.0
    """Reward lost on the step that fails."""
    EFFORT_WEIGHT = 0.1
    """Weight of the normalized joint-motion term."""
    STABILITY_TERM_CAP = 100.0
    """Largest value of one axis's K_j / g(gamma_j / gamma'_j) term."""
    START_NOISE_DEG = 1.0
    """Half-width of the uniform noise on the starting joints, in deg."""

    def __init__(
        self,
        reconfigure: str = "both",
        terrain: str | dict | Heightmap = "random",
        difficulty: float = 0.7,
        terrain_split: str = "train",
        rover: dict | None = None,
        manipulation_force: Any = None,
        manipulation_moment: Any = None,
        shoulder_rate_deg_s: float = 6.0,
        arm_rate_deg_s: float = 12.0,
        normalization: str = "nominal",
        render_mode: str | None = None,
    ) -> None:
        if reconfigure not in MODES:
            raise ValueError(f"reconfigure must be one of {sorted(MODES)}, got {reconfigure!r}")
        if terrain_split not in ("train", "test"):
            raise ValueError(f"terrain_split must be 'train' or 'test', got {terrain_split!r}")
        difficulty = checked_number("difficulty", difficulty, 0.0, 1.0)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}")
        # A joint may sweep its whole range in one step at most (360 deg in 1.67 s): faster
        # is no rate limit, and 1e300 deg/s would overflow the effort term. At the slow end,
        # 1e-6 deg/s is already a locked joint, and a subnormal rate rounds its step to zero.
        rate = {"unit": "deg/s"}
        shoulder_rate_deg_s = checked_number("shoulder_rate_deg_s", shoulder_rate_deg_s, 1e-6, 216.0, **rate)
        arm_rate_deg_s = checked_number("arm_rate_deg_s", arm_rate_deg_s, 1e-6, 216.0, **rate)
        if normalization not in NORMALIZATIONS:
            raise ValueError(f"normalization must be one of {list(NORMALIZATIONS)}, got {normalization!r}")
        if rover is not None and not isinstance(rover, dict):
            raise ValueError(f"rover must be a dict of parameter overrides or None, got {rover!r}")
        self.params = RoverParams.from_yaml() if not rover else RoverParams.from_yaml().replace(**rover)
        self.reconfigure = reconfigure
        self.terrain_spec = terrain
        self.difficulty = float(difficulty)
        self.terrain_split = terrain_split
        if not _is_random(terrain):
            make_terrain(terrain, self.difficulty)  # fail now, not at the first reset
        self.force = np.array([0.0, 0.0, -self.params.weight]) + self._vector("manipulation_force", manipulation_force)
        self.moment = self._vector("manipulation_moment", manipulation_moment)
        self.render_mode = render_mode

        self.active = np.array(MODES[reconfigure], dtype=np.int64)
        self._commanded = np.zeros(5, dtype=np.bool_)
        self._commanded[self.active] = True
        dt = self.STEP_LENGTH / self.SPEED
        self.max_step = np.radians([shoulder_rate_deg_s] * 2 + [arm_rate_deg_s] * 3) * dt
        self._centre, self._half = joint_centre_and_half_range(self.params)
        self.normalization = normalization
        self._gamma_nom = normalizing_angles(self.params, normalization)
        self._k_stab = np.asarray(self.params.stability_weights, dtype=np.float64)
        self._k_clear = np.asarray(self.params.clearance_weights, dtype=np.float64)
        self._theta_nom = np.asarray(self.params.joint_nominal, dtype=np.float64)
        self._weights = np.array([self.ALIVE_BONUS, self.EFFORT_WEIGHT, self.FAILURE_PENALTY])
        self.sim = RoverSim(
            self.params, 1, max_step=self.max_step, step_length=self.STEP_LENGTH, force=self.force, moment=self.moment
        )

        self.action_space = spaces.Box(-1.0, 1.0, shape=(len(self.active),), dtype=np.float32)
        low = np.full(OBS_SIZE, -np.pi, dtype=np.float32)
        high = np.full(OBS_SIZE, np.pi, dtype=np.float32)
        low[OBS_LOOKAHEAD] = -HEIGHT_OBS_LIMIT
        high[OBS_LOOKAHEAD] = HEIGHT_OBS_LIMIT
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self._obs_low = low
        self._obs_high = high

        self.terrain: Heightmap | None = None
        self.steps = 0
        self._rover = np.zeros(1, dtype=np.int64)
        self._obs = np.empty((1, OBS_SIZE), dtype=np.float32)
        self._terms = np.empty((1, len(REWARD_TERMS) + 1))
        self._renderer = None

    @staticmethod
    def _vector(name: str, value: Any) -> np.ndarray:
        if value is None:
            return np.zeros(3)
        try:
            v = np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"{name} must be 3 numbers, got {value!r}") from None
        if v.shape != (3,) or not np.all(np.isfinite(v)) or np.abs(v).max() > MAX_EXTERNAL_LOAD:
            raise ValueError(f"{name} must be 3 finite numbers within +-{MAX_EXTERNAL_LOAD:g}, got {value!r}")
        return v

    # ------------------------------------------------------------------ the rover's state
    @property
    def x(self) -> float:
        """Distance driven along the path, m."""
        return float(self.sim.x[0])

    @property
    def y(self) -> float:
        return float(self.sim.y[0])

    @property
    def heading(self) -> float:
        return float(self.sim.heading[0])

    @property
    def joints(self) -> np.ndarray:
        """The joints (psi_l, psi_r, arm yaw, shoulder, elbow), rad: a read-only view of the sim's."""
        view = self.sim.joints[0].view()
        view.flags.writeable = False
        return view

    # ------------------------------------------------------------------ gym API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        terrain, joints = self.draw_start(self.np_random, options)
        self.terrain = terrain
        self.sim.place(self._rover, [terrain], joints[None])
        self.steps = 0
        # A failing start is reported by the first step, not refused: a vector env's autoreset
        # would otherwise have no way forward.
        self._ended = None
        self._refresh()
        info = self._info(self.sim.failure_name(0), np.zeros(len(REWARD_TERMS)))
        if self.render_mode == "human":
            self.render()
        return self._obs[0].copy(), info

    def draw_start(self, rng: np.random.Generator, options: dict | None) -> tuple[Heightmap, np.ndarray]:
        """An episode's terrain and starting joints (shape (5,), rad), drawn from ``rng``.

        The draws are the episode's only randomness, in this order: the random terrain's seed
        (when the spec is ``"random"``), then the joints' start noise.
        """
        options = options or {}
        unknown = sorted(set(options) - {"terrain"})
        if unknown:
            raise ValueError(f"unknown reset option(s) {unknown}; SRRReconfig takes 'terrain'")
        spec = options.get("terrain", self.terrain_spec)
        if _is_random(spec):
            seeds = TRAIN_SEEDS if self.terrain_split == "train" else TEST_SEEDS
            seed = int(rng.integers(seeds.start, seeds.stop))
            spec = {"seed": seed, "difficulty": self.difficulty} if spec == "random" else f"reversals:{seed}"
        terrain = make_terrain(spec, self.difficulty)
        noise = np.radians(self.START_NOISE_DEG) * rng.uniform(-1.0, 1.0, size=5)
        joints = np.clip(self._theta_nom + noise, self.params.joint_lower, self.params.joint_upper)
        return terrain, joints

    def step(self, action):
        if self.terrain is None:
            raise RuntimeError("call reset() before step()")
        if self._ended is not None:
            raise ended_episode_error(self._ended)
        a = checked_action(action, self.action_space)
        targets = self.sim.joints.copy()
        targets[0, self.active] = self._centre[self.active] + a * self._half[self.active]
        self.sim.step(targets, self._commanded, self._rover)
        self.steps += 1
        failure = self.sim.failure_name(0)
        if failure is not None:
            self._ended = f"failure {failure!r}"
        self._refresh()
        reward = float(self._terms[0, -1])
        info = self._info(failure, self._terms[0, :-1])
        if self.render_mode == "human":
            self.render()
        # The time limit is the registry's TimeLimit wrapper's to report: never truncate here.
        return self._obs[0].copy(), reward, failure is not None, False, info

    # ------------------------------------------------------------------ MDP over the sim
    def observation(self) -> np.ndarray:
        """The observation of the current state (what the last ``reset`` or ``step`` returned)."""
        return self._obs[0].copy()

    def _refresh(self) -> None:
        """The observation and reward terms of the sim's current state, into ``_obs`` and ``_terms``."""
        s = self.sim
        observation_kernel(
            self._rover,
            s.pose,
            s.joints,
            s.contact_angles,
            s.stability_angles,
            s.lookahead,
            self._obs_low,
            self._obs_high,
            self._obs,
        )
        reward_terms_kernel(
            self._rover,
            s.failure,
            s.stability_angles,
            self._gamma_nom,
            self._k_stab,
            self.STABILITY_TERM_CAP,
            s.joints,
            self._theta_nom,
            self._k_clear,
            s.move,
            self.max_step,
            self.active,
            self._weights,
            self._terms,
        )

    def _info(self, failure: str | None, terms: np.ndarray) -> dict[str, Any]:
        s = self.sim
        lifted = int(s.lifted_wheel[0])
        info = {
            "x": self.x,
            "roll": float(s.pose[0, 1]),
            "pitch": float(s.pose[0, 2]),
            "delta": float(s.pose[0, 3]),
            "joints": s.joints[0].copy(),
            "stability_angles": s.stability_angles[0].copy(),
            "min_stability_deg": math.degrees(float(s.stability_angles[0].min())),
            "lifted_wheel": None if lifted < 0 else lifted,
            "failure": failure,
            "terrain": self.terrain.name,
        }
        for name, value in zip(REWARD_TERMS, terms):
            info[f"reward_{name}"] = float(value)
        return info

    # ------------------------------------------------------------------ state for renderers and planners
    def pose(self) -> dict[str, Any]:
        """The current settled pose (world frame): for renderers, planners and tests."""
        return self.sim.rover_pose(0)

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array' or 'human'")
            return None
        if self.terrain is None:
            raise RuntimeError("call reset() before render()")
        from rough_terrain_gym.envs.srr.render import SRRRenderer

        if self._renderer is None:
            self._renderer = SRRRenderer(
                self.params, human=self.render_mode == "human", fps=self.metadata["render_fps"]
            )
        frame = self._renderer.draw(self.terrain, self.pose(), self.force)
        return frame if self.render_mode == "rgb_array" else None


__all__ = ["JOINT_NAMES", "MODES", "SRRReconfigEnv", "joints_to_action"]
