"""PPO training behind ``rtg train``: hyperparameters from ``configs/ppo.yml``, VecNormalize,
held-out evaluation, checkpoints, TensorBoard logs, resume, and a save on Ctrl-C.

A run folder is ``OUT/ENV__EXP__SEED__YYYYmmdd-HHMMSS`` and holds:

* ``config.yml``: the hyperparameters as read (rl-baselines3-zoo's format) plus rtg's own;
* ``run.json``: the command, seed, step target, package versions and how the run ended;
* ``model.*``: the last model (also written when the run is interrupted), ``best.*``: the best
  held-out evaluation so far, ``checkpoints/step_NNNNNNNNN.*``: periodic checkpoints, each a
  bundle of :mod:`agents.artifacts`;
* ``eval/evaluations.npz`` (EvalCallback's), ``progress.csv`` and ``tb/`` (TensorBoard).
"""

from __future__ import annotations

import copy
import dataclasses
import datetime
import json
import math
import signal
import sys
from collections.abc import Callable
from importlib.resources import files
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import yaml

import envs  # noqa: F401  (registers the ids)
from agents.artifacts import (
    ModelFileError,
    apply_normalization,
    atomic_write_bytes,
    load_normalization_arrays,
    read_bundle,
    save_bundle,
)

ZOO_KEYS = {"policy", "n_envs", "n_timesteps", "normalize", "policy_kwargs"}
"""rl-baselines3-zoo keys that are not PPO constructor arguments."""
PPO_KEYS = {
    "learning_rate",
    "n_steps",
    "batch_size",
    "n_epochs",
    "gamma",
    "gae_lambda",
    "clip_range",
    "clip_range_vf",
    "normalize_advantage",
    "ent_coef",
    "vf_coef",
    "max_grad_norm",
    "use_sde",
    "sde_sample_freq",
    "target_kl",
    "stats_window_size",
}
SCHEDULE_KEYS = ("learning_rate", "clip_range", "clip_range_vf")
NORMALIZE_KEYS = {"norm_obs", "norm_reward", "clip_obs", "clip_reward", "epsilon"}
POLICY_KWARGS_KEYS = {"net_arch", "log_std_init", "ortho_init", "activation_fn", "squash_output", "full_std"}
ACTIVATIONS = ("tanh", "relu", "elu", "leaky_relu")
RTG_KEYS = {"env_kwargs", "eval_env_kwargs", "eval_freq", "eval_episodes", "checkpoint_freq"}
EVAL_SEED_OFFSET = 10_000
"""The EvalCallback's episodes start from ``seed + EVAL_SEED_OFFSET``; ``rtg evaluate`` scores from
seed 0 up, so choosing the best model never sees a scored terrain."""


def default_config_path() -> Path:
    return Path(str(files("configs").joinpath("ppo.yml")))


class LinearSchedule:
    """rl-baselines3-zoo's ``lin_<x>``: ``x`` at the start of training, falling linearly to 0."""

    def __init__(self, initial: float) -> None:
        self.initial = float(initial)

    def __call__(self, progress_remaining: float) -> float:
        return progress_remaining * self.initial

    def __repr__(self) -> str:
        return f"lin_{self.initial}"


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
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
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
        return int(self.entry["n_envs"])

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

    def ppo_kwargs(self) -> dict[str, Any]:
        """PPO's constructor arguments (schedules as callables, policy_kwargs resolved)."""
        kwargs = {key: self.entry[key] for key in PPO_KEYS if key in self.entry}
        for key in SCHEDULE_KEYS:
            if key in kwargs:
                kwargs[key] = _schedule(key, kwargs[key])
        kwargs["policy_kwargs"] = policy_kwargs(self.entry.get("policy_kwargs", {}))
        return kwargs

    @property
    def env_kwargs(self) -> dict[str, Any]:
        return dict(self.rtg.get("env_kwargs", {}))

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
        if name not in classes:
            raise ValueError(f"policy_kwargs.activation_fn must be one of {list(ACTIVATIONS)}, got {name!r}")
        out["activation_fn"] = classes[name]
    return out


def _check_entry(env_id: str, entry: dict[str, Any]) -> None:
    unknown = sorted(set(entry) - ZOO_KEYS - PPO_KEYS)
    if unknown:
        raise ValueError(f"{env_id}: unknown hyperparameter {unknown[0]!r}")
    if entry.get("policy", "MlpPolicy") != "MlpPolicy":
        raise ValueError(f"{env_id}: policy must be 'MlpPolicy', got {entry['policy']!r}")
    for key in ("n_envs", "n_timesteps", "n_steps", "batch_size", "n_epochs"):
        value = entry.get(key, 1)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or value < 1 or value != int(value):
            raise ValueError(f"{env_id}: {key} must be a positive whole number, got {value!r}")
    for key in SCHEDULE_KEYS:
        if key in entry:
            _schedule(f"{env_id}: {key}", entry[key])
    normalize = entry.get("normalize", False)
    if isinstance(normalize, str):
        raise ValueError(
            f"{env_id}: normalize is the string {normalize!r}; rtg evaluates no strings, write a mapping "
            "such as {norm_obs: true, norm_reward: false}"
        )
    if isinstance(normalize, dict):
        unknown = sorted(set(normalize) - NORMALIZE_KEYS)
        if unknown:
            raise ValueError(f"{env_id}: unknown normalize argument {unknown[0]!r}")
    elif not isinstance(normalize, bool):
        raise ValueError(f"{env_id}: normalize must be true, false or a mapping, got {normalize!r}")
    kwargs = entry.get("policy_kwargs", {})
    if isinstance(kwargs, str):
        raise ValueError(
            f"{env_id}: policy_kwargs is the string {kwargs!r}; rtg evaluates no strings, write a mapping "
            "such as {net_arch: [64, 64]}"
        )
    if not isinstance(kwargs, dict):
        raise ValueError(f"{env_id}: policy_kwargs must be a mapping, got {kwargs!r}")
    unknown = sorted(set(kwargs) - POLICY_KWARGS_KEYS)
    if unknown:
        raise ValueError(f"{env_id}: unknown policy_kwargs entry {unknown[0]!r}")
    policy_kwargs(kwargs)


def load_config(env_id: str, path: str | Path | None = None) -> TrainConfig:
    """Read ``env_id``'s entry of a PPO config file (``configs/ppo.yml`` by default)."""
    path = Path(path) if path is not None else default_config_path()
    if not path.is_file():
        raise ValueError(f"config file {path} does not exist")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as err:
        raise ValueError(f"config file {path} is not valid YAML: {str(err).splitlines()[0]}") from None
    if not isinstance(data, dict):
        raise ValueError(f"config file {path} must map env ids to hyperparameters")
    if env_id not in data and "default" not in data:
        raise ValueError(f"config file {path} has no entry for {env_id!r} and no 'default' entry")
    entry = {**(data.get("default") or {}), **(data.get(env_id) or {})}
    _check_entry(env_id, entry)
    rtg_all = data.get("rtg") or {}
    rtg = {**(rtg_all.get("default") or {}), **(rtg_all.get(env_id) or {})}
    unknown = sorted(set(rtg) - RTG_KEYS)
    if unknown:
        raise ValueError(f"{env_id}: unknown rtg setting {unknown[0]!r}; choose from {sorted(RTG_KEYS)}")
    for key in ("env_kwargs", "eval_env_kwargs"):
        if not isinstance(rtg.get(key, {}), dict):
            raise ValueError(f"{env_id}: rtg.{key} must be a mapping, got {rtg[key]!r}")
    for key in ("eval_freq", "eval_episodes", "checkpoint_freq"):
        value = rtg.get(key, 1)
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ValueError(f"{env_id}: rtg.{key} must be a whole number >= 1, got {value!r}")
    return TrainConfig(env_id, entry, rtg)


# ---------------------------------------------------------------------- environments
def make_vec_env(
    env_id: str, n_envs: int, seed: int, env_kwargs: dict[str, Any], vec_env: str = "dummy", monitor_dir: Any = None
) -> Any:
    """``n_envs`` Monitor-wrapped copies of the env, seeded ``seed``, ``seed + 1``, ..."""
    from stable_baselines3.common.env_util import make_vec_env as sb3_make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    classes = {"dummy": DummyVecEnv, "subproc": SubprocVecEnv}
    if vec_env not in classes:
        raise ValueError(f"vec_env must be 'dummy' or 'subproc', got {vec_env!r}")
    return sb3_make_vec_env(
        env_id,
        n_envs=n_envs,
        seed=seed,
        env_kwargs=env_kwargs,
        vec_env_cls=classes[vec_env],
        monitor_dir=None if monitor_dir is None else str(monitor_dir),
    )


def _wrap_normalize(venv: Any, config: TrainConfig, training: bool) -> Any:
    from stable_baselines3.common.vec_env import VecNormalize

    kwargs = config.normalize_kwargs
    if kwargs is None:
        return venv
    if not training:
        kwargs = {**kwargs, "norm_reward": False, "training": False}
    return VecNormalize(venv, **kwargs)


# ---------------------------------------------------------------------- callbacks
def _callbacks(run_dir: Path, config: TrainConfig, meta: dict[str, Any], total: int, seed: int, show: bool) -> Any:
    from stable_baselines3.common.callbacks import BaseCallback, CallbackList, EvalCallback

    class SaveBundle(BaseCallback):
        """Saves the model and its normalization as the bundle ``stem`` (best model on a new best)."""

        def __init__(self, stem: Path) -> None:
            super().__init__()
            self.stem = stem

        def _on_step(self) -> bool:
            save_bundle(self.stem, self.model, meta, self.model.get_vec_normalize_env())
            return True

    class Checkpoints(BaseCallback):
        def __init__(self, every: int) -> None:
            super().__init__()
            self.every = every
            self.next_at = 0

        def _on_training_start(self) -> None:
            self.next_at = (self.model.num_timesteps // self.every + 1) * self.every

        def _on_step(self) -> bool:
            if self.model.num_timesteps >= self.next_at:
                stem = run_dir / "checkpoints" / f"step_{self.model.num_timesteps:09d}"
                save_bundle(stem, self.model, meta, self.model.get_vec_normalize_env())
                self.next_at += self.every
            return True

    class Progress(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.bar = None

        def _on_training_start(self) -> None:
            from tqdm import tqdm

            self.bar = tqdm(
                total=total, initial=self.model.num_timesteps, desc="timesteps", unit="step", file=sys.stderr
            )

        def _on_step(self) -> bool:
            self.bar.update(self.model.num_timesteps - self.bar.n)
            return True

        def _on_training_end(self) -> None:
            self.bar.close()

    n_envs = config.n_envs
    evaluation = EvalCallback(
        _wrap_normalize(
            make_vec_env(config.env_id, 1, seed + EVAL_SEED_OFFSET, config.eval_env_kwargs), config, training=False
        ),
        callback_on_new_best=SaveBundle(run_dir / "best"),
        n_eval_episodes=int(config.rtg.get("eval_episodes", 10)),
        eval_freq=max(int(config.rtg.get("eval_freq", 50_000)) // n_envs, 1),
        log_path=str(run_dir / "eval"),
        deterministic=True,
        verbose=0,
    )
    _continue_evaluations(evaluation, run_dir / "eval" / "evaluations.npz")
    callbacks = [Checkpoints(int(config.rtg.get("checkpoint_freq", 50_000))), evaluation]
    if show:
        callbacks.append(Progress())
    return CallbackList(callbacks)


def _continue_evaluations(callback: Any, path: Path) -> None:
    """A resumed run's EvalCallback goes on from the evaluations so far: it appends to them
    and only a better mean than the best so far replaces ``best.*``."""
    if not path.is_file():
        return
    with np.load(path, allow_pickle=False) as data:
        callback.evaluations_timesteps = [int(t) for t in data["timesteps"]]
        callback.evaluations_results = [list(r) for r in data["results"]]
        callback.evaluations_length = [list(n) for n in data["ep_lengths"]]
        if data["results"].size:
            callback.best_mean_reward = float(np.max(np.mean(data["results"], axis=1)))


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
    try:
        outputs.append(make_output_format("tensorboard", str(run_dir / "tb")))
    except ImportError:
        print("rtg: tensorboard is not installed; logging to progress.csv only", file=sys.stderr)
    return Logger(folder=str(run_dir), output_formats=outputs)


def build_model(config: TrainConfig, venv: Any, seed: int) -> Any:
    from stable_baselines3 import PPO

    return PPO("MlpPolicy", venv, seed=seed, verbose=0, device="cpu", **config.ppo_kwargs())


@dataclasses.dataclass
class TrainResult:
    run_dir: Path
    num_timesteps: int
    interrupted: bool
    model: Path


def run_name(env_id: str, exp: str, seed: int, when: datetime.datetime | None = None) -> str:
    when = when or datetime.datetime.now()
    return f"{env_id}__{exp}__{seed}__{when:%Y%m%d-%H%M%S}"


def train(
    env_id: str,
    timesteps: int | None = None,
    seed: int = 0,
    config_path: str | Path | None = None,
    n_envs: int | None = None,
    out: str | Path = "runs",
    resume: str | Path | None = None,
    exp: str = "ppo",
    vec_env: str = "dummy",
    threads: int = 1,
    progress: bool = True,
    command: list[str] | None = None,
    learn_hook: Callable[[Any], None] | None = None,
) -> TrainResult:
    """Train (or, with ``resume``, continue training) PPO on ``env_id``; see the module docstring.

    :param timesteps: total steps of the run (default: the config's ``n_timesteps``; when
        resuming, the resumed run's target).
    :param resume: a checkpoint bundle (zip or sidecar) or a run folder (its latest checkpoint
        or last model); training continues in that run's folder with its step count and
        normalization.
    :param learn_hook: called with the model before ``learn`` (tests use it to interrupt).
    """
    import torch

    if env_id not in envs.ENV_IDS:
        raise ValueError(f"unknown environment id {env_id!r}; choose from {list(envs.ENV_IDS)}")
    if timesteps is not None and timesteps < 1:
        raise ValueError(f"timesteps must be at least 1, got {timesteps}")
    if threads < 1:
        raise ValueError(f"threads must be at least 1, got {threads}")
    torch.set_num_threads(threads)

    state = None
    if resume is not None:
        run_dir, stem = _resume_target(Path(resume))
        sidecar, model_zip, norm_path = read_bundle(stem)
        if sidecar["env_id"] != env_id:
            raise ValueError(f"checkpoint {model_zip} is of {sidecar['env_id']}, not {env_id}")
        config = TrainConfig(env_id, sidecar["hyperparams"], sidecar["rtg"])
        seed = int(sidecar["seed"])
        total = int(timesteps or sidecar["total_timesteps"])
        state = (sidecar, model_zip, norm_path)
    else:
        config = load_config(env_id, config_path)
        if n_envs is not None:
            if n_envs < 1:
                raise ValueError(f"n_envs must be at least 1, got {n_envs}")
            config.entry["n_envs"] = n_envs
        total = int(timesteps or config.n_timesteps)
        run_dir = Path(out) / run_name(env_id, exp, seed)
        run_dir.mkdir(parents=True, exist_ok=False)
        text = yaml.safe_dump({env_id: config.entry, "rtg": {env_id: config.rtg}}, sort_keys=True)
        atomic_write_bytes(run_dir / "config.yml", text.encode())

    meta = {
        "env_id": env_id,
        "env_kwargs": config.env_kwargs,
        "hyperparams": config.entry,
        "rtg": config.rtg,
        "seed": seed,
        "total_timesteps": total,
        "run": run_dir.name,
    }
    done_steps = 0 if state is None else int(state[0]["num_timesteps"])
    # A resumed run draws new episodes: its envs are seeded past the steps already taken.
    venv = make_vec_env(env_id, config.n_envs, seed + done_steps, config.env_kwargs, vec_env, run_dir / "monitor")
    venv = _wrap_normalize(venv, config, training=True)
    model = build_model(config, venv, seed + done_steps)
    if state is not None:
        sidecar, model_zip, norm_path = state
        model.set_parameters(str(model_zip), exact_match=True, device="cpu")  # weights only: nothing unpickled
        model.num_timesteps = done_steps
        if norm_path is not None:
            apply_normalization(venv, load_normalization_arrays(norm_path))
    session = _write_run_json(run_dir, env_id, seed, total, command, status="running", steps=model.num_timesteps)
    model.set_logger(_logger(run_dir, session))

    callbacks = _callbacks(run_dir, config, meta, total, seed, progress)
    interrupted = failed = False
    previous_term = _save_on_sigterm()
    try:
        if learn_hook is not None:
            learn_hook(model)
        remaining = max(total - model.num_timesteps, 0)
        if remaining:
            model.learn(remaining, callback=callbacks, reset_num_timesteps=False)
    except KeyboardInterrupt:
        interrupted = True
    except BaseException:
        failed = True
        raise
    finally:
        if previous_term is not None:
            signal.signal(signal.SIGTERM, previous_term)
        save_bundle(run_dir / "model", model, meta, model.get_vec_normalize_env())
        status = "failed" if failed else "interrupted" if interrupted else "finished"
        _write_run_json(run_dir, env_id, seed, total, command, status=status, steps=model.num_timesteps)
        model.logger.close()
        for env in [venv] + [c.eval_env for c in callbacks.callbacks if hasattr(c, "eval_env")]:
            try:
                env.close()
            except (EOFError, BrokenPipeError):  # subprocess workers that Ctrl-C already stopped
                pass
    return TrainResult(run_dir, int(model.num_timesteps), interrupted, run_dir / "model.zip")


def _save_on_sigterm() -> Any:
    """Make SIGTERM (a job scheduler's stop, ``kill``) end training as Ctrl-C does: with a save.
    Returns the previous handler, or None where handlers cannot be set (not the main thread)."""
    import threading

    if threading.current_thread() is not threading.main_thread():
        return None

    def stop(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    return signal.signal(signal.SIGTERM, stop)


def _resume_target(path: Path) -> tuple[Path, Path]:
    """``(run folder, bundle stem)`` of what ``--resume`` names. For a run folder: its bundle
    with the most steps that passes its checks (a save cut short between two renames leaves
    a bundle whose files disagree; the one before it is taken instead)."""
    from agents.artifacts import complete_bundles, stem_of

    if path.is_dir():
        candidates = sorted(
            complete_bundles(path / "checkpoints") + complete_bundles(path), key=lambda c: c[0], reverse=True
        )
        for _steps, stem in candidates:
            try:
                read_bundle(stem)
            except ModelFileError:
                continue
            return path, stem
        raise ModelFileError(f"run folder {path} has no complete checkpoint or model to resume from")
    stem = stem_of(path)
    run_dir = stem.parent.parent if stem.parent.name == "checkpoints" else stem.parent
    return run_dir, stem


def _write_run_json(
    run_dir: Path, env_id: str, seed: int, total: int, command: list[str] | None, status: str, steps: int
) -> int:
    """Update ``run.json``; returns the number of the session it records (1 for a fresh run)."""
    path = run_dir / "run.json"
    record = json.loads(path.read_text()) if path.is_file() else {"sessions": []}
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
    now = datetime.datetime.now().isoformat(timespec="seconds")
    if status == "running":
        record["sessions"].append({"command": command, "started": now})
    else:
        record["sessions"][-1]["ended"] = now
        record["sessions"][-1]["status"] = status
    atomic_write_bytes(path, (json.dumps(record, indent=2) + "\n").encode())
    return len(record["sessions"])


# ---------------------------------------------------------------------- inference
class PPOAgent:
    """A trained policy with stable-baselines3's ``predict`` interface, its observation
    normalization built in. Load with :func:`load_agent`."""

    def __init__(self, policy: Any, normalization: dict[str, np.ndarray] | None, sidecar: dict[str, Any]) -> None:
        self.policy = policy
        self.sidecar = sidecar
        self.normalization = normalization

    def normalize(self, observation: np.ndarray) -> np.ndarray:
        n = self.normalization
        if n is None or not bool(n["norm_obs"]):
            return observation
        scaled = (observation - n["obs_mean"]) / np.sqrt(n["obs_var"] + n["epsilon"])
        return np.clip(scaled, -n["clip_obs"], n["clip_obs"]).astype(np.float32)

    def predict(
        self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, None]:
        obs = self.normalize(np.asarray(observation, dtype=np.float32))
        action, _ = self.policy.predict(obs, deterministic=deterministic)
        return action, None


def load_agent(path: str | Path, env: gym.Env | None = None, expected_sha256: dict[str, str] | None = None) -> PPOAgent:
    """Load a saved bundle weights-only, after checking its checksums.

    :param path: a model zip, its sidecar, or a run folder (its ``model`` bundle).
    :param env: if given, the bundle must be for this env's id and spaces.
    :raises ModelFileError: for a missing, incomplete, truncated or altered bundle.
    """
    from stable_baselines3.common.policies import ActorCriticPolicy
    from stable_baselines3.common.save_util import load_from_zip_file

    path = Path(path)
    if path.is_dir():
        path = path / "model.zip"
    sidecar, model_zip, norm_path = read_bundle(path, expected_sha256)
    env_id = sidecar["env_id"]
    if env is not None and env.spec is not None and env.spec.id != env_id:
        raise ValueError(f"model {model_zip} was trained on {env_id}, not {env.spec.id}")
    trained_on = gym.make(env_id, **sidecar["env_kwargs"])  # the spaces the weights fit
    if env is None:
        env = trained_on
    else:
        trained_on.close()
        for name in ("observation_space", "action_space"):
            ours, theirs = getattr(env, name), getattr(trained_on, name)
            if ours.shape != theirs.shape:
                raise ValueError(
                    f"model {model_zip} was trained with {name} of shape {theirs.shape} "
                    f"(env kwargs {sidecar['env_kwargs']}), this env's is {ours.shape}"
                )
    config = TrainConfig(env_id, sidecar["hyperparams"], sidecar["rtg"])
    policy = ActorCriticPolicy(
        env.observation_space, env.action_space, lambda _: 0.0, **config.ppo_kwargs()["policy_kwargs"]
    )
    try:
        _, params, _ = load_from_zip_file(str(model_zip), device="cpu", load_data=False)
        policy.load_state_dict(params["policy"], strict=True)
    except Exception as err:  # a corrupt zip that still matches its sidecar: say so, in one line
        raise ModelFileError(f"model file {model_zip} could not be read: {err}") from None
    policy.set_training_mode(False)
    normalization = None if norm_path is None else load_normalization_arrays(norm_path)
    return PPOAgent(policy, normalization, copy.deepcopy(sidecar))
