"""Reference policies for ``SRRReconfig-v0`` with stable-baselines3's ``predict`` interface,
so an evaluation treats them like any trained agent."""

from __future__ import annotations

from typing import Any

import numpy as np

from rough_terrain_gym.envs.srr.env import (
    OBS_CONTACT_ANGLES,
    OBS_DELTA,
    OBS_JOINTS,
    OBS_PITCH,
    OBS_ROLL,
    joints_to_action,
)
from rough_terrain_gym.envs.srr.rover import RoverParams
from rough_terrain_gym.planners.reconfig import PoseOptimizer


def _batch(obs: Any) -> tuple[np.ndarray, bool]:
    obs = np.asarray(obs, dtype=np.float64)
    if obs.ndim == 1:
        return obs[None, :], False
    if obs.ndim != 2:
        raise ValueError(f"observation must have shape (obs_dim,) or (n_envs, obs_dim), got {obs.shape}")
    return obs, True


class FixedConfigurationPolicy:
    """The conventional rover: holds the nominal configuration whatever the terrain."""

    def __init__(self, params: RoverParams, mode: str = "both") -> None:
        self.action = joints_to_action(params, mode, params.joint_nominal)

    @classmethod
    def from_env(cls, env: Any) -> FixedConfigurationPolicy:
        base = env.unwrapped
        return cls(base.params, base.reconfigure)

    def predict(
        self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, None]:
        obs, batched = _batch(observation)
        actions = np.tile(self.action, (obs.shape[0], 1))
        return (actions if batched else actions[0]), None


class CGReconfigPolicy:
    """The thesis's reconfiguration (§2.5): each step, minimize Phi by conjugate gradients
    over the commanded joints from the observed pose, within the joints' rate limits.

    It reads only the observation (roll, pitch, differential, joints, contact angles: the
    SRR's sensor readings, Appendix B's inputs), like a learned agent.

    :param params: the rover. :param mode: the env's ``reconfigure``.
    :param max_step: per-step joint change, shape (5,), rad. :param force: net external force
        including gravity, world frame, N. :param moment: external moment, world frame, N m.
    :param normalization: the env's ``normalization`` (what eq 12 divides the stability angles by).
    """

    def __init__(
        self,
        params: RoverParams,
        mode: str,
        max_step: np.ndarray,
        force: np.ndarray | None = None,
        moment: np.ndarray | None = None,
        normalization: str = "nominal",
    ) -> None:
        self.params = params
        self.mode = mode
        self.optimizer = PoseOptimizer(params, mode, max_step=max_step, normalization=normalization)
        self.force = np.array([0.0, 0.0, -params.weight]) if force is None else np.asarray(force, dtype=np.float64)
        self.moment = np.zeros(3) if moment is None else np.asarray(moment, dtype=np.float64)

    @classmethod
    def from_env(cls, env: Any, params: RoverParams | None = None) -> CGReconfigPolicy:
        """CG for ``env``'s rover; with ``params``, minimizing eq 12 with those parameters' weights."""
        base = env.unwrapped
        params = base.params if params is None else params
        return cls(params, base.reconfigure, base.max_step, base.force, base.moment, base.normalization)

    def predict(
        self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, None]:
        obs, batched = _batch(observation)
        joints, _phi = self.optimizer.optimize_batch(
            obs[:, OBS_JOINTS],
            obs[:, OBS_ROLL],
            obs[:, OBS_PITCH],
            obs[:, OBS_DELTA],
            obs[:, OBS_CONTACT_ANGLES],
            self.force,
            self.moment,
        )
        actions = joints_to_action(self.params, self.mode, joints)
        return (actions if batched else actions[0]), None
