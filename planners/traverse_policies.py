"""Simple reference controllers for ``HighSpeedTraverse-v0`` with stable-baselines3's ``predict``."""

from __future__ import annotations

from typing import Any

import numpy as np

OBS_BODY_VX = 0  # forward speed in the body frame, m/s


class _Constant:
    value = 0.0

    def __init__(self, per_wheel: bool = False) -> None:
        self.size = 2 if per_wheel else 1

    @classmethod
    def from_env(cls, env: Any):
        return cls(env.unwrapped.per_wheel_torque)

    def predict(
        self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, None]:
        obs = np.asarray(observation)
        shape = (obs.shape[0], self.size) if obs.ndim == 2 else (self.size,)
        return np.full(shape, self.value, dtype=np.float32), None


class ZeroTorquePolicy(_Constant):
    """No drive or brake torque: the vehicle coasts."""

    value = 0.0


class FullThrottlePolicy(_Constant):
    """Full forward torque all the way."""

    value = 1.0


class SpeedHoldPolicy:
    """A proportional speed controller: torque fraction ``gain * (target - v)``, clipped to [-1, 1].

    :param target_speed: m/s. :param gain: per m/s.
    """

    def __init__(self, target_speed: float = 8.0, gain: float = 0.5, per_wheel: bool = False) -> None:
        if not (target_speed > 0 and gain > 0):
            raise ValueError(f"target_speed and gain must be positive, got {target_speed!r}, {gain!r}")
        self.target_speed = float(target_speed)
        self.gain = float(gain)
        self.size = 2 if per_wheel else 1

    @classmethod
    def from_env(cls, env: Any) -> SpeedHoldPolicy:
        return cls(per_wheel=env.unwrapped.per_wheel_torque)

    def predict(
        self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, None]:
        obs = np.asarray(observation, dtype=np.float64)
        speed = obs[..., OBS_BODY_VX]
        command = np.clip(self.gain * (self.target_speed - speed), -1.0, 1.0)
        action = np.repeat(command[..., None], self.size, axis=-1).astype(np.float32)
        return action, None
