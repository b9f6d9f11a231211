"""The env wrappers a config may name (rl-baselines3-zoo's ``env_wrapper`` hyperparameter),
and their stable-baselines3 ``VecEnv`` forms, which rtg trains through.

A config names a wrapper by its import path, as the zoo's own trainer reads it; rtg imports
nothing a file names, so a name must be one of :data:`ENV_WRAPPERS`. rtg applies the wrapper to
the whole vector env (:class:`~rough_terrain_gym.agents.vec_wrappers.JointDeltaVecEnv`), which
works alike for ``dummy``, ``subproc`` and ``native`` envs and gives the same steps as wrapping
each env (``tests/agents/test_wrappers.py``); the zoo wraps each env.
"""

from __future__ import annotations

from typing import Any

from rough_terrain_gym.envs import registered_id
from rough_terrain_gym.envs.srr.wrappers import JOINT_DELTA_WRAPPER, DeltaMap

ENV_WRAPPERS: dict[str, tuple[str, ...]] = {JOINT_DELTA_WRAPPER: ("SRRReconfig-v0",)}
"""Every wrapper a config may name, with the env ids it wraps."""


def check_env_wrapper(env_id: str, value: Any) -> None:
    """A config's ``env_wrapper``: None, or a name of :data:`ENV_WRAPPERS` for this env id."""
    if value is None:
        return
    if not isinstance(value, str) or value not in ENV_WRAPPERS:
        raise ValueError(f"{env_id}: env_wrapper must be one of {sorted(ENV_WRAPPERS)} or null, got {value!r:.120}")
    if registered_id(env_id) not in ENV_WRAPPERS[value]:
        raise ValueError(f"{env_id}: env_wrapper {value} wraps only {', '.join(ENV_WRAPPERS[value])}")


def action_map(env_wrapper: str | None, env: Any) -> DeltaMap | None:
    """The map from the wrapped env's actions to ``env``'s, or None where there is no wrapper."""
    if env_wrapper is None:
        return None
    if env_wrapper == JOINT_DELTA_WRAPPER:
        return DeltaMap.from_env(env)
    raise ValueError(f"unknown env_wrapper {env_wrapper!r:.120}")


def wrap_vec_env(venv: Any, env_wrapper: str | None, env: Any) -> Any:
    """``venv`` under the named wrapper (its map taken from ``env``, one env of the same kwargs)."""
    delta_map = action_map(env_wrapper, env)
    if delta_map is None:
        return venv
    from rough_terrain_gym.agents.vec_wrappers import JointDeltaVecEnv  # stable-baselines3 only when training

    return JointDeltaVecEnv(venv, delta_map)
