"""Training behind ``rtg train``: PPO, SAC or TD3 (:mod:`agents.algorithms`), hyperparameters
from ``configs/ppo.yml`` (``sac.yml``, ``td3.yml``), VecNormalize,
held-out evaluation, checkpoints, TensorBoard logs, resume, and a save on Ctrl-C.

A run folder is ``OUT/ENV__EXP__SEED__YYYYmmdd-HHMMSS`` (``-2``, ``-3``, ... appended when a
run of that name already exists) and holds:

* ``config.yml``: the hyperparameters as read (rl-baselines3-zoo's format) plus rtg's own;
* ``run.json``: the command, seed, step target, package versions and how each session ended
  (with the error of a failed one);
* ``model.*``: the last model (also written when the run is interrupted), ``best.*``: the best
  held-out evaluation so far, ``checkpoints/step_NNNNNNNNN.*``: periodic checkpoints, each a
  bundle of :mod:`agents.artifacts`;
* ``replay.npz`` (SAC, TD3): the replay buffer at the latest save, as plain arrays;
* ``eval/evaluations.npz`` (EvalCallback's, written atomically), ``progress.csv``, ``tb/``
  (TensorBoard) and ``monitor/session-N/`` (each session's Monitor files);
* ``run.lock``: held (``flock``) by the one ``rtg train`` working in the folder.
"""

from __future__ import annotations

import copy
import dataclasses
import datetime
import functools
import io
import json
import math
import operator
import os
import re
import signal
import sys
import zipfile
import zlib
from collections.abc import Callable
from importlib.resources import files
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import yaml

from rough_terrain_gym import envs  # noqa: F401  (registers the ids)
from rough_terrain_gym.agents import artifacts
from rough_terrain_gym.agents.algorithms import (
    CONSTRUCTOR_KEYS,
    DEFAULT_ALGO,
    MAX_CRITICS,
    NET_ARCH_PARTS,
    NOISE_KEYS,
    NOISE_TYPES,
    OFF_POLICY,
    OPTIMIZER_MEMBERS,
    POLICY_KWARGS_KEYS,
    algo_of,
    check_algo,
    learns_entropy,
    model_class,
    policy_class,
)
from rough_terrain_gym.agents.artifacts import (
    MAX_SIDECAR_BYTES,
    ModelFileError,
    apply_normalization,
    check_plain_json,
    load_normalization_arrays,
    parse_json,
    read_bundle,
    read_limited,
    read_torch_member,
    save_bundle,
)
from rough_terrain_gym.agents.imitation import check_pretrain
from rough_terrain_gym.agents.wrappers import action_map, check_env_wrapper, wrap_vec_env

ZOO_KEYS = {"policy", "n_envs", "n_timesteps", "normalize", "policy_kwargs", "env_wrapper"}
"""rl-baselines3-zoo keys that are not constructor arguments (the off-policy algorithms' also
:data:`~rough_terrain_gym.agents.algorithms.NOISE_KEYS`)."""
SCHEDULE_KEYS = ("learning_rate", "clip_range", "clip_range_vf")
NUMBER_KEYS = ("gamma", "gae_lambda", "ent_coef", "vf_coef", "max_grad_norm")
WHOLE_KEYS = (
    "n_steps",
    "batch_size",
    "n_epochs",
    "buffer_size",
    "learning_starts",
    "train_freq",
    "gradient_steps",
    "target_update_interval",
    "policy_delay",
)
OFF_POLICY_NUMBER_KEYS = ("gamma", "tau", "target_policy_noise", "target_noise_clip", "noise_std")
NORMALIZE_KEYS = {"norm_obs", "norm_reward", "clip_obs", "clip_reward", "epsilon"}
ACTIVATIONS = ("tanh", "relu", "elu", "leaky_relu")
RTG_KEYS = {"algo", "env_kwargs", "eval_env_kwargs", "eval_freq", "eval_episodes", "checkpoint_freq", "pretrain"}
EVAL_SEED_OFFSET = 10_000
"""The EvalCallback's episodes start from ``seed + EVAL_SEED_OFFSET``; ``rtg evaluate`` scores from
seed 0 up, so choosing the best model never sees a scored terrain."""

MAX_LAYERS = 8
MAX_UNITS = 4096
MAX_POLICY_PARAMETERS = 2**24
"""A policy of more parameters is refused: its bundle (weights and Adam's two moments, 12 bytes
a parameter) would pass :data:`~rough_terrain_gym.agents.artifacts.MAX_MODEL_BYTES`, and building it from a
model file's word alone would take what the file never had to hold."""
MAX_N_ENVS = 256
MAX_ROLLOUT = 2**22
"""Most ``n_steps * n_envs``: the rollout buffer is allocated up front."""
MAX_REPLAY_FLOATS = 2**29
"""Most floats an off-policy replay buffer holds (``buffer_size`` times twice the observation
plus the action; 2 GiB): stable-baselines3 allocates it up front."""
MAX_SEED = 2**32 - 1
"""numpy's and stable-baselines3's seeds are 32-bit."""
VEC_ENVS = ("dummy", "subproc", "native")
"""dummy: the envs step one after another in this process (stable-baselines3's DummyVecEnv);
subproc: one worker process each (SubprocVecEnv); native: the id's own Gymnasium vector env, all
envs in one call, through :class:`~rough_terrain_gym.agents.native_vec.NativeVecEnv` (ids with a
``vector_entry_point`` only)."""
START_METHODS = ("fork", "forkserver", "spawn")
EXP_NAME = re.compile(r"[A-Za-z0-9._-]{1,64}")


def qualified_id(env_id: str) -> str:
    """``env_id`` as gymnasium resolves it in any process: ``rough_terrain_gym:SRRReconfig-v0``
    makes ``gym.make`` import the package that registers the id, so a spawned or forkserver
    worker, which never ran the parent's imports, finds it. Every id handed to gymnasium goes
    through here."""
    return envs.public_id(env_id)


def default_config_path(algo: str = DEFAULT_ALGO) -> Path:
    """The packaged config of ``algo``: ``configs/ppo.yml``, ``configs/sac.yml``, ..."""
    return Path(str(files("rough_terrain_gym.configs").joinpath(f"{check_algo('algo', algo)}.yml")))


class LinearSchedule:
    """rl-baselines3-zoo's ``lin_<x>``: ``x`` at the start of training, falling linearly to 0."""

    def __init__(self, initial: float) -> None:
        self.initial = float(initial)

    def __call__(self, progress_remaining: float) -> float:
        return progress_remaining * self.initial

    def __repr__(self) -> str:
        return f"lin_{self.initial}"


def _is_number(value: Any) -> bool:
    return not isinstance(value, bool) and isinstance(value, (int, float)) and math.isfinite(value)


def _schedule(key: str, value: Any) -> Any:
    if isinstance(value, str):
        kind, _, number = value.partition("_")
        try:
            initial = float(number)
        except ValueError:
            initial = math.nan
        if kind != "lin" or not math.isfinite(initial):
            raise ValueError(f"{key}: {value!r} is not a schedule; write a number or 'lin_<initial value>'")
        return LinearSchedule(initial)
    if not _is_number(value):
        raise ValueError(f"{key} must be a number or 'lin_<initial value>', got {value!r}")
    return float(value)


@dataclasses.dataclass
class TrainConfig:
    """One env id's training configuration, validated."""

    env_id: str
    entry: dict[str, Any]
    """The id's hyperparameters as read, with ``default`` filled in (the zoo's format)."""
    rtg: dict[str, Any]
    """rtg's own settings for the id (``env_kwargs``, evaluation and checkpoint frequencies)."""

    @property
    def n_envs(self) -> int:
        return int(self.entry.get("n_envs", 1))

    @property
    def n_timesteps(self) -> int:
        return int(self.entry["n_timesteps"])

    @property
    def normalize_kwargs(self) -> dict[str, Any] | None:
        """VecNormalize's arguments, or None for no normalization."""
        value = self.entry.get("normalize", False)
        if value is False:
            return None
        kwargs = {} if value is True else dict(value)
        kwargs.setdefault("gamma", self.entry.get("gamma", 0.99))
        return kwargs

    @property
    def algo(self) -> str:
        """The algorithm (:data:`~rough_terrain_gym.agents.algorithms.ALGOS`): rtg's ``algo``, PPO by default."""
        return algo_of(self.rtg)

    def model_kwargs(self) -> dict[str, Any]:
        """The algorithm's constructor arguments (schedules as callables, policy_kwargs
        resolved; the off-policy exploration noise is :meth:`action_noise`'s)."""
        kwargs = {key: self.entry[key] for key in CONSTRUCTOR_KEYS[self.algo] if key in self.entry}
        for key in SCHEDULE_KEYS:
            if kwargs.get(key) is not None:
                kwargs[key] = _schedule(key, kwargs[key])
        for key in WHOLE_KEYS:  # YAML's !!float 1e5 is a float: stable-baselines3 sizes arrays by these
            if isinstance(kwargs.get(key), float):
                kwargs[key] = int(kwargs[key])
        if isinstance(kwargs.get("train_freq"), list):
            kwargs["train_freq"] = (int(kwargs["train_freq"][0]), kwargs["train_freq"][1])
        kwargs["policy_kwargs"] = policy_kwargs(self.entry.get("policy_kwargs", {}))
        return kwargs

    def action_noise(self, action_dim: int) -> Any:
        """The off-policy algorithms' exploration noise (the zoo's ``noise_type``, ``noise_std``), or None."""
        if self.entry.get("noise_type") is None:
            return None
        from stable_baselines3.common.noise import NormalActionNoise

        std = float(self.entry.get("noise_std", 0.1))
        return NormalActionNoise(np.zeros(action_dim), std * np.ones(action_dim))

    @property
    def env_kwargs(self) -> dict[str, Any]:
        return dict(self.rtg.get("env_kwargs", {}))

    @property
    def env_wrapper(self) -> str | None:
        """The wrapper the policy acts through (:data:`~rough_terrain_gym.agents.wrappers.ENV_WRAPPERS`), or None."""
        return self.entry.get("env_wrapper")

    @property
    def eval_env_kwargs(self) -> dict[str, Any]:
        return {**self.env_kwargs, **self.rtg.get("eval_env_kwargs", {})}


def policy_kwargs(raw: dict[str, Any]) -> dict[str, Any]:
    """``policy_kwargs`` from data: an activation is named (``"tanh"``, ``"relu"``, ...)."""
    import torch.nn as nn

    out = dict(raw)
    if "activation_fn" in out:
        name = out["activation_fn"]
        classes = {"tanh": nn.Tanh, "relu": nn.ReLU, "elu": nn.ELU, "leaky_relu": nn.LeakyReLU}
        if not isinstance(name, str) or name not in classes:
            raise ValueError(f"policy_kwargs.activation_fn must be one of {list(ACTIVATIONS)}, got {name!r}")
        out["activation_fn"] = classes[name]
    return out


def _check_layers(env_id: str, key: str, layers: Any) -> None:
    if not isinstance(layers, list) or len(layers) > MAX_LAYERS:
        raise ValueError(f"{env_id}: {key} must be a list of at most {MAX_LAYERS} layer widths, got {layers!r:.80}")
    for width in layers:
        if isinstance(width, bool) or not isinstance(width, int) or not 1 <= width <= MAX_UNITS:
            raise ValueError(f"{env_id}: {key} layer widths must be whole numbers 1 to {MAX_UNITS}, got {width!r:.80}")


def _check_policy_kwargs(env_id: str, kwargs: Any, algo: str = DEFAULT_ALGO) -> None:
    if isinstance(kwargs, str):
        raise ValueError(
            f"{env_id}: policy_kwargs is the string {kwargs!r}; rtg evaluates no strings, write a mapping "
            "such as {net_arch: [64, 64]}"
        )
    if not isinstance(kwargs, dict):
        raise ValueError(f"{env_id}: policy_kwargs must be a mapping, got {kwargs!r:.80}")
    unknown = sorted(set(kwargs) - POLICY_KWARGS_KEYS[algo], key=str)
    if unknown:
        raise ValueError(f"{env_id}: unknown policy_kwargs entry {unknown[0]!r} for {algo}")
    arch = kwargs.get("net_arch", [])
    if isinstance(arch, dict):
        parts = NET_ARCH_PARTS[algo]
        odd = sorted(set(arch) - set(parts), key=str)
        if odd:
            raise ValueError(f"{env_id}: policy_kwargs.net_arch may have {' and '.join(parts)}, not {odd[0]!r}")
        for key, layers in arch.items():
            _check_layers(env_id, f"policy_kwargs.net_arch.{key}", layers)
    else:
        _check_layers(env_id, "policy_kwargs.net_arch", arch)
    if "log_std_init" in kwargs and not _is_number(kwargs["log_std_init"]):
        raise ValueError(f"{env_id}: policy_kwargs.log_std_init must be a number, got {kwargs['log_std_init']!r:.80}")
    for key in ("ortho_init", "squash_output", "full_std"):
        if key in kwargs and not isinstance(kwargs[key], bool):
            raise ValueError(f"{env_id}: policy_kwargs.{key} must be true or false, got {kwargs[key]!r:.80}")
    if "n_critics" in kwargs:
        _check_whole(env_id, kwargs, "n_critics", 2, 1, MAX_CRITICS)
    policy_kwargs(kwargs)


def _check_whole(env_id: str, entry: dict[str, Any], key: str, default: Any, low: int, high: float) -> None:
    value = entry.get(key, default)
    ok = _is_number(value) and value == int(value)
    if not ok or value < 1:
        raise ValueError(f"{env_id}: {key} must be a positive whole number, got {value!r:.80}")
    if value < low or value > high:
        raise ValueError(f"{env_id}: {key} must be from {low} to {high:g}, got {value!r}")


def _check_entry(env_id: str, entry: dict[str, Any], algo: str = DEFAULT_ALGO) -> None:
    """The rules every set of ``algo``'s hyperparameters passes, from a config file, a resumed
    run's sidecar or a model file's: nothing in it is evaluated, and what it makes rtg allocate
    is bounded."""
    if not isinstance(entry, dict):
        raise ValueError(f"{env_id}: the hyperparameters must be a mapping, got {entry!r:.80}")
    extra = NOISE_KEYS if algo in OFF_POLICY else set()
    unknown = sorted(set(entry) - ZOO_KEYS - CONSTRUCTOR_KEYS[algo] - extra, key=str)
    if unknown:
        raise ValueError(f"{env_id}: unknown hyperparameter {unknown[0]!r} for {algo}")
    if entry.get("policy", "MlpPolicy") != "MlpPolicy":
        raise ValueError(f"{env_id}: policy must be 'MlpPolicy', got {entry['policy']!r:.80}")
    check_env_wrapper(env_id, entry.get("env_wrapper"))
    _check_whole(env_id, entry, "n_envs", 1, 1, MAX_N_ENVS)
    _check_whole(env_id, entry, "n_timesteps", 1, 1, 1e15)
    if algo in OFF_POLICY:
        _check_off_policy(env_id, entry, algo)
    else:
        _check_ppo(env_id, entry)
    for key in ("use_sde", "use_sde_at_warmup"):
        if key in entry and not isinstance(entry[key], bool):
            raise ValueError(f"{env_id}: {key} must be true or false, got {entry[key]!r:.80}")
    if "sde_sample_freq" in entry:
        value = entry["sde_sample_freq"]
        if isinstance(value, bool) or not isinstance(value, int) or value < -1:
            raise ValueError(f"{env_id}: sde_sample_freq must be a whole number >= -1, got {value!r:.80}")
    if "stats_window_size" in entry:
        _check_whole(env_id, entry, "stats_window_size", 100, 1, 10**6)
    normalize = entry.get("normalize", False)
    if isinstance(normalize, str):
        raise ValueError(
            f"{env_id}: normalize is the string {normalize!r}; rtg evaluates no strings, write a mapping "
            "such as {norm_obs: true, norm_reward: false}"
        )
    if isinstance(normalize, dict):
        unknown = sorted(set(normalize) - NORMALIZE_KEYS, key=str)
        if unknown:
            raise ValueError(f"{env_id}: unknown normalize argument {unknown[0]!r}")
        for key, value in normalize.items():
            if (key.startswith("norm_") and not isinstance(value, bool)) or (
                not key.startswith("norm_") and not (_is_number(value) and value > 0)
            ):
                raise ValueError(f"{env_id}: normalize.{key} has the bad value {value!r:.80}")
    elif not isinstance(normalize, bool):
        raise ValueError(f"{env_id}: normalize must be true, false or a mapping, got {normalize!r:.80}")
    _check_policy_kwargs(env_id, entry.get("policy_kwargs", {}), algo)


def _check_ppo(env_id: str, entry: dict[str, Any]) -> None:
    _check_whole(env_id, entry, "n_steps", 2048, 1, MAX_ROLLOUT)
    _check_whole(env_id, entry, "batch_size", 64, 1, MAX_ROLLOUT)
    _check_whole(env_id, entry, "n_epochs", 10, 1, 10_000)
    rollout = int(entry.get("n_steps", 2048)) * int(entry.get("n_envs", 1))
    if rollout > MAX_ROLLOUT:
        raise ValueError(f"{env_id}: n_steps * n_envs is {rollout}, more than the {MAX_ROLLOUT} rtg allows")
    if entry.get("normalize_advantage", True) and entry.get("batch_size", 64) < 2:
        raise ValueError(f"{env_id}: batch_size must be at least 2 when advantages are normalized")
    for key in SCHEDULE_KEYS:
        if key in entry and not (key == "clip_range_vf" and entry[key] is None):
            _schedule(f"{env_id}: {key}", entry[key])
    for key in NUMBER_KEYS:
        if key in entry and not _is_number(entry[key]):
            raise ValueError(f"{env_id}: {key} must be a number, got {entry[key]!r:.80}")
    if "normalize_advantage" in entry and not isinstance(entry["normalize_advantage"], bool):
        raise ValueError(
            f"{env_id}: normalize_advantage must be true or false, got {entry['normalize_advantage']!r:.80}"
        )
    if entry.get("target_kl") is not None and not (_is_number(entry["target_kl"]) and entry["target_kl"] > 0):
        raise ValueError(f"{env_id}: target_kl must be a positive number or null, got {entry['target_kl']!r:.80}")


def _check_off_policy(env_id: str, entry: dict[str, Any], algo: str) -> None:
    """SAC's and TD3's hyperparameters (stable-baselines3's types; the zoo's noise keys)."""
    _check_whole(env_id, entry, "buffer_size", 1_000_000, 1, 10**7)
    _check_whole(env_id, entry, "batch_size", 256, 1, MAX_ROLLOUT)
    learning_starts = entry.get("learning_starts", 100)
    if not (_is_number(learning_starts) and learning_starts == int(learning_starts) and learning_starts >= 0):
        raise ValueError(f"{env_id}: learning_starts must be a whole number >= 0, got {learning_starts!r:.80}")
    if "learning_rate" in entry:
        _schedule(f"{env_id}: learning_rate", entry["learning_rate"])
    for key in OFF_POLICY_NUMBER_KEYS:
        if key in entry and not (_is_number(entry[key]) and entry[key] >= 0):
            raise ValueError(f"{env_id}: {key} must be a number >= 0, got {entry[key]!r:.80}")
    if not 0 < entry.get("tau", 0.005) <= 1:
        raise ValueError(f"{env_id}: tau must be in (0, 1], got {entry['tau']!r}")
    frequency = entry.get("train_freq", 1)
    if isinstance(frequency, list):
        if len(frequency) != 2 or frequency[1] not in ("step", "episode"):
            raise ValueError(f"{env_id}: train_freq must be N or [N, 'step' | 'episode'], got {frequency!r:.80}")
        frequency = frequency[0]
    if isinstance(frequency, bool) or not isinstance(frequency, int) or not 1 <= frequency <= MAX_ROLLOUT:
        raise ValueError(f"{env_id}: train_freq must be a whole number from 1 to {MAX_ROLLOUT}, got {frequency!r:.80}")
    steps = entry.get("gradient_steps", 1)
    if isinstance(steps, bool) or not isinstance(steps, int) or not (steps == -1 or 1 <= steps <= 10_000):
        raise ValueError(f"{env_id}: gradient_steps must be -1 or a whole number from 1 to 10000, got {steps!r:.80}")
    for key in ("target_update_interval", "policy_delay"):
        if key in entry:
            _check_whole(env_id, entry, key, 1, 1, 10**6)
    if "ent_coef" in entry:
        value = entry["ent_coef"]
        if isinstance(value, str):
            kind, _, initial = value.partition("_")
            try:
                ok = kind == "auto" and (not initial or math.isfinite(float(initial)) and float(initial) > 0)
            except ValueError:
                ok = False
            if not ok:
                raise ValueError(f"{env_id}: ent_coef must be a number, 'auto' or 'auto_<initial>', got {value!r:.80}")
        elif not (_is_number(value) and value >= 0):
            raise ValueError(f"{env_id}: ent_coef must be a number, 'auto' or 'auto_<initial>', got {value!r:.80}")
    if "target_entropy" in entry and entry["target_entropy"] != "auto" and not _is_number(entry["target_entropy"]):
        raise ValueError(f"{env_id}: target_entropy must be a number or 'auto', got {entry['target_entropy']!r:.80}")
    if entry.get("noise_type") is not None and entry["noise_type"] not in NOISE_TYPES:
        raise ValueError(
            f"{env_id}: noise_type must be one of {list(NOISE_TYPES)} or null, got {entry['noise_type']!r:.80}"
        )


def _check_rtg(env_id: str, rtg: dict[str, Any]) -> None:
    """rtg's own settings, from a config file or a sidecar."""
    if not isinstance(rtg, dict):
        raise ValueError(f"{env_id}: rtg settings must be a mapping, got {rtg!r:.80}")
    unknown = sorted(set(rtg) - RTG_KEYS, key=str)
    if unknown:
        raise ValueError(f"{env_id}: unknown rtg setting {unknown[0]!r}; choose from {sorted(RTG_KEYS)}")
    check_algo(f"{env_id}: rtg", algo_of(rtg))
    for key in ("env_kwargs", "eval_env_kwargs"):
        check_env_kwargs(env_id, rtg.get(key, {}), f"{env_id}: rtg.{key}")
    check_pretrain(env_id, rtg.get("pretrain"))
    for key in ("eval_freq", "eval_episodes", "checkpoint_freq"):
        value = rtg.get(key, 1)
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ValueError(f"{env_id}: rtg.{key} must be a whole number >= 1, got {value!r:.80}")


def load_config(env_id: str, path: str | Path | None = None, algo: str | None = None) -> TrainConfig:
    """Read ``env_id``'s entry of a config file (by default the packaged one of ``algo``,
    ``configs/ppo.yml`` where that is not given either).

    :param algo: the algorithm the file must be for (its ``rtg:`` ``algo``, PPO where it names
        none); ValueError if it is for another.
    """
    if algo is not None:
        check_algo("algo", algo)
    path = Path(path) if path is not None else default_config_path(algo or DEFAULT_ALGO)
    if not path.is_file():
        raise ValueError(f"config file {path} does not exist")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as err:
        raise ValueError(f"config file {path} is not valid YAML: {str(err).splitlines()[0]}") from None
    except (UnicodeDecodeError, RecursionError) as err:
        raise ValueError(f"config file {path} could not be read: {str(err).splitlines()[0]}") from None
    if not isinstance(data, dict):
        raise ValueError(f"config file {path} must map env ids to hyperparameters")
    if env_id not in data and "default" not in data:
        raise ValueError(f"config file {path} has no entry for {env_id!r} and no 'default' entry")
    for key in ("default", env_id):
        if not isinstance(data.get(key) or {}, dict):
            raise ValueError(f"config file {path}: {key} must map hyperparameter names to values")
    entry = {**(data.get("default") or {}), **(data.get(env_id) or {})}
    rtg_all = data.get("rtg") or {}
    if not isinstance(rtg_all, dict) or not all(isinstance(rtg_all.get(k) or {}, dict) for k in ("default", env_id)):
        raise ValueError(f"config file {path}: rtg must map env ids to rtg settings")
    rtg = {**(rtg_all.get("default") or {}), **(rtg_all.get(env_id) or {})}
    _check_rtg(env_id, rtg)
    if algo is not None and algo_of(rtg) != algo:
        raise ValueError(f"config file {path} trains {algo_of(rtg)} (its rtg algo), not {algo}")
    _check_entry(env_id, entry, algo_of(rtg))
    return TrainConfig(env_id, entry, rtg)


def check_sidecar(sidecar: dict[str, Any], path: Path) -> None:
    """A sidecar's settings pass the rules a config's do (its field types are checked by
    :func:`rough_terrain_gym.agents.artifacts.check_sidecar_fields`)."""
    env_id = sidecar["env_id"]
    try:
        _check_rtg(env_id, sidecar["rtg"])
        _check_entry(env_id, sidecar["hyperparams"], algo_of(sidecar["rtg"]))
        check_env_kwargs(env_id, sidecar["env_kwargs"], f"{env_id}: env_kwargs")
        for where, kwargs in (
            ("env_kwargs", sidecar["env_kwargs"]),
            ("rtg.env_kwargs", sidecar["rtg"].get("env_kwargs", {})),
            ("rtg.eval_env_kwargs", sidecar["rtg"].get("eval_env_kwargs", {})),
        ):
            _names_no_local_file(kwargs, f"{env_id}: {where}")
    except ValueError as err:
        raise ModelFileError(f"sidecar {path}: {err}") from None
    # Weights trained on normalized observations act wrongly on raw ones, and the other way round.
    normalized = TrainConfig(env_id, sidecar["hyperparams"], sidecar["rtg"]).normalize_kwargs is not None
    if normalized != (sidecar.get("normalization") is not None):
        has = "has a" if sidecar.get("normalization") is not None else "has no"
        raise ModelFileError(
            f"sidecar {path}: normalize is {sidecar['hyperparams'].get('normalize', False)!r} but the bundle "
            f"{has} normalization file"
        )


# ---------------------------------------------------------------------- environments
@functools.cache
def _constructor_parameters(env_id: str) -> frozenset[str]:
    """The keyword arguments of the class our registration names for ``env_id``."""
    import inspect

    from gymnasium.envs.registration import load_env_creator

    qualified_id(env_id)  # one of ours, and so registered by the import above
    creator = load_env_creator(gym.spec(env_id).entry_point)
    names = {
        name
        for name, p in inspect.signature(creator).parameters.items()
        if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)
    }
    return frozenset(names - {"self", "render_mode"})  # training and model files never render


def check_env_kwargs(env_id: str, kwargs: Any, where: str) -> None:
    """Env keyword arguments are plain JSON values, and each names an argument of our env's
    constructor: none reaches ``gym.make``'s own arguments or anything else."""
    if not isinstance(kwargs, dict):
        raise ValueError(f"{where} must be a mapping, got {kwargs!r:.80}")
    check_plain_json(kwargs, where)
    allowed = _constructor_parameters(env_id)
    unknown = sorted(set(kwargs) - allowed)
    if unknown:
        raise ValueError(f"{where}: {unknown[0]!r} is not an argument of {env_id}; choose from {sorted(allowed)}")


def _names_no_local_file(kwargs: dict[str, Any], where: str) -> None:
    """A model file may not make rtg read the loading machine's files: a vehicle set must be a
    shipped one and a terrain inline or from the library, never a path."""
    from rough_terrain_gym.envs.traverse.vehicle import VEHICLES

    vehicle_set = kwargs.get("vehicle_set")
    if vehicle_set is not None and vehicle_set not in VEHICLES:
        raise ValueError(f"{where}: vehicle_set {vehicle_set!r:.80} is not a shipped set {sorted(VEHICLES)}")
    terrain = kwargs.get("terrain")
    if isinstance(terrain, str) and (terrain.lower().endswith(".csv") or "/" in terrain or os.sep in terrain):
        raise ValueError(f"{where}: terrain {terrain!r:.80} names a file; a model file may name library terrains only")


def make_env(env_id: str, env_kwargs: dict[str, Any]) -> gym.Env:
    """One env made from checked kwargs, through the module-qualified id."""
    check_env_kwargs(env_id, env_kwargs, f"{env_id}: env kwargs")
    try:
        return gym.make(qualified_id(env_id), **env_kwargs)
    except TypeError as err:  # a value of the wrong type deep in a constructor
        raise ValueError(f"{env_id}: env kwargs {env_kwargs!r:.200} are not accepted: {err}") from None


def make_vec_env(
    env_id: str,
    n_envs: int,
    seed: int,
    env_kwargs: dict[str, Any],
    vec_env: str = "dummy",
    monitor_dir: Any = None,
    start_method: str | None = None,
    env_wrapper: str | None = None,
) -> Any:
    """``n_envs`` Monitor-wrapped copies of the env, seeded ``seed``, ``seed + 1``, ...

    :param vec_env: one of :data:`VEC_ENVS`; ``native`` gives the same steps as ``dummy``
        (the same observations, rewards, dones and infos for the same seed and actions) from
        the id's vector env, its Monitor files ``0.monitor.csv``, ... in ``monitor_dir`` as well.
    :param start_method: SubprocVecEnv's (``fork``, ``forkserver``, ``spawn``; default
        stable-baselines3's).
    :param env_wrapper: a name of :data:`~rough_terrain_gym.agents.wrappers.ENV_WRAPPERS` the
        policy acts through, applied to the whole vector env, or None.
    """
    venv = _make_plain_vec_env(env_id, n_envs, seed, env_kwargs, vec_env, monitor_dir, start_method)
    if env_wrapper is None:
        return venv
    check_env_wrapper(env_id, env_wrapper)
    one = make_env(env_id, env_kwargs)
    try:
        return wrap_vec_env(venv, env_wrapper, one)
    finally:
        one.close()


def _make_plain_vec_env(
    env_id: str,
    n_envs: int,
    seed: int,
    env_kwargs: dict[str, Any],
    vec_env: str,
    monitor_dir: Any,
    start_method: str | None,
) -> Any:
    """:func:`make_vec_env` without a wrapper."""
    from stable_baselines3.common.env_util import make_vec_env as sb3_make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    classes = {"dummy": DummyVecEnv, "subproc": SubprocVecEnv}
    if vec_env not in VEC_ENVS:
        raise ValueError(f"vec_env must be one of {list(VEC_ENVS)}, got {vec_env!r:.80}")
    check_env_kwargs(env_id, env_kwargs, f"{env_id}: env kwargs")
    if vec_env == "native":
        from rough_terrain_gym.agents.native_vec import make_native_vec_env

        _check_native(env_id)
        return make_native_vec_env(qualified_id(env_id), n_envs, seed, env_kwargs, monitor_dir)
    vec_env_kwargs = {"start_method": start_method} if vec_env == "subproc" and start_method else None
    return sb3_make_vec_env(
        qualified_id(env_id),
        n_envs=n_envs,
        seed=seed,
        env_kwargs=env_kwargs,
        vec_env_cls=classes[vec_env],
        vec_env_kwargs=vec_env_kwargs,
        monitor_dir=None if monitor_dir is None else str(monitor_dir),
    )


def native_vec_env_ids() -> tuple[str, ...]:
    """Our ids whose registration names a native vector env (``vector_entry_point``)."""
    return tuple(i for i in envs.ENV_IDS if gym.spec(i).vector_entry_point is not None)


def _check_native(env_id: str) -> None:
    """``vec_env="native"`` needs a native vector env: refused for ids without one."""
    if envs.registered_id(env_id) not in native_vec_env_ids():
        raise ValueError(
            f"vec_env 'native' needs a native vector env, and {envs.registered_id(env_id)} has none "
            f"(ids with one: {', '.join(native_vec_env_ids())}); use vec_env 'dummy' or 'subproc'"
        )


def _wrap_normalize(venv: Any, config: TrainConfig, training: bool) -> Any:
    from stable_baselines3.common.vec_env import VecNormalize

    kwargs = config.normalize_kwargs
    if kwargs is None:
        return venv
    if not training:
        kwargs = {**kwargs, "norm_reward": False, "training": False}
    return VecNormalize(venv, **kwargs)


def policy_parameter_count(
    observation_space: Any, action_space: Any, entry: dict[str, Any], algo: str = DEFAULT_ALGO
) -> int:
    """An upper bound (exact without gSDE) on the parameters of the MlpPolicy that ``entry``
    builds for these spaces, counted without building it: PPO's actor and value networks; SAC's
    and TD3's actor, critics and the target copies."""
    from gymnasium.spaces.utils import flatdim

    obs_dim, act_dim = flatdim(observation_space), flatdim(action_space)
    default = [64, 64] if algo == "ppo" else [256, 256] if algo == "sac" else [400, 300]
    parts = NET_ARCH_PARTS[algo]
    arch = entry.get("policy_kwargs", {}).get("net_arch", dict.fromkeys(parts, default))
    pi, other = (arch.get(parts[0], []), arch.get(parts[1], [])) if isinstance(arch, dict) else (arch, arch)

    def mlp(inputs: int, widths: list[int]) -> tuple[int, int]:
        count, previous = 0, inputs
        for width in widths:
            count, previous = count + (previous + 1) * width, width
        return count, previous

    (n_pi, last_pi) = mlp(obs_dim, pi)
    if algo == "ppo":
        n_vf, last_vf = mlp(obs_dim, other)
        log_std = last_pi * act_dim if entry.get("use_sde", False) else act_dim
        return n_pi + n_vf + (last_pi + 1) * act_dim + (last_vf + 1) + log_std
    n_q, last_q = mlp(obs_dim + act_dim, other)
    critics = int(entry.get("policy_kwargs", {}).get("n_critics", 2)) * (n_q + last_q + 1)
    heads = (last_pi + 1) * act_dim * (2 if algo == "sac" else 1)
    if entry.get("use_sde", False):
        heads += last_pi * act_dim * (act_dim + 1)
    actors = 1 if algo == "sac" else 2  # TD3 keeps a target actor
    return actors * (n_pi + heads) + 2 * critics


def _check_policy_size(config: TrainConfig, observation_space: Any, action_space: Any) -> None:
    from gymnasium.spaces.utils import flatdim

    count = policy_parameter_count(observation_space, action_space, config.entry, config.algo)
    if count > MAX_POLICY_PARAMETERS:
        raise ValueError(
            f"{config.env_id}: policy_kwargs.net_arch makes a policy of {count:,} parameters, more than the "
            f"{MAX_POLICY_PARAMETERS:,} rtg allows"
        )
    if config.algo in OFF_POLICY:
        per_step = 2 * flatdim(observation_space) + flatdim(action_space)
        floats = int(config.entry.get("buffer_size", 1_000_000)) * config.n_envs * per_step
        if floats > MAX_REPLAY_FLOATS:
            raise ValueError(
                f"{config.env_id}: buffer_size {config.entry.get('buffer_size', 1_000_000)} makes a replay buffer of "
                f"{floats:,} floats, more than the {MAX_REPLAY_FLOATS:,} rtg allows"
            )


def _env_spaces(config: TrainConfig) -> tuple[Any, Any]:
    """The training env's spaces, after making the training and evaluation envs once each (a
    bad env kwarg is refused now, not after the run folder exists) and checking the policy's
    size against them."""
    spaces = None
    for kwargs in (config.env_kwargs, config.eval_env_kwargs):
        env = make_env(config.env_id, kwargs)
        try:
            spaces = spaces or (env.observation_space, env.action_space)
        finally:
            env.close()
    _check_policy_size(config, *spaces)
    return spaces


# ---------------------------------------------------------------------- callbacks
def critic_warmup(steps: int, algo: str) -> Any:
    """A callback under which, until the run has taken ``steps`` env steps (over all envs,
    counted from its start, so a resumed run keeps the schedule), every update leaves the acting
    parameters (:func:`algorithms.acting_parameters`: the actor, and PPO's log std) as they are
    and fits the critic alone: ``pretrain.critic_warmup``. Each update's rollout decides:
    one that ends at or before ``steps`` updates the critic only."""
    from stable_baselines3.common.callbacks import BaseCallback

    from rough_terrain_gym.agents.algorithms import acting_parameters

    class CriticWarmup(BaseCallback):
        def _hold(self) -> None:
            # An optimizer skips a parameter whose gradient is None, Adam's moments too.
            learning = self.model.num_timesteps > steps
            for parameter in acting_parameters(algo, self.model.policy):
                parameter.requires_grad_(learning)

        def _on_training_start(self) -> None:
            self._hold()

        def _on_rollout_end(self) -> None:
            self._hold()

        def _on_step(self) -> bool:
            return True

    return CriticWarmup()


def frozen_observation_normalization(venv: Any) -> Any:
    """A callback that holds ``venv``'s observation normalization statistics as they are now,
    for the runs it is passed to (VecNormalize updates them at every step in training, and at
    the reset a run starts with): after cloning, the clone's inputs stay those it was fitted on.
    ``pretrain.freeze_normalization``. They are put back after each step, so a step is normalized
    with them updated by that one step's observations, a drift of under 1e-4 of their weight
    after 200,000 states; the returns' normalization goes on. ``venv`` None, or one that does
    not normalize observations: nothing to hold."""
    from stable_baselines3.common.callbacks import BaseCallback

    rms = venv.obs_rms if venv is not None and venv.norm_obs else None
    held = None if rms is None else (rms.mean.copy(), rms.var.copy(), rms.count)

    class FrozenObservationNormalization(BaseCallback):
        def _put_back(self) -> None:
            if held is not None:
                rms.mean, rms.var, rms.count = held[0].copy(), held[1].copy(), held[2]

        def _on_training_start(self) -> None:
            self._put_back()

        def _on_step(self) -> bool:
            self._put_back()
            return True

    return FrozenObservationNormalization()


def _callbacks(run_dir: Path, config: TrainConfig, meta: dict[str, Any], total: int, seed: int, show: bool) -> Any:
    from stable_baselines3.common.callbacks import BaseCallback, CallbackList, EvalCallback

    class SaveBundle(BaseCallback):
        """Saves the best model and its normalization as the bundle ``stem``, with the mean
        return that made it the best (a resume takes its bar from there)."""

        def __init__(self, stem: Path) -> None:
            super().__init__()
            self.stem = stem

        def _on_step(self) -> bool:
            best = {**meta, "eval_mean_reward": float(self.parent.best_mean_reward)}
            save_bundle(self.stem, self.model, best, self.model.get_vec_normalize_env())
            return True

    class Checkpoints(BaseCallback):
        """A checkpoint at the first step at or past each multiple of ``every`` (steps over all
        envs, counted from the run's start, so a resumed run keeps the schedule)."""

        def __init__(self, every: int) -> None:
            super().__init__()
            self.every = every
            self.next_at = every

        def _on_training_start(self) -> None:
            self.next_at = next_multiple(self.model.num_timesteps, self.every)

        def _on_step(self) -> bool:
            if self.model.num_timesteps >= self.next_at:
                stem = run_dir / "checkpoints" / f"step_{self.model.num_timesteps:09d}"
                save_bundle(stem, self.model, meta, self.model.get_vec_normalize_env())
                save_replay(run_dir, self.model)
                self.next_at = next_multiple(self.model.num_timesteps, self.every)
            return True

    class Progress(BaseCallback):
        """The step counter on stderr, its postfix the latest held-out evaluation (mean return
        and the step it was made at, ``eval 123.4 @ 50k``; a resumed run's from its history)
        and the mean return of the latest training episodes (``train 98.7``: the Monitor's
        returns over the last ``stats_window_size`` episodes, stable-baselines3's
        ``rollout/ep_rew_mean``), each shown once it exists."""

        def __init__(self, evaluation: Any) -> None:
            super().__init__()
            self.bar = None
            self.evaluation = evaluation
            self.returns: Any = None
            self.evaluated = 0  # evaluations shown so far

        def _on_training_start(self) -> None:
            from collections import deque

            from tqdm import tqdm

            self.bar = tqdm(
                total=total,
                initial=self.model.num_timesteps,
                desc="timesteps",
                unit="step",
                unit_scale=True,  # 450k/1.00M
                # No rate: the postfix fits an 80-column terminal beside the counts and times.
                bar_format="{desc}: {percentage:3.0f}%|{bar}| {n_fmt}/{total_fmt} [{elapsed}<{remaining}{postfix}]",
                file=sys.stderr,
                leave=False,  # as the CLI's other bars: what stays is the result, or one error line
            )
            self.returns = deque(maxlen=getattr(self.model, "_stats_window_size", 100))
            self._show(refresh=True)

        def postfix(self) -> str:
            parts = []
            steps, results = self.evaluation.evaluations_timesteps, self.evaluation.evaluations_results
            if steps:
                parts.append(f"eval {float(np.mean(results[-1])):.1f} @ {short_steps(int(steps[-1]))}")
            if self.returns:
                parts.append(f"train {float(np.mean(self.returns)):.1f}")
            return ", ".join(parts)

        def _show(self, refresh: bool) -> None:
            self.evaluated = len(self.evaluation.evaluations_timesteps)
            self.bar.set_postfix_str(self.postfix(), refresh=refresh)

        def _on_step(self) -> bool:
            ended = [info["episode"]["r"] for info in self.locals.get("infos", ()) if "episode" in info]
            self.returns.extend(float(r) for r in ended)
            evaluated = len(self.evaluation.evaluations_timesteps) != self.evaluated
            if evaluated or ended:
                self._show(refresh=False)  # drawn with the count, at tqdm's next redraw...
            self.bar.update(self.model.num_timesteps - self.bar.n)
            if evaluated:
                self.bar.refresh()  # ...but an evaluation is news: drawn now
            return True

        def _on_training_end(self) -> None:
            self.bar.close()

        def erase(self) -> None:
            """Take the bar off the screen if learn stopped early (an error, Ctrl-C) and so never
            ended training: what follows is the one-line report."""
            if self.bar is not None:
                self.bar.close()

    class AtomicEvalCallback(EvalCallback):
        """EvalCallback whose ``evaluations.npz`` is always whole, evaluating on the run's own
        step count.

        stable-baselines3 (2.9.2) ``np.savez``-es the whole history straight onto the path at
        each evaluation, so a kill mid-write leaves a torn file; here it writes into memory
        (``np.savez`` takes a file object as it takes a path) and the bytes go through the
        atomic writer.

        It evaluates every ``n_calls % eval_freq`` calls of its own, which restart at 0 in each
        session: a run evaluated every 100k steps and resumed at 87k would evaluate at 187k.
        Here an evaluation falls at the first step at or past each multiple of ``every`` (steps
        over all envs, counted from the run's start), whatever step a session starts from. A
        multiple that a resumed run starts past unevaluated (Ctrl-C or a kill during that
        evaluation, after the model was saved) is evaluated before the session's first step."""

        def __init__(self, *args: Any, evaluations_path: Path, every: int, **kwargs: Any) -> None:
            # eval_freq=1: stable-baselines3's own test (n_calls % eval_freq == 0) always passes;
            # _on_step decides.
            super().__init__(*args, log_path=None, eval_freq=1, **kwargs)
            self.evaluations_path = evaluations_path
            self.every = every
            self.next_at = every

        def _init_callback(self) -> None:
            import warnings

            with warnings.catch_warnings():
                # Evaluation runs in this process by design, whatever the training envs' class.
                warnings.filterwarnings("ignore", message="Training and eval env are not of the same type")
                super()._init_callback()

        def _on_training_start(self) -> None:
            super()._on_training_start()
            steps = self.model.num_timesteps
            self.next_at = next_multiple(steps, self.every)
            due = steps // self.every * self.every
            if due > 0 and self.evaluations_timesteps and self.evaluations_timesteps[-1] < due:
                self._evaluate()

        def _on_step(self) -> bool:
            if self.num_timesteps < self.next_at:
                return True
            self.next_at = next_multiple(self.num_timesteps, self.every)
            return self._evaluate()

        def _evaluate(self) -> bool:
            sink = io.BytesIO()
            self.log_path = sink
            try:
                keep_going = super()._on_step()
            finally:
                self.log_path = None
            if sink.tell():
                artifacts.atomic_write_bytes(self.evaluations_path, sink.getvalue())
            return keep_going

    evaluation = AtomicEvalCallback(
        _wrap_normalize(
            make_vec_env(
                config.env_id, 1, seed + EVAL_SEED_OFFSET, config.eval_env_kwargs, env_wrapper=config.env_wrapper
            ),
            config,
            training=False,
        ),
        evaluations_path=run_dir / "eval" / "evaluations.npz",
        callback_on_new_best=SaveBundle(run_dir / "best"),
        n_eval_episodes=int(config.rtg.get("eval_episodes", 10)),
        every=int(config.rtg.get("eval_freq", 50_000)),
        deterministic=True,
        verbose=0,
    )
    _continue_evaluations(evaluation, run_dir / "eval" / "evaluations.npz", run_dir / "best.json")
    callbacks = [Checkpoints(int(config.rtg.get("checkpoint_freq", 50_000))), evaluation]
    if show:
        callbacks.append(Progress(evaluation))
    return CallbackList(callbacks)


def short_steps(steps: int) -> str:
    """A step count in three significant digits: ``64``, ``50k``, ``1.05M``."""
    for unit, size in (("M", 10**6), ("k", 10**3)):
        if steps >= size - size // 2000:  # 999,500 rounds to 1M, not 1e+03k
            return f"{steps / size:.3g}{unit}"
    return str(steps)


def next_multiple(steps: int, every: int) -> int:
    """The first multiple of ``every`` above ``steps``: where the next evaluation or checkpoint
    of a run at ``steps`` falls."""
    return (steps // every + 1) * every


def _warn(message: str) -> None:
    print(f"rtg: warning: {message}", file=sys.stderr)


def _read_plain_npz(path: Path, limit: int) -> dict[str, np.ndarray]:
    """The arrays of an ``.npz`` written by rtg, read without pickle, refused (ValueError, one
    line) when torn, foreign or unpacking to more than ``limit`` bytes."""
    try:
        with zipfile.ZipFile(path) as archive:
            if sum(info.file_size for info in archive.infolist()) > limit:
                raise ValueError(f"it unpacks to more than {limit / 2**20:g} MiB")
        with np.load(path, allow_pickle=False) as data:
            return {key: data[key] for key in data.files}
    except (OSError, EOFError, ValueError, KeyError, zipfile.BadZipFile, zlib.error) as err:
        raise ValueError(str(err).splitlines()[0] if str(err) else type(err).__name__) from None


def read_evaluations(path: Path) -> dict[str, np.ndarray]:
    """An ``evaluations.npz``, checked: ``timesteps`` (n,), ``results`` and ``ep_lengths``
    (n, episodes), finite. Raises ValueError for a torn or foreign file."""
    arrays = _read_plain_npz(path, 64 * 2**20)
    missing = sorted({"timesteps", "results", "ep_lengths"} - set(arrays))
    if missing:
        raise ValueError(f"it has no {missing[0]!r}")
    steps, results, lengths = arrays["timesteps"], arrays["results"], arrays["ep_lengths"]
    if steps.ndim != 1 or steps.dtype.kind not in "iu":
        raise ValueError(f"timesteps has shape {steps.shape} and dtype {steps.dtype}")
    for name, array in (("results", results), ("ep_lengths", lengths)) + (
        (("successes", arrays["successes"]),) if "successes" in arrays else ()
    ):
        if array.ndim != 2 or array.shape[0] != steps.shape[0] or array.dtype.kind not in "iufb":
            raise ValueError(f"{name} has shape {array.shape} and dtype {array.dtype}")
        if not np.all(np.isfinite(array)):
            raise ValueError(f"{name} is not finite")
    return arrays


def _continue_evaluations(callback: Any, path: Path, best_sidecar: Path) -> None:
    """A resumed run's EvalCallback goes on from the evaluations so far: it appends to them
    and only a better mean than the best so far replaces ``best.*``. An unreadable history is
    set aside with a warning and the evaluations start afresh; the best model's own recorded
    mean still sets the bar."""
    bars = []
    if best_sidecar.is_file():
        try:
            reward = parse_json(read_limited(best_sidecar, MAX_SIDECAR_BYTES, "sidecar"), best_sidecar)
            reward = reward.get("eval_mean_reward") if isinstance(reward, dict) else None
        except (OSError, ValueError):
            reward = None
        if _is_number(reward):
            bars.append(float(reward))
    if path.exists():
        try:
            data = read_evaluations(path)
        except ValueError as err:
            aside = path.with_name(path.name + ".unreadable")
            try:
                os.replace(path, aside)
                kept = f"kept as {aside.name}"
            except OSError:
                kept = "left in place"
            _warn(f"{path} is unreadable ({err}); the evaluations start afresh (the file is {kept})")
        else:
            callback.evaluations_timesteps = [int(t) for t in data["timesteps"]]
            callback.evaluations_results = [[float(x) for x in r] for r in data["results"]]
            callback.evaluations_length = [[int(n) for n in r] for r in data["ep_lengths"]]
            if "successes" in data:
                callback.evaluations_successes = [[bool(s) for s in r] for r in data["successes"]]
            if data["results"].size:
                bars.append(float(np.max(np.mean(data["results"], axis=1))))
    if bars:
        callback.best_mean_reward = max(bars)


# ---------------------------------------------------------------------- training
def _versions() -> dict[str, str]:
    import platform

    import gymnasium
    import stable_baselines3
    import torch

    return {
        "python": platform.python_version(),
        "numpy": np.__version__,
        "torch": torch.__version__,
        "gymnasium": gymnasium.__version__,
        "stable_baselines3": stable_baselines3.__version__,
    }


def _logger(run_dir: Path, session: int) -> Any:
    """``progress.csv`` (``progress-N.csv`` for the N-th session of a resumed run, so that no
    session's log overwrites another's), and TensorBoard event files in ``tb/`` when
    tensorboard is installed."""
    from stable_baselines3.common.logger import CSVOutputFormat, Logger, make_output_format

    name = "progress.csv" if session <= 1 else f"progress-{session}.csv"
    outputs = [CSVOutputFormat(str(run_dir / name))]
    if tensorboard_available():
        outputs.append(make_output_format("tensorboard", str(run_dir / "tb")))
    else:
        print(
            "rtg: tensorboard is not installed (pip install 'rough-terrain-gym[train]'); logging to progress.csv only",
            file=sys.stderr,
        )
    return Logger(folder=str(run_dir), output_formats=outputs)


def tensorboard_available() -> bool:
    """Whether TensorBoard logs can be written. Asked first, because stable-baselines3 2.9 says
    it is missing with an AssertionError, not an ImportError, from inside its logger."""
    try:
        import tensorboard  # noqa: F401
        from torch.utils.tensorboard import SummaryWriter  # noqa: F401
    except ImportError:
        return False
    return True


def build_model(config: TrainConfig, venv: Any, seed: int) -> Any:
    """A new model of the config's algorithm on ``venv``."""
    kwargs = config.model_kwargs()
    if config.algo in OFF_POLICY:
        kwargs["action_noise"] = config.action_noise(int(np.prod(venv.action_space.shape)))
    return model_class(config.algo)("MlpPolicy", venv, seed=seed, verbose=0, device="cpu", **kwargs)


def _build_policy(config: TrainConfig, observation_space: Any, action_space: Any) -> Any:
    """The policy (and its optimizers) a model of ``config`` has, with its algorithm's own settings."""
    extra = {"use_sde": bool(config.entry.get("use_sde", False))} if config.algo != "td3" else {}
    return policy_class(config.algo)(
        observation_space,
        action_space,
        lambda _: 0.0,
        **extra,
        **config.model_kwargs()["policy_kwargs"],
    )


@dataclasses.dataclass
class TrainResult:
    run_dir: Path
    num_timesteps: int
    interrupted: bool
    model: Path


class TrainingStopped(OSError):
    """Training stopped because a file of the run could not be written (a full disk, a lost
    mount). ``run.json`` says ``failed`` with the reason wherever it could still be written."""

    def __init__(self, cause: OSError, run_dir: Path, marked: bool) -> None:
        super().__init__(cause.errno, cause.strerror, cause.filename)
        self.cause, self.run_dir, self.marked = cause, run_dir, marked

    def __str__(self) -> str:
        what = f"could not write {self.filename}" if self.filename else "could not write a file of the run"
        reason = self.strerror or str(self.cause) or type(self.cause).__name__
        record = "its run.json says failed" if self.marked else "its run.json could not be updated"
        return f"{what}: {reason}; training stopped ({self.run_dir}: {record})"


def _pretrain_once(
    model: Any, config: TrainConfig, seed: int, run_dir: Path, done_steps: int
) -> tuple[np.ndarray, np.ndarray] | None:
    """Clone the reference into ``model`` unless this run has done so (its ``run.json`` says);
    the collection it fitted, or None where it had cloned before.

    A session cut short while cloning saves its step-0 model all the same, so a resumed run at
    step 0 without the record clones again rather than going on from uncloned weights as if
    they were the recipe's; past step 0 the record is there, since training starts after it."""
    record = _read_run_record(run_dir / "run.json")
    if "pretrain" in record:
        return None
    if done_steps:
        raise ValueError(
            f"run {run_dir} is at step {done_steps} but its run.json records no pretraining, "
            "which its config asks for: it cannot be resumed as that recipe"
        )
    from rough_terrain_gym.agents.imitation import pretrain

    record["pretrain"], data = pretrain(model, config, seed)
    artifacts.atomic_write_bytes(run_dir / "run.json", (json.dumps(record, indent=2) + "\n").encode())
    return data


def run_name(env_id: str, exp: str, seed: int, when: datetime.datetime | None = None) -> str:
    when = when or datetime.datetime.now()
    return f"{env_id}__{exp}__{seed}__{when:%Y%m%d-%H%M%S}"


def check_exp(exp: Any) -> str:
    """An experiment name is one plain path component: it cannot lead out of the runs folder."""
    if not isinstance(exp, str) or not EXP_NAME.fullmatch(exp) or exp in (".", ".."):
        raise ValueError(f"exp must be 1 to 64 letters, digits or '._-' (not '.' or '..'), got {exp!r:.80}")
    return exp


def _whole_number(name: str, value: Any, low: int, high: int | None = None) -> int:
    try:
        if isinstance(value, bool):
            raise TypeError
        number = operator.index(value)
    except TypeError:
        raise ValueError(f"{name} must be a whole number, got {value!r:.80}") from None
    if number < low or (high is not None and number > high):
        span = f"from {low} to {high}" if high is not None else f"at least {low}"
        raise ValueError(f"{name} must be {span}, got {number}")
    return number


def _create_run_dir(out: Path, env_id: str, exp: str, seed: int) -> Path:
    """Make ``out`` and a new run folder in it, named uniquely by ``mkdir`` itself (atomic):
    two runs started in the same second get ``NAME`` and ``NAME-2``. Creating the folder is
    also the test that ``out`` is writable (``os.access`` says yes to root)."""
    if out.exists() and not out.is_dir():
        raise ValueError(f"out {out} is not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise ValueError(f"out {out}: cannot create it ({err.strerror or err})") from None
    base = run_name(env_id, exp, seed)
    for n in range(1, 1000):
        run_dir = out / (base if n == 1 else f"{base}-{n}")
        try:
            run_dir.mkdir()
        except FileExistsError:
            continue
        except OSError as err:
            raise ValueError(f"out {out}: cannot create a run folder there ({err.strerror or err})") from None
        return run_dir
    raise ValueError(f"out {out}: 999 runs named {base} already exist")


def _lock_run(run_dir: Path) -> int | None:
    """Hold ``run.lock`` in ``run_dir`` exclusively (non-blocking): two ``rtg train`` in one
    folder would overwrite each other's checkpoints and logs. Released when the process ends,
    however it ends. Returns the descriptor (None where ``fcntl`` does not exist)."""
    path = run_dir / "run.lock"
    try:
        return artifacts.hold_lock(path)
    except artifacts.LockHeld:
        raise ValueError(f"run folder {run_dir} is in use by another rtg train (it holds the lock {path})") from None
    except OSError as err:
        raise ValueError(f"cannot write in run folder {run_dir} ({err.strerror or err})") from None


def _unlock(fd: int | None) -> None:
    if fd is not None:
        os.close(fd)  # closing the descriptor releases the flock


@dataclasses.dataclass
class _ResumeState:
    steps: int
    params: dict[str, Any]
    normalization: dict[str, np.ndarray] | None


def _check_arguments(
    env_id: Any,
    timesteps: Any,
    seed: Any,
    n_envs: Any,
    threads: Any,
    vec_env: Any,
    start_method: Any,
    exp: Any,
    progress: Any,
    command: Any,
    learn_hook: Any,
) -> tuple[int | None, int, int | None, int]:
    """Every argument of :func:`train`, checked before anything is read or made."""
    import multiprocessing

    if not isinstance(env_id, str):
        raise ValueError(f"env_id must be a string, got {env_id!r:.80}")
    qualified_id(env_id)
    timesteps = None if timesteps is None else _whole_number("timesteps", timesteps, 1)
    seed = _whole_number("seed", seed, 0, MAX_SEED)
    n_envs = None if n_envs is None else _whole_number("n_envs", n_envs, 1, MAX_N_ENVS)
    threads = _whole_number("threads", threads, 1, 1024)
    if vec_env not in VEC_ENVS:
        raise ValueError(f"vec_env must be one of {list(VEC_ENVS)}, got {vec_env!r:.80}")
    if vec_env == "native":
        _check_native(env_id)
    if start_method is not None:
        if start_method not in START_METHODS:
            raise ValueError(f"start_method must be one of {list(START_METHODS)}, got {start_method!r:.80}")
        if vec_env != "subproc":
            raise ValueError("start_method applies to vec_env 'subproc' only")
        if start_method not in multiprocessing.get_all_start_methods():
            raise ValueError(f"start_method {start_method!r} is not available on this platform")
    if exp is not None:
        check_exp(exp)
    if not isinstance(progress, bool):
        raise ValueError(f"progress must be true or false, got {progress!r:.80}")
    if command is not None and not (isinstance(command, list) and all(isinstance(c, str) for c in command)):
        raise ValueError(f"command must be a list of strings, got {command!r:.80}")
    if learn_hook is not None and not callable(learn_hook):
        raise ValueError(f"learn_hook must be callable, got {learn_hook!r:.80}")
    return timesteps, seed, n_envs, threads


def train(
    env_id: str,
    timesteps: int | None = None,
    seed: int = 0,
    config_path: str | Path | None = None,
    n_envs: int | None = None,
    out: str | Path = "runs",
    resume: str | Path | None = None,
    exp: str | None = None,
    vec_env: str = "dummy",
    threads: int = 1,
    progress: bool = True,
    command: list[str] | None = None,
    learn_hook: Callable[[Any], None] | None = None,
    start_method: str | None = None,
    algo: str | None = None,
) -> TrainResult:
    """Train (or, with ``resume``, continue training) an agent on ``env_id``; see the module docstring.

    Every argument, the config and any model file are checked, and the output folder made,
    before any training work starts; a refusal is a ValueError (ModelFileError for a model
    file) with a one-line message, and leaves no run folder behind.

    :param timesteps: total steps of the run (default: the config's ``n_timesteps``; when
        resuming, the resumed run's target).
    :param seed: 0 to 2**32 - 1.
    :param resume: a checkpoint bundle (zip or sidecar) or a run folder (its latest checkpoint
        or last model); training continues in that run's folder with its step count,
        settings and normalization (``config_path`` and ``n_envs`` do not apply).
    :param exp: the experiment's name in the run folder's name: letters, digits, ``._-``
        (default: the algorithm's name).
    :param algo: the algorithm (:data:`~rough_terrain_gym.agents.algorithms.ALGOS`): its packaged
        config is the default ``config_path``, and a given config or resumed run must be of it
        (default: the config's own, PPO for the packaged one).
    :param vec_env: how the training envs step, one of :data:`VEC_ENVS` (``native``: ids
        with a native vector env only; evaluation always steps single envs in this process).
    :param start_method: SubprocVecEnv's start method (``vec_env="subproc"`` only).
    :param learn_hook: called with the model before ``learn`` (tests use it to interrupt).
    :raises TrainingStopped: (an OSError) when a file of the run could not be written.
    """
    import torch

    env_id = envs.registered_id(env_id)  # given with or without the package's prefix
    timesteps, seed, n_envs, threads = _check_arguments(
        env_id, timesteps, seed, n_envs, threads, vec_env, start_method, exp, progress, command, learn_hook
    )
    if algo is not None:
        check_algo("algo", algo)
    if not isinstance(out, (str, os.PathLike)):
        raise ValueError(f"out must be a path, got {out!r:.80}")
    if resume is not None:
        if not isinstance(resume, (str, os.PathLike)) or not os.path.exists(resume):
            raise ValueError(f"resume: {resume} does not exist")
        if config_path is not None or n_envs is not None:
            raise ValueError("a resumed run keeps its own settings: config_path and n_envs do not apply")
        run_dir = _resume_folder(Path(resume))
        lock = _lock_run(run_dir)
        try:
            config, seed, total, state = _read_resume(env_id, Path(resume), timesteps)
            if algo is not None and config.algo != check_algo("algo", algo):
                raise ValueError(f"resume: {resume} is a {config.algo} run, not {algo}")
        except BaseException:
            _unlock(lock)
            raise
    else:
        config = load_config(env_id, config_path, algo)
        exp = exp or config.algo
        if n_envs is not None:
            config.entry["n_envs"] = n_envs
            _check_entry(env_id, config.entry, config.algo)
        total = timesteps or config.n_timesteps
        _env_spaces(config)
        state = None
        run_dir = _create_run_dir(Path(out), env_id, exp, seed)
        lock = _lock_run(run_dir)
        text = yaml.safe_dump({env_id: config.entry, "rtg": {env_id: config.rtg}}, sort_keys=True)
        try:
            artifacts.atomic_write_bytes(run_dir / "config.yml", text.encode())
        except OSError as err:
            _unlock(lock)
            for leftover in (run_dir / "run.lock", run_dir):
                try:
                    leftover.unlink() if leftover.is_file() else leftover.rmdir()
                except OSError:
                    pass
            raise ValueError(f"out {out}: cannot write a run folder there ({err.strerror or err})") from None
    torch.set_num_threads(threads)
    try:
        return _session(run_dir, config, seed, total, state, vec_env, start_method, progress, command, learn_hook)
    finally:
        _unlock(lock)


def _read_resume(env_id: str, resume: Path, timesteps: int | None) -> tuple[TrainConfig, int, int, _ResumeState]:
    """What a resume continues from, every part of it checked as a config and a model file are."""
    _, stem = _resume_target(resume)
    sidecar, model_zip, norm_path = read_bundle(stem)
    json_path = artifacts.bundle_paths(stem)[2]
    if sidecar["env_id"] != env_id:
        raise ValueError(f"checkpoint {model_zip} is of {sidecar['env_id']}, not {env_id}")
    config = TrainConfig(env_id, sidecar["hyperparams"], sidecar["rtg"])
    try:
        observation_space, action_space = _env_spaces(config)
    except ValueError as err:
        raise ModelFileError(f"sidecar {json_path}: {err}") from None
    policy = _build_policy(config, observation_space, action_space)
    params = _read_parameters(model_zip, policy, optimizer=True, config=config)
    normalization = None
    if norm_path is not None:
        normalization = load_normalization_arrays(norm_path, observation_space.shape)
    total = timesteps or sidecar["total_timesteps"]
    return config, sidecar["seed"], total, _ResumeState(sidecar["num_timesteps"], params, normalization)


def _session(
    run_dir: Path,
    config: TrainConfig,
    seed: int,
    total: int,
    state: _ResumeState | None,
    vec_env: str,
    start_method: str | None,
    progress: bool,
    command: list[str] | None,
    learn_hook: Callable[[Any], None] | None,
) -> TrainResult:
    """One session of training in ``run_dir``: run.json records it from start to end, and a
    failure to write any file of the run ends it with ``failed`` and the reason, not a
    traceback (:class:`TrainingStopped`)."""
    env_id = config.env_id
    meta = {
        "env_id": envs.public_id(env_id),
        "env_kwargs": config.env_kwargs,
        "hyperparams": config.entry,
        "rtg": config.rtg,
        "seed": seed,
        "total_timesteps": total,
        "run": run_dir.name,
    }
    done_steps = 0 if state is None else state.steps
    try:
        session = _write_run_json(run_dir, env_id, seed, total, command, status="running", steps=done_steps)
    except OSError as err:
        raise TrainingStopped(err, run_dir, marked=False) from err
    venv = model = callbacks = logger = None
    interrupted, failure = False, None
    previous_term = _save_on_sigterm()
    try:
        # A resumed run draws new episodes: its envs are seeded past the steps already taken.
        venv = make_vec_env(
            env_id,
            config.n_envs,
            seed + done_steps,
            config.env_kwargs,
            vec_env,
            run_dir / "monitor" / f"session-{session}",  # Monitor opens its files "w": one folder a session
            start_method,
            config.env_wrapper,
        )
        venv = _wrap_normalize(venv, config, training=True)
        model = build_model(config, venv, (seed + done_steps) % (MAX_SEED + 1))
        if state is not None:
            _restore(model, state, run_dir)
            if state.normalization is not None:
                apply_normalization(venv, state.normalization)
        data = None
        if config.rtg.get("pretrain") is not None:
            data = _pretrain_once(model, config, seed, run_dir, done_steps)
        logger = _logger(run_dir, session)
        model.set_logger(logger)
        callbacks = _callbacks(run_dir, config, meta, total, seed, progress)
        after_fit = config.rtg.get("pretrain") or {}
        if after_fit.get("critic_warmup", 0):
            callbacks.callbacks.insert(0, critic_warmup(int(after_fit["critic_warmup"]), config.algo))
        if after_fit.get("anchor_steps", 0):
            from rough_terrain_gym.agents.imitation import clone_anchor, collected

            data = data if data is not None else collected(config, seed)
            callbacks.callbacks.insert(0, clone_anchor(model, *data, after_fit, seed, total))
        if after_fit.get("freeze_normalization", False):
            # First, so that a checkpoint saved at a step holds the statistics put back.
            callbacks.callbacks.insert(0, frozen_observation_normalization(model.get_vec_normalize_env()))
        if learn_hook is not None:
            learn_hook(model)
        remaining = max(total - model.num_timesteps, 0)
        if remaining:
            model.learn(remaining, callback=callbacks, reset_num_timesteps=False)
    except KeyboardInterrupt:
        interrupted = True
    except BaseException as err:  # recorded in run.json, then raised again below
        failure = err
    finally:
        if previous_term is not None:
            signal.signal(signal.SIGTERM, previous_term)
    save_error = None
    if model is not None:
        try:
            save_bundle(run_dir / "model", model, meta, model.get_vec_normalize_env())
            save_replay(run_dir, model)
        except OSError as err:
            save_error = err
    reason = failure or save_error
    status = "failed" if reason is not None else "interrupted" if interrupted else "finished"
    error = None if reason is None else f"{type(reason).__name__}: {str(reason).splitlines()[0] if str(reason) else ''}"
    steps = done_steps if model is None else model.num_timesteps
    marked = True
    try:
        _write_run_json(run_dir, env_id, seed, total, command, status=status, steps=steps, error=error)
    except OSError as err:
        marked = False
        save_error = save_error or err
    for callback in callbacks.callbacks if callbacks is not None else ():
        if hasattr(callback, "erase"):
            callback.erase()
    if logger is not None:  # a failure before it was set must not hide behind its absence
        try:
            logger.close()
        except OSError:
            pass
    eval_envs = [c.eval_env for c in callbacks.callbacks if hasattr(c, "eval_env")] if callbacks else []
    for env in [venv, *eval_envs]:
        if env is None:
            continue
        try:
            env.close()
        except (EOFError, BrokenPipeError, ConnectionError):  # subprocess workers that Ctrl-C already stopped
            pass
    # A worker's lost pipe is an OSError too, but not a write that failed: that is a crash.
    if failure is not None and (not isinstance(failure, OSError) or isinstance(failure, ConnectionError)):
        raise failure
    if failure is not None or save_error is not None:
        cause = failure if failure is not None else save_error
        raise TrainingStopped(cause, run_dir, marked) from cause
    return TrainResult(run_dir, int(steps), interrupted, run_dir / "model.zip")


def _restore(model: Any, state: _ResumeState, run_dir: Path) -> None:
    """Set a resumed run's weights, optimizers and step count on its new model, and an
    off-policy run's replay buffer from ``replay.npz`` where that was saved at the same step."""
    import torch

    params = dict(state.params)
    variables = params.pop("pytorch_variables", None)
    model.set_parameters(params, exact_match=True, device="cpu")
    if variables is not None:
        with torch.no_grad():
            model.log_ent_coef.copy_(variables["log_ent_coef"])  # in place: the optimizer holds this tensor
    model.num_timesteps = state.steps
    if hasattr(model, "replay_buffer") and not load_replay(run_dir, model, state.steps):
        _warn(
            f"{run_dir / REPLAY_FILE} is not of step {state.steps}: the resumed run learns from an empty "
            f"replay buffer, refilled from step {state.steps} on"
        )
        # Learning waits for the buffer to hold learning_starts transitions again.
        model.learning_starts = state.steps + int(model.learning_starts)


REPLAY_FILE = "replay.npz"
"""An off-policy run's replay buffer, beside its bundles: the latest save's (a checkpoint's or
the last model's), as plain arrays."""
REPLAY_ARRAYS = ("observations", "next_observations", "actions", "rewards", "dones", "timeouts")


def save_replay(run_dir: Path, model: Any) -> None:
    """Write an off-policy model's replay buffer (the part it has filled) as ``replay.npz``,
    atomically, with the step it belongs to; nothing for PPO."""
    buffer = getattr(model, "replay_buffer", None)
    if buffer is None:
        return
    filled = buffer.buffer_size if buffer.full else buffer.pos
    sink = io.BytesIO()
    np.savez(
        sink,
        **{name: getattr(buffer, name)[:filled] for name in REPLAY_ARRAYS},
        pos=np.int64(buffer.pos),
        full=np.bool_(buffer.full),
        num_timesteps=np.int64(model.num_timesteps),
    )
    artifacts.atomic_write_bytes(run_dir / REPLAY_FILE, sink.getvalue())


def load_replay(run_dir: Path, model: Any, steps: int) -> bool:
    """Fill ``model``'s replay buffer from ``run_dir``'s ``replay.npz`` if that was saved at
    ``steps``; False if there is none of that step. Read without pickle, its size bounded by the
    buffer the checked config allocates, every array checked for shape, dtype and finiteness
    before it is used (:class:`ModelFileError` otherwise)."""
    path = run_dir / REPLAY_FILE
    if not path.is_file():
        return False
    buffer = model.replay_buffer
    where = f"replay buffer {path}"
    limit = sum(getattr(buffer, name).nbytes for name in REPLAY_ARRAYS) + 2**20
    try:
        arrays = _read_plain_npz(path, limit)
    except ValueError as err:
        raise ModelFileError(f"{where} is unreadable ({err}); remove it to resume with an empty buffer") from None
    if set(arrays) != {*REPLAY_ARRAYS, "pos", "full", "num_timesteps"}:
        raise ModelFileError(f"{where} is not an rtg replay buffer; remove it to resume with an empty buffer")
    if arrays["num_timesteps"].shape != () or int(arrays["num_timesteps"]) != steps:
        return False
    pos, full = int(arrays["pos"]), bool(arrays["full"])
    if not 0 <= pos < buffer.buffer_size:
        raise ModelFileError(f"{where}: its position {pos} is outside the buffer of {buffer.buffer_size}")
    filled = buffer.buffer_size if full else pos
    for name in REPLAY_ARRAYS:
        ours, theirs = getattr(buffer, name), arrays[name]
        if theirs.shape != (filled, *ours.shape[1:]) or theirs.dtype != ours.dtype:
            raise ModelFileError(
                f"{where}: {name} is {theirs.shape} {theirs.dtype}, not {(filled, *ours.shape[1:])} {ours.dtype}"
            )
        if theirs.dtype.kind == "f" and not np.isfinite(theirs).all():
            raise ModelFileError(f"{where}: {name} is not finite")
    for name in REPLAY_ARRAYS:
        getattr(buffer, name)[:filled] = arrays[name]
    buffer.pos, buffer.full = pos, full
    return True


def _save_on_sigterm() -> Any:
    """Make SIGTERM (a job scheduler's stop, ``kill``) end training as Ctrl-C does: with a save.
    Returns the previous handler, or None where handlers cannot be set (not the main thread)."""
    import threading

    if threading.current_thread() is not threading.main_thread():
        return None

    def stop(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    return signal.signal(signal.SIGTERM, stop)


def _resume_folder(path: Path) -> Path:
    """The run folder that ``--resume path`` continues in."""
    from rough_terrain_gym.agents.artifacts import stem_of

    if path.is_dir():
        return path
    stem = stem_of(path)
    return stem.parent.parent if stem.parent.name == "checkpoints" else stem.parent


def _resume_target(path: Path) -> tuple[Path, Path]:
    """``(run folder, bundle stem)`` that ``--resume path`` continues in and from. For a run folder: its bundle
    with the most steps that passes its checks (a save cut short between two renames leaves
    a bundle whose files disagree; the one before it is taken instead, with a warning)."""
    from rough_terrain_gym.agents.artifacts import complete_bundles, stem_of

    if path.is_dir():
        # At equal steps the run's last model is the later save: a checkpoint (and the best
        # model) falls inside a step, before the update that ends the rollout (PPO) or the step
        # (SAC, TD3).
        found = complete_bundles(path / "checkpoints") + complete_bundles(path)
        candidates = sorted(found, key=lambda c: (c[0], c[1].name == "model"), reverse=True)
        for _steps, stem in candidates:
            try:
                read_bundle(stem)
            except ModelFileError as err:
                _warn(f"not resuming from {stem.name}: {err}")
                continue
            return path, stem
        raise ModelFileError(f"run folder {path} has no complete checkpoint or model to resume from")
    return _resume_folder(path), stem_of(path)


def _read_parameters(
    model_zip: Path, policy: Any, optimizer: bool, config: TrainConfig | None = None
) -> dict[str, Any]:
    """The state dicts of a model zip, each member's size bounded by what ``policy`` (built
    from the checked settings) needs before it is decompressed, and each tensor checked for
    its name, shape, dtype and finiteness before it is used. With ``optimizer``, the
    optimizers' states too (``config``'s algorithm says which), and a SAC's learned entropy
    coefficient under ``"pytorch_variables"``."""
    import torch

    reference = policy.state_dict()
    n = len(reference)
    weights = sum(t.numel() * t.element_size() for t in reference.values())
    slack = 65_536 + 1_024 * n  # torch's pickle, zip headers and 64-byte record alignment
    where = f"model file {model_zip}"
    params = {"policy": read_torch_member(model_zip, "policy.pth", weights + slack)}
    _check_tensors(params["policy"], reference, f"{where}: policy.pth")
    if not optimizer:
        return params
    algo = DEFAULT_ALGO if config is None else config.algo
    for member in OPTIMIZER_MEMBERS[algo]:
        owner = policy if member == "policy.optimizer" else getattr(policy, member.split(".")[0])
        state = read_torch_member(model_zip, f"{member}.pth", 2 * weights + 4 * n + 3 * slack)
        _check_optimizer_state(state, owner.optimizer, f"{where}: {member}.pth", torch)
        params[member] = state
    if algo == "sac" and config is not None and learns_entropy(config.entry):
        log_ent_coef = torch.zeros(1, requires_grad=True)
        state = read_torch_member(model_zip, "ent_coef_optimizer.pth", 3 * slack)
        _check_optimizer_state(state, torch.optim.Adam([log_ent_coef]), f"{where}: ent_coef_optimizer.pth", torch)
        params["ent_coef_optimizer"] = state
        variables = read_torch_member(model_zip, "pytorch_variables.pth", slack)
        _check_tensors(variables, {"log_ent_coef": log_ent_coef.detach()}, f"{where}: pytorch_variables.pth")
        params["pytorch_variables"] = variables
    return params


def _check_tensors(loaded: Any, reference: dict[str, Any], where: str) -> None:
    import torch

    if not isinstance(loaded, dict) or set(loaded) != set(reference):
        names = sorted(set(loaded) ^ set(reference), key=str) if isinstance(loaded, dict) else ["(not a mapping)"]
        raise ModelFileError(f"{where} does not hold this policy's parameters (first difference: {names[0]!r})")
    for name, ref in reference.items():
        tensor = loaded[name]
        if not isinstance(tensor, torch.Tensor) or tensor.shape != ref.shape or tensor.dtype != ref.dtype:
            got = f"{tuple(tensor.shape)} {tensor.dtype}" if isinstance(tensor, torch.Tensor) else type(tensor).__name__
            raise ModelFileError(f"{where}: {name} is {got}, not {tuple(ref.shape)} {ref.dtype}")
        if tensor.is_floating_point() and not bool(torch.isfinite(tensor).all()):
            raise ModelFileError(f"{where}: {name} is not finite")


def _check_optimizer_state(loaded: Any, optimizer: Any, where: str, torch: Any) -> None:
    """Adam's state dict as this policy's Adam would write it: the same groups and settings,
    and per parameter a step count and moments of the parameter's shape."""
    reference = optimizer.state_dict()
    if not isinstance(loaded, dict) or set(loaded) != {"state", "param_groups"}:
        raise ModelFileError(f"{where} is not an optimizer state")
    groups = loaded["param_groups"]
    if not isinstance(groups, list) or len(groups) != len(reference["param_groups"]):
        raise ModelFileError(f"{where}: param_groups do not match the policy's optimizer")
    for group, ref in zip(groups, reference["param_groups"]):
        if not isinstance(group, dict) or set(group) != set(ref) or group["params"] != ref["params"]:
            raise ModelFileError(f"{where}: param_groups do not match the policy's optimizer")
        for key, value in group.items():
            if key != "params" and not _same_kind(value, ref[key]):
                raise ModelFileError(f"{where}: param_groups {key} is {value!r:.80}")
    shapes = {}
    for ref, group in zip(reference["param_groups"], optimizer.param_groups):
        shapes.update({index: p.shape for index, p in zip(ref["params"], group["params"])})
    state = loaded["state"]
    if not isinstance(state, dict) or not set(state) <= set(shapes):
        raise ModelFileError(f"{where}: its state is not of this policy's parameters")
    for index, entry in state.items():
        if not isinstance(entry, dict) or not {"step", "exp_avg", "exp_avg_sq"} <= set(entry) <= {
            "step",
            "exp_avg",
            "exp_avg_sq",
            "max_exp_avg_sq",
        }:
            raise ModelFileError(f"{where}: the state of parameter {index} is not Adam's")
        for key, tensor in entry.items():
            shape = () if key == "step" else shapes[index]
            if not isinstance(tensor, torch.Tensor) or tuple(tensor.shape) != tuple(shape):
                raise ModelFileError(f"{where}: {key} of parameter {index} is not a tensor of shape {tuple(shape)}")
            if not tensor.is_floating_point() or not bool(torch.isfinite(tensor).all()):
                raise ModelFileError(f"{where}: {key} of parameter {index} is not finite floating point")


def _same_kind(value: Any, reference: Any) -> bool:
    """An optimizer setting of the kind the fresh optimizer has (numbers finite)."""
    if isinstance(reference, bool) or reference is None:
        return type(value) is type(reference)
    if isinstance(reference, (int, float)):
        return _is_number(value)
    if isinstance(reference, (tuple, list)):
        return (
            isinstance(value, (tuple, list))
            and len(value) == len(reference)
            and all(_same_kind(v, r) for v, r in zip(value, reference))
        )
    return type(value) is type(reference)


def _read_run_record(path: Path) -> dict[str, Any]:
    """``run.json`` as a mapping with a list of sessions; an unreadable one is set aside with a
    warning (it is a record, not something a resume depends on)."""
    if not path.exists():
        return {"sessions": []}
    try:
        record = parse_json(read_limited(path, MAX_SIDECAR_BYTES, "run record"), path, "run record")
        if not isinstance(record, dict) or not isinstance(record.get("sessions"), list):
            raise ModelFileError("it is not an rtg run record")
        if not all(isinstance(s, dict) for s in record["sessions"]):
            raise ModelFileError("its sessions are not records")
    except (OSError, ValueError) as err:
        aside = path.with_name(path.name + ".unreadable")
        os.replace(path, aside)
        _warn(f"{path} is unreadable ({err}); a new record begins (the old one is kept as {aside.name})")
        return {"sessions": []}
    return record


def _write_run_json(
    run_dir: Path,
    env_id: str,
    seed: int,
    total: int,
    command: list[str] | None,
    status: str,
    steps: int,
    error: str | None = None,
) -> int:
    """Update ``run.json``; returns the number of the session it records (1 for a fresh run)."""
    path = run_dir / "run.json"
    record = _read_run_record(path)
    record.update(
        {
            "env_id": env_id,
            "seed": seed,
            "total_timesteps": total,
            "num_timesteps": int(steps),
            "status": status,
            "versions": _versions(),
        }
    )
    record.pop("error", None)
    now = datetime.datetime.now().isoformat(timespec="seconds")
    if status == "running" or not record["sessions"]:
        record["sessions"].append({"command": command, "started": now})
    if status != "running":
        record["sessions"][-1]["ended"] = now
        record["sessions"][-1]["status"] = status
        if error is not None:
            record["sessions"][-1]["error"] = record["error"] = error
    artifacts.atomic_write_bytes(path, (json.dumps(record, indent=2) + "\n").encode())
    return len(record["sessions"])


# ---------------------------------------------------------------------- inference
class Agent:
    """A trained policy (PPO's, SAC's or TD3's) with stable-baselines3's ``predict`` interface, its observation
    normalization built in, and so its action map: a policy trained through an
    ``env_wrapper`` acts on the plain env (what a suite scores), its actions turned into the
    env's by the wrapper's map. Load with :func:`load_agent`."""

    def __init__(
        self,
        policy: Any,
        normalization: dict[str, np.ndarray] | None,
        sidecar: dict[str, Any],
        action_map: Any = None,
    ) -> None:
        self.policy = policy
        self.sidecar = sidecar
        self.normalization = normalization
        self.action_map = action_map

    def normalize(self, observation: np.ndarray) -> np.ndarray:
        n = self.normalization
        if n is None or not bool(n["norm_obs"]):
            return observation
        scaled = (observation - n["obs_mean"]) / np.sqrt(n["obs_var"] + n["epsilon"])
        return np.clip(scaled, -n["clip_obs"], n["clip_obs"]).astype(np.float32)

    def predict(
        self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, None]:
        raw = np.asarray(observation, dtype=np.float32)
        action, _ = self.policy.predict(self.normalize(raw), deterministic=deterministic)
        if self.action_map is not None:
            action = self.action_map.targets(raw, action)
        return action, None

    @property
    def algo(self) -> str:
        return algo_of(self.sidecar["rtg"])


def load_agent(
    path: str | Path,
    env: gym.Env | None = None,
    expected_sha256: dict[str, str] | None = None,
    algo: str | None = None,
) -> Agent:
    """Load a saved bundle weights-only, after checking its checksums and its settings.

    Only this package's env ids are accepted and made (nothing in the file names a module to
    import); the env kwargs must be plain JSON naming our constructors' arguments; the policy's
    size is bounded, and the zip's parameter member is compared with what that policy needs
    before it is decompressed.

    :param path: a model zip, its sidecar, or a run folder (its ``model`` bundle).
    :param env: if given, the bundle must be for this env's id and spaces.
    :param expected_sha256: ``{"model", "normalization", "sidecar"}`` checksums to hold the
        files to instead of the sidecar's own (the shipped models).
    :param algo: if given, the bundle must be of this algorithm (ValueError otherwise).
    :raises ModelFileError: for a missing, incomplete, truncated, altered or refused bundle.
    """
    path = Path(path)
    if path.is_dir():
        path = path / "model.zip"
    sidecar, model_zip, norm_path = read_bundle(path, expected_sha256)
    json_path = artifacts.bundle_paths(artifacts.stem_of(model_zip))[2]
    env_id = sidecar["env_id"]
    if env is not None and env.spec is not None and env.spec.id != env_id:
        raise ValueError(f"model {model_zip} was trained on {env_id}, not {env.spec.id}")
    if algo is not None and algo_of(sidecar["rtg"]) != check_algo("algo", algo):
        raise ValueError(f"model {model_zip} is a {algo_of(sidecar['rtg'])} model, not {algo}")
    try:
        trained_on = make_env(env_id, sidecar["env_kwargs"])  # the spaces the weights fit
    except ValueError as err:
        raise ModelFileError(f"sidecar {json_path}: {err}") from None
    observation_space, action_space = trained_on.observation_space, trained_on.action_space
    try:
        check_env_wrapper(env_id, sidecar["hyperparams"].get("env_wrapper"))
        # The wrapper's map is the trained-on rover's: a move is a fraction of the rate step the
        # policy learned with, and a slower env's rate limit clips it as it clips any target.
        mapping = action_map(sidecar["hyperparams"].get("env_wrapper"), trained_on)
    except ValueError as err:
        raise ModelFileError(f"sidecar {json_path}: {err}") from None
    finally:
        trained_on.close()
    if env is not None:
        for name, theirs in (("observation_space", observation_space), ("action_space", action_space)):
            ours = getattr(env, name)
            if ours.shape != theirs.shape:
                raise ValueError(
                    f"model {model_zip} was trained with {name} of shape {theirs.shape} "
                    f"(env kwargs {sidecar['env_kwargs']}), this env's is {ours.shape}"
                )
        observation_space, action_space = env.observation_space, env.action_space
    config = TrainConfig(env_id, sidecar["hyperparams"], sidecar["rtg"])
    try:
        _check_policy_size(config, observation_space, action_space)
    except ValueError as err:
        raise ModelFileError(f"sidecar {json_path}: {err}") from None
    policy = _build_policy(config, observation_space, action_space)
    params = _read_parameters(model_zip, policy, optimizer=False)
    policy.load_state_dict(params["policy"], strict=True)
    policy.set_training_mode(False)
    normalization = None if norm_path is None else load_normalization_arrays(norm_path, observation_space.shape)
    return Agent(policy, normalization, copy.deepcopy(sidecar), mapping)
