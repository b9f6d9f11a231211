"""Action parameterizations of ``SRRReconfig-v0`` for learning agents: the env's MDP unchanged.

The env's action is each commanded joint's *target* over its whole range; the joint then moves
toward it by at most its rate limit. A policy that outputs targets must place its output within
one rate step of the current joint to move smoothly, and any error in it moves the joint. In
:class:`JointDeltaAction` the policy outputs each joint's *move* instead, as a fraction of its
rate limit: ``a = 0`` holds the pose, ``a = +-1`` moves the joint by its whole rate step. The
wrapper turns the move into the env's target, ``current + a * max_step``, so that the joint lands
exactly there: the set of reachable poses per step is the env's, and so is everything the env
computes (reward, termination, observation). Only the policy's coordinates change, which is why
the suites score a delta-trained agent on the plain env (the agent converts its own actions
with :meth:`DeltaMap.targets`).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from rough_terrain_gym.envs.common import checked_action
from rough_terrain_gym.envs.srr.env import OBS_JOINTS, joint_centre_and_half_range

JOINT_DELTA_WRAPPER = "rough_terrain_gym.envs.srr.wrappers.JointDeltaAction"
"""The wrapper's import path, as rl-baselines3-zoo's ``env_wrapper`` hyperparameter names it."""


class DeltaMap:
    """The affine map from joint moves (fractions of the rate step) to the env's target actions,
    for one env's rover, rate limits and commanded joints.

    :param centre: the joints' mid-range, rad, shape (5,). :param half: their half-range, rad.
    :param max_step: each joint's largest move in one step, rad, shape (5,).
    :param active: the indices of the commanded joints, in the action's order.
    """

    def __init__(self, centre: np.ndarray, half: np.ndarray, max_step: np.ndarray, active: np.ndarray) -> None:
        active = np.asarray(active, dtype=np.int64)
        self.active = active
        self.centre = np.asarray(centre, dtype=np.float64)[active]
        self.half = np.asarray(half, dtype=np.float64)[active]
        self.max_step = np.asarray(max_step, dtype=np.float64)[active]

    @classmethod
    def from_env(cls, env: Any) -> DeltaMap:
        """The map of an ``SRRReconfig-v0`` env (or any wrapper of one)."""
        base = env.unwrapped
        centre, half = joint_centre_and_half_range(base.params)
        return cls(centre, half, base.max_step, base.active)

    def targets(self, observation: Any, delta: Any) -> np.ndarray:
        """The env actions (float32, in [-1, 1]) that move the observed joints by ``delta`` times
        their rate steps; ``observation`` shape (..., 31), ``delta`` shape (..., n), each move
        clipped to [-1, 1] as the env clips its actions."""
        obs = np.asarray(observation, dtype=np.float64)
        delta = np.asarray(delta, dtype=np.float64)
        joints = obs[..., OBS_JOINTS][..., self.active]
        move = np.clip(delta, -1.0, 1.0) * self.max_step
        action = np.clip((joints + move - self.centre) / self.half, -1.0, 1.0)
        return action.astype(np.float32)

    def moves(self, observation: Any, action: Any) -> np.ndarray:
        """The inverse of :meth:`targets`: the moves (float32, in [-1, 1] rate steps) toward the
        env actions ``action`` from the observed joints, clipped to one rate step, as far as the
        env would move the joints in the step."""
        obs = np.asarray(observation, dtype=np.float64)
        target = self.centre + np.asarray(action, dtype=np.float64) * self.half
        joints = obs[..., OBS_JOINTS][..., self.active]
        return np.clip((target - joints) / self.max_step, -1.0, 1.0).astype(np.float32)


class JointDeltaAction(gym.Wrapper):
    """``SRRReconfig-v0`` with actions that move the joints: ``a`` in ``[-1, 1]`` per commanded
    joint, the move as a fraction of the joint's rate step (10 deg for a shoulder, 20 deg for
    an arm joint at the default rates). Observations, rewards and episode ends are the env's.

    The move is applied to the joints the last observation reports (float32, so a target lies
    within 1e-7 rad of the exact move); joint limits clip it as they clip the env's targets.
    """

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.map = DeltaMap.from_env(env)
        self.action_space = spaces.Box(-1.0, 1.0, shape=env.action_space.shape, dtype=np.float32)
        self._observation: np.ndarray | None = None

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        observation, info = self.env.reset(seed=seed, options=options)
        self._observation = observation
        return observation, info

    def step(self, action):
        if self._observation is None:
            raise RuntimeError("call reset() before step()")
        delta = checked_action(action, self.action_space)  # a bad action is refused by name, as the env's
        observation, reward, terminated, truncated, info = self.env.step(self.map.targets(self._observation, delta))
        self._observation = observation
        return observation, reward, terminated, truncated, info


__all__ = ["JOINT_DELTA_WRAPPER", "DeltaMap", "JointDeltaAction"]
