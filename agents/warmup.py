"""Compiling the numba kernels ahead of the first real run, and telling when they are not.

The kernels are compiled on first use and cached beside their modules; a fresh install compiles
them inside its first episode, which looks like a frozen progress bar. ``rtg warmup`` compiles
them all at once, and every other command says so before it starts compiling.
"""

from __future__ import annotations

import importlib
import time
from collections.abc import Iterator
from typing import Any

KERNEL_MODULES = (
    "rough_terrain_gym.envs.common",
    "rough_terrain_gym.envs.srr.terrain",
    "rough_terrain_gym.envs.srr.rover",
    "rough_terrain_gym.envs.srr.stability",
    "rough_terrain_gym.envs.srr.index",
    "rough_terrain_gym.envs.srr.settle",
    "rough_terrain_gym.envs.srr.sim",
    "rough_terrain_gym.envs.srr.env",
    "rough_terrain_gym.envs.traverse.terrain",
    "rough_terrain_gym.envs.traverse.vehicle",
    "rough_terrain_gym.envs.traverse.env",
    "rough_terrain_gym.planners.lane_math",
    "rough_terrain_gym.planners.reconfig.local_model",
    "rough_terrain_gym.planners.reconfig.evaluator",
    "rough_terrain_gym.planners.reconfig.cg",
    "rough_terrain_gym.planners.reconfig.optimizer",
)
"""Every module that defines cached numba kernels."""


def _dispatchers() -> Iterator[Any]:
    from numba.core.dispatcher import Dispatcher

    for name in KERNEL_MODULES:
        module = importlib.import_module(name)
        for value in vars(module).values():
            # Kernels inlined into their callers are never compiled on their own.
            inlined = getattr(value, "targetoptions", {}).get("inline") == "always"
            if isinstance(value, Dispatcher) and value.__module__ == name and value._cache is not None and not inlined:
                yield value


def cold_kernels() -> int:
    """How many kernels have no compiled cache yet (0 once ``rtg warmup`` or any run has built it)."""
    import os

    cold = 0
    for dispatcher in _dispatchers():
        try:
            index = dispatcher._cache._cache_file._index_path
        except AttributeError:  # numba's cache internals moved: say nothing rather than guess
            return 0
        cold += not os.path.exists(index)
    return cold


def warm_up() -> dict[str, Any]:
    """Compile (or load) every kernel by running what uses them once; returns what it did."""
    import gymnasium as gym
    import numpy as np

    from rough_terrain_gym import envs  # noqa: F401  (registers the ids)
    from rough_terrain_gym.planners.dfs import DepthFirstPlanner
    from rough_terrain_gym.planners.policies import CGReconfigPolicy

    start = time.perf_counter()
    cold = cold_kernels()
    for mode in ("both", "shoulders", "arm"):
        env = gym.make("SRRReconfig-v0", reconfigure=mode)
        obs, _ = env.reset(seed=0)
        policy = CGReconfigPolicy.from_env(env)
        for _ in range(2):
            obs = env.step(policy.predict(obs)[0])[0]
        policy.predict(np.stack([obs, obs]))  # the batched lanes
        env.close()
    env = gym.make("HighSpeedTraverse-v0", terrain="rough")
    env.reset(seed=0)
    env.step(np.ones(env.action_space.shape, np.float32))
    planner = DepthFirstPlanner(env.unwrapped.params, env.unwrapped.profile, 8, 4)
    planner.cross(planner.initial_state, 0.0, 1.0)
    env.close()
    from rough_terrain_gym.envs.srr.rover import rotation_matrix
    from rough_terrain_gym.envs.srr.settle import rim_clearance

    rotation_matrix(0.0, 0.0, 0.0, np.empty((3, 3)))  # called from Python by renderers only
    ground = np.zeros((2, 2))
    axes = np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])
    rim_clearance(ground, 0.0, 0.0, 1.0, np.array([0.5, 0.5, 0.2]), *axes, 0.1, np.empty(3))  # by planners and tests
    return {"kernels": sum(1 for _ in _dispatchers()), "compiled": cold, "wall_time_s": time.perf_counter() - start}
