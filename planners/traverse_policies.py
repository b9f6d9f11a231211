"""Simple reference controllers for ``HighSpeedTraverse-v0`` with stable-baselines3's ``predict``."""

from __future__ import annotations

from typing import Any

import numpy as np

from rough_terrain_gym.envs.traverse.env import (
    OBS_BODY_VX,
    OBS_CONTACT,
    OBS_GOAL_DISTANCE,
    OBS_PITCH_RATE,
    OBS_WHEEL_SPIN,
)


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


class DFSReplayPolicy:
    """A planned actuation profile replayed by position: the segment under the body's CoM gives
    the torque; with both wheels off the ground, the torque that cancels the bearing friction
    (``flight_torque="thesis"``), or the segment's own where that is the larger (``"level"``), as
    the plan was made.

    :param boundaries: shape (n+1,), segment boundaries, m. :param torques: shape (n,), N m.
    :param goal_x: m. :param max_torque: N m. :param bearing_damping: N m s/rad.
    :param flight_torque: the planner's ``flight_torque`` rule, ``"thesis"`` or ``"level"``.
    """

    def __init__(
        self,
        boundaries: np.ndarray,
        torques: np.ndarray,
        goal_x: float,
        max_torque: float,
        bearing_damping: float,
        flight_torque: str = "thesis",
    ) -> None:
        from rough_terrain_gym.planners.dfs import FLIGHT_TORQUES

        self.boundaries = np.asarray(boundaries, dtype=np.float64)
        self.torques = np.asarray(torques, dtype=np.float64)
        if self.boundaries.shape != (self.torques.size + 1,):
            raise ValueError("boundaries must have one more entry than torques")
        if flight_torque not in FLIGHT_TORQUES:
            raise ValueError(f"flight_torque must be one of {FLIGHT_TORQUES}, got {flight_torque!r}")
        self.goal_x = float(goal_x)
        self.max_torque = float(max_torque)
        self.bearing_damping = float(bearing_damping)
        self.flight_torque = flight_torque

    @classmethod
    def plan_for(
        cls, env: Any, segments: int = 600, torques: int = 80, flight_torque: str = "thesis", rescue: str = "full"
    ) -> DFSReplayPolicy:
        """Plan the maximum-velocity trajectory of ``env``'s terrain from its current start, with
        the env's own control interval, so that the replay is exact. ``flight_torque`` and
        ``rescue`` are :class:`~rough_terrain_gym.planners.dfs.DepthFirstPlanner`'s options
        (the defaults keep the thesis's rules)."""
        from rough_terrain_gym.planners.dfs import DepthFirstPlanner

        base = env.unwrapped
        if base.sim is None:
            env.reset()
        planner = DepthFirstPlanner.from_env(env, segments, torques, flight_torque=flight_torque, rescue=rescue)
        return cls._replay(planner, planner.plan("max"), base)

    @classmethod
    def plan_from_here(cls, env: Any, segments: int = 600, torques: int = 80) -> DFSReplayPolicy | None:
        """Plan the maximum-velocity trajectory from the state ``env``'s episode is in now, part
        way along, with the segments as long as :meth:`plan_for`'s ``segments`` make them over
        the whole profile; the plan's boundaries begin at the body's x. Behaviour cloning
        replans so when noise has led the car off the episode's plan (agents.imitation).
        None where no torque crosses even the first segment from this state: the car is lost."""
        from rough_terrain_gym.envs.traverse.vehicle import BODY_X, D_CONTACT
        from rough_terrain_gym.planners.dfs import DepthFirstPlanner

        base = env.unwrapped
        if base.sim is None:
            raise ValueError("plan_from_here needs an env that has been reset")
        state = base.sim.get_state()
        x, goal = float(state[BODY_X]), float(base.profile.goal_x)
        if not x < goal:
            raise ValueError(f"the body at x = {x:g} m is past the goal at {goal:g} m: nothing to plan")
        length = goal / segments
        in_flight = not base.sim.diag[:, D_CONTACT].any()
        planner = DepthFirstPlanner(
            base.params,
            base.profile,
            max(1, int(np.ceil((goal - x) / length - 1e-9))),
            torques,
            start_x=x,
            dt=base.dt,
            initial_state=state,
            initially_in_flight=in_flight,
            control_steps=base.substeps,
        )
        trajectory = planner.plan("max")
        return cls._replay(planner, trajectory, base) if trajectory.torque else None

    @classmethod
    def _replay(cls, planner: Any, trajectory: Any, base: Any) -> DFSReplayPolicy:
        """The replay of ``planner``'s ``trajectory`` through the env ``base``."""
        return cls(
            planner.boundaries[: len(trajectory.torque) + 1],
            np.array(trajectory.torque),
            base.profile.goal_x,
            base.params.max_torque,
            base.params.bearing_damping,
            trajectory.flight_torque,
        )

    def predict(
        self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, None]:
        from rough_terrain_gym.planners.dfs import flight_action

        obs = np.atleast_2d(np.asarray(observation, dtype=np.float32))
        action = np.empty((obs.shape[0], 1), dtype=np.float32)
        for r, row in enumerate(obs):
            x = self.goal_x - float(row[OBS_GOAL_DISTANCE])
            k = int(np.clip(np.searchsorted(self.boundaries, x, side="right") - 1, 0, self.torques.size - 1))
            level = np.float32(np.clip(self.torques[k] / self.max_torque, -1.0, 1.0))
            if row[OBS_CONTACT].any():
                action[r, 0] = level
                continue
            # Both wheels off the ground: the planner's flight rule, from the same float32 values.
            front, rear = row[OBS_WHEEL_SPIN]
            cancelling = flight_action(front, rear, row[OBS_PITCH_RATE], self.bearing_damping, self.max_torque)
            action[r, 0] = cancelling if self.flight_torque == "thesis" else max(level, cancelling)
        return (action if np.ndim(observation) == 2 else action[0]), None


class SpeedTrackPolicy:
    """Tracks a speed profile v(x) (the point-mass optimum) with a proportional controller.

    :param x: shape (k,), m. :param v: shape (k,), m/s. :param goal_x: m. :param gain: per m/s.
    """

    def __init__(self, x: np.ndarray, v: np.ndarray, goal_x: float, gain: float = 0.5) -> None:
        self.x = np.asarray(x, dtype=np.float64)
        self.v = np.asarray(v, dtype=np.float64)
        self.goal_x = float(goal_x)
        self.gain = float(gain)

    @classmethod
    def point_mass_for(cls, env: Any) -> SpeedTrackPolicy:
        from rough_terrain_gym.planners.point_mass import time_optimal_profile

        base = env.unwrapped
        if base.sim is None:
            env.reset()
        profile = time_optimal_profile(base.params, base.profile)
        return cls(profile.x, profile.v, base.profile.goal_x)

    def predict(
        self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, None]:
        from rough_terrain_gym.envs.traverse.env import OBS_GOAL_DISTANCE

        obs = np.asarray(observation, dtype=np.float64)
        x = self.goal_x - obs[..., OBS_GOAL_DISTANCE]
        target = np.interp(x, self.x, self.v)
        command = np.clip(self.gain * (target - obs[..., OBS_BODY_VX]), -1.0, 1.0)
        return command[..., None].astype(np.float32), None


class ReplanEachEpisode:
    """A planning policy that plans afresh for each episode's terrain and start.

    :param plan: ``plan(env, seed)`` returns the policy for the episode that ``env`` has just
        been reset into (with ``seed``). Evaluation calls :meth:`on_reset` after every reset.
    """

    def __init__(self, plan: Any) -> None:
        self.plan = plan
        self.current: Any = None

    def on_reset(self, env: Any, seed: int | None) -> None:
        self.current = self.plan(env, seed)

    def predict(
        self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, None]:
        if self.current is None:
            raise RuntimeError("call on_reset(env, seed) after each reset before predict()")
        return self.current.predict(observation, state, episode_start, deterministic)
