"""The stable-baselines3 ``VecEnv`` forms of :mod:`rough_terrain_gym.agents.wrappers`' env wrappers."""

from __future__ import annotations

from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import VecEnvWrapper

from rough_terrain_gym.envs.srr.wrappers import DeltaMap


class JointDeltaVecEnv(VecEnvWrapper):
    """A vector of ``SRRReconfig-v0`` envs whose actions move the joints
    (:class:`~rough_terrain_gym.envs.srr.wrappers.JointDeltaAction`), for every env at once.

    Each env's move is applied to the joints of the observation it last returned: after an
    episode's end that is the next episode's first observation, as the vector env resets it.
    """

    def __init__(self, venv: Any, delta_map: DeltaMap) -> None:
        super().__init__(venv)
        self.map = delta_map
        self._observations: np.ndarray | None = None

    def reset(self) -> np.ndarray:
        self._observations = self.venv.reset()
        return self._observations

    def step_async(self, actions: np.ndarray) -> None:
        if self._observations is None:
            raise RuntimeError("call reset() before step()")
        actions = np.asarray(actions, dtype=np.float64)
        expected = (self.num_envs, *self.action_space.shape)
        if actions.shape != expected:
            # DeltaMap broadcasts: one env's row, or one move for every joint, would pass silently.
            raise ValueError(f"actions must have shape {expected} (one move per joint per env), got {actions.shape}")
        if not np.all(np.isfinite(actions)):
            raise ValueError(f"actions must be finite, got {actions!r:.200}")
        self.venv.step_async(self.map.targets(self._observations, actions))

    def step_wait(self) -> Any:
        observations, rewards, dones, infos = self.venv.step_wait()
        self._observations = observations
        return observations, rewards, dones, infos
