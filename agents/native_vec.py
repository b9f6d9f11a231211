"""A stable-baselines3 ``VecEnv`` over a native Gymnasium ``VectorEnv``, for ``rtg train --vec-env native``.

stable-baselines3 (2.x) trains from its own ``VecEnv`` API, whose conventions differ from
Gymnasium 1.x's ``VectorEnv``: ``step`` returns ``(obs, rewards, dones, infos)`` with one info
dict per env, an env that ended is reset in the same step (its final observation in
``infos[i]["terminal_observation"]``, and ``infos[i]["TimeLimit.truncated"]`` telling a time
limit from a failure, which PPO's value bootstrapping reads), and ``make_vec_env`` wraps every
env in a ``Monitor`` that adds ``infos[i]["episode"]`` at each episode's end (the logger's
``rollout/ep_rew_mean`` comes from there). :class:`NativeVecEnv` gives exactly what a
``DummyVecEnv`` over Monitor-wrapped single envs gives, for the same seeds and actions
(``tests/agents/test_native_vec.py``), while all envs step in the vector env's one call.
"""

from __future__ import annotations

import importlib
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import VectorEnv
from stable_baselines3.common.monitor import Monitor, ResultsWriter
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvObs, VecEnvStepReturn

from rough_terrain_gym.envs.srr.vector import AutoresetMode

_VECTOR_ONLY_KEYS = ("final_obs", "final_info")
"""Keys of a SAME_STEP step's info that are the vector env's, not a sub-env's."""
_SINGLE_SPACES = {"observation_space": "single_observation_space", "action_space": "single_action_space"}
"""``get_attr`` names whose per-env value is the vector env's single-env attribute, as DummyVecEnv's envs have."""


def _column(value: Any, n: int) -> list[Any]:
    """One batched info value as a list of ``n`` per-env values, of the single env's types:
    numbers as Python scalars, rows of larger arrays as arrays, objects as they are."""
    if isinstance(value, dict):
        return unbatch_info(value, n)
    value = np.asarray(value)
    if value.dtype != object and value.ndim == 1:
        return value.tolist()
    return list(value)


def unbatch_info(info: dict[str, Any], n: int) -> list[dict[str, Any]]:
    """A Gymnasium vector info (values batched over the envs, each with its ``_key`` mask) as
    stable-baselines3's list of ``n`` per-env dicts, each holding the keys its mask sets."""
    keys, columns, partial = [], [], []
    for key, value in info.items():
        if key.startswith("_") or key in _VECTOR_ONLY_KEYS:
            continue
        mask = info.get(f"_{key}")
        column = _column(value, n)
        if mask is None or bool(np.all(mask)):
            keys.append(key)
            columns.append(column)
        else:
            partial.append((key, column, mask))
    dicts = [dict(zip(keys, row)) for row in zip(*columns)] if columns else [{} for _ in range(n)]
    for key, column, mask in partial:
        for i in np.flatnonzero(mask):
            dicts[i][key] = column[i]
    return dicts


class NativeVecEnv(VecEnv):
    """stable-baselines3's ``VecEnv`` over a Gymnasium ``VectorEnv`` made with ``autoreset_mode``
    ``SAME_STEP``; with ``monitor=True`` it also does what ``make_vec_env``'s ``Monitor`` does.

    Per step, for each env ``i``, as ``DummyVecEnv`` over ``Monitor(gym.make(...))`` gives it:

    * ``obs[i]``: the next episode's first observation where ``i`` ended, else the step's;
    * ``rewards``: float32; ``dones = terminated | truncated``;
    * ``infos[i]``: the single env's info of the step (of the ending step, the vector env's
      ``final_info``, where ``i`` ended), then ``"episode"`` (``{"r", "l", "t"}``, rounded as
      ``Monitor`` rounds them, the return summed in float64 as ``Monitor`` sums it) where ``i``
      ended, ``"TimeLimit.truncated"`` (``truncated and not terminated``) and, where ``i``
      ended, ``"terminal_observation"``; ``reset_infos[i]``: the info of ``i``'s latest reset.

    stable-baselines3's ``VecMonitor`` over this class with ``monitor=False`` gives the same
    episode lengths, but returns summed in float32, which differ from ``Monitor``'s in the
    last digits: hence the bookkeeping here.

    Seeding is ``VecEnv``'s: ``seed(s)`` has env ``i`` seeded ``s + i`` at the next ``reset()``,
    as ``DummyVecEnv`` seeds its envs; an env never seeded draws fresh entropy. ``set_options``
    applies at the next ``reset()`` and must give every env the same options (the vector env
    takes one dict for all).

    :param venv: the vector env, ``metadata["autoreset_mode"]`` ``SAME_STEP``; it is closed with this one.
    :param monitor: add ``"episode"`` to the infos of ending steps, as ``Monitor`` does.
    :param monitor_dir: with ``monitor``, write ``Monitor``'s files there: ``0.monitor.csv``,
        ``1.monitor.csv``, ... (one per env, as ``make_vec_env(monitor_dir=...)`` names them).
    """

    def __init__(self, venv: VectorEnv, monitor: bool = True, monitor_dir: str | Path | None = None) -> None:
        if not isinstance(venv, VectorEnv):
            raise ValueError(f"venv must be a gymnasium VectorEnv, got {venv!r:.80}")
        mode = venv.metadata.get("autoreset_mode")
        if mode != AutoresetMode.SAME_STEP:
            raise ValueError(
                f"venv must autoreset in the same step (autoreset_mode SAME_STEP) for stable-baselines3's "
                f"conventions, got autoreset_mode {mode!r}"
            )
        if monitor_dir is not None and not monitor:
            raise ValueError(f"monitor_dir {monitor_dir} needs monitor=True")
        self.venv = venv
        self.monitor = bool(monitor)
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)
        self.metadata = dict(venv.metadata)
        self.actions: np.ndarray | None = None
        self.t_start = time.time()
        self._returns = np.zeros(self.num_envs)  # float64: Monitor sums Python floats
        self._lengths = np.zeros(self.num_envs, dtype=np.int64)
        self._writers: list[ResultsWriter] = []
        if monitor_dir is not None:
            folder = Path(monitor_dir)
            folder.mkdir(parents=True, exist_ok=True)
            spec = getattr(venv, "spec", None)
            header = {"t_start": self.t_start, "env_id": str(spec.id if spec is not None else None)}
            self._writers = [ResultsWriter(str(folder / str(i)), header=header) for i in range(venv.num_envs)]

    # ------------------------------------------------------------------ stepping
    def reset(self) -> VecEnvObs:
        options = self._options[0]
        if any(o != options for o in self._options[1:]):
            raise ValueError(
                "set_options gave the envs different options; a vector env resets with one options dict for all"
            )
        kwargs: dict[str, Any] = {}
        if any(s is not None for s in self._seeds):
            kwargs["seed"] = list(self._seeds)
        if options:
            kwargs["options"] = dict(options)
        obs, info = self.venv.reset(**kwargs)
        self.reset_infos = unbatch_info(info, self.num_envs)
        self._reset_seeds()
        self._reset_options()
        self._returns[:] = 0.0
        self._lengths[:] = 0
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self.actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        if self.actions is None:
            raise RuntimeError("step_wait() needs a step_async(actions) first")
        obs, rewards, terminated, truncated, info = self.venv.step(self.actions)
        self.actions = None
        dones = np.logical_or(terminated, truncated)
        infos = unbatch_info(info, self.num_envs)
        self._returns += rewards
        self._lengths += 1
        time_limit = (np.asarray(truncated) & ~np.asarray(terminated)).tolist()
        ended = np.flatnonzero(dones)
        if ended.size:
            final_infos = unbatch_info(info["final_info"], self.num_envs)
            now = time.time()
            for i in ended:
                self.reset_infos[i] = infos[i]
                infos[i] = final_infos[i]
                if self.monitor:
                    self._end_episode(i, infos[i], now)
        for i, limit in enumerate(time_limit):
            infos[i]["TimeLimit.truncated"] = limit
        for i in ended:
            infos[i]["terminal_observation"] = info["final_obs"][i]
        return obs, np.asarray(rewards, dtype=np.float32), dones, infos

    def _end_episode(self, i: int, info: dict[str, Any], now: float) -> None:
        """Monitor's record of env ``i``'s episode, into ``info`` and its file."""
        episode = {"r": round(float(self._returns[i]), 6), "l": int(self._lengths[i])}
        episode["t"] = round(now - self.t_start, 6)
        if self._writers:
            self._writers[i].write_row(episode)
        info["episode"] = episode
        self._returns[i] = 0.0
        self._lengths[i] = 0

    def close(self) -> None:
        for writer in self._writers:
            writer.close()
        self.venv.close()

    # ------------------------------------------------------------------ the rest of VecEnv's API
    def get_images(self) -> Sequence[np.ndarray | None]:
        """One frame per env (the vector env draws the envs of its ``render_envs``)."""
        if self.render_mode != "rgb_array":
            raise ValueError(f"get_images needs render_mode 'rgb_array', not {self.render_mode!r}")
        return list(self.venv.render())

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """The vector env's attribute, one copy per env: the envs share its settings.
        ``observation_space`` and ``action_space`` are the single env's, as DummyVecEnv's envs give them."""
        value = getattr(self.venv, _SINGLE_SPACES.get(attr_name, attr_name))
        return [value for _ in self._get_indices(indices)]

    def has_attr(self, attr_name: str) -> bool:
        """Whether the envs have ``attr_name``: newer stable-baselines3's ``VecEnv.has_attr``, here
        for 2.4 too, which lacks it."""
        return attr_name in _SINGLE_SPACES or hasattr(self.venv, attr_name)

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        raise NotImplementedError(
            f"set_attr({attr_name!r}): the envs are one vector env with no per-env attributes; set it on .venv"
        )

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **method_kwargs: Any
    ) -> list[Any]:
        raise NotImplementedError(
            f"env_method({method_name!r}): the envs are one vector env with no per-env objects; call it on .venv"
        )

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        """True for ``Monitor`` (and its bases) with ``monitor=True``: this class does its work,
        so ``evaluate_policy`` reads ``info["episode"]`` and ``VecMonitor`` warns of counting twice."""
        wrapped = self.monitor and issubclass(Monitor, wrapper_class)
        return [wrapped for _ in self._get_indices(indices)]


def make_native_vec_env(
    env_id: str,
    n_envs: int,
    seed: int | None,
    env_kwargs: dict[str, Any],
    monitor_dir: str | Path | None = None,
) -> NativeVecEnv:
    """``n_envs`` envs of ``env_id``'s native vector env (its ``vector_entry_point``), seeded
    ``seed``, ``seed + 1``, ... at the first reset, monitored: what
    ``stable_baselines3.common.env_util.make_vec_env`` builds from single envs, ``render_mode``
    ``rgb_array`` included.

    :param env_id: a module-qualified id (``rough_terrain_gym:SRRReconfig-v0``) with a vector entry point.
    """
    module, _, name = env_id.rpartition(":")
    if module:  # as gymnasium.make reads "module:EnvId": the module registers the id
        importlib.import_module(module)
    if gym.spec(name).vector_entry_point is None:
        raise ValueError(f"{env_id} has no native vector env (no vector_entry_point in its registration)")
    venv = gym.make_vec(
        env_id,
        num_envs=n_envs,
        vectorization_mode="vector_entry_point",
        **{"render_mode": "rgb_array", **env_kwargs, "autoreset_mode": AutoresetMode.SAME_STEP},
    )
    vec = NativeVecEnv(venv, monitor=True, monitor_dir=monitor_dir)
    vec.seed(seed)
    return vec


__all__ = ["NativeVecEnv", "make_native_vec_env", "unbatch_info"]
