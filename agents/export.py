"""rtg's configs and models in rl-baselines3-zoo and plain stable-baselines3.

Two things live here:

* :func:`zoo_train_command`: the ``python -m rl_zoo3.train`` command that trains an env id as
  ``rtg train`` does. The zoo reads the hyperparameters of ``configs/ppo.yml`` itself, but not
  its ``rtg:`` entry (the env kwargs, evaluation and checkpoint frequencies), so those become
  flags. It is the one source of the commands in ``configs/ppo.yml``'s comment and the README;
  ``tests/agents/test_zoo.py`` runs what it returns and checks both texts against it.
* :func:`export_model` (``rtg export``): a shipped model or any ``rtg train`` bundle (PPO, SAC
  or TD3) written in the zoo's log-folder layout, ``OUT/ALGO/ENV_N/``::

      ENV.zip                   stable-baselines3's model file, byte for byte the bundle's
      ENV/vecnormalize.pkl      a VecNormalize with the bundle's statistics (VecNormalize.save)
      ENV/config.yml            the hyperparameters, as the zoo's train.py saves them
      ENV/args.yml              the arguments rl_zoo3.enjoy reads (env_kwargs among them)

  which ``rl_zoo3.enjoy`` (``--algo ALGO -f OUT --exp-id N``), ``PPO.load`` (``SAC.load``,
  ``TD3.load``) and ``VecNormalize.load`` read. The bundle is checked first exactly as
  :func:`~rough_terrain_gym.agents.training.load_agent` checks it (checksums, and for a shipped
  model the checksums listed in :mod:`~rough_terrain_gym.agents.shipped`; settings; weights read
  weights-only), and the zip's bytes are hashed again as they are copied.

  ``PPO.load`` needs ``custom_objects={"learning_rate": 0.0, "lr_schedule": lambda _: 0.0}``
  (as the zoo's enjoy passes): the learning-rate schedules pickled in the shipped zips name the
  module ``agents.training``, the clone's top-level folder, which imports only from a clone's top
  level; a byte-for-byte copy keeps them.

  The zip's ``data`` entry, ``vecnormalize.pkl`` and (for the zoo) ``config.yml``/``args.yml``
  are stable-baselines3's and the zoo's pickle-based formats: loading them executes code
  (``pickle``, ``cloudpickle``, ``yaml.UnsafeLoader``). Load them only from a source you trust.
  rtg itself never loads them; it writes them for the other tools.
"""

from __future__ import annotations

import ast
import dataclasses
import hashlib
import os
import re
import shlex
import shutil
import tempfile
from pathlib import Path
from typing import Any

ZOO_ALGO = "ppo"
GYM_PACKAGE = "rough_terrain_gym"
CONFIG_IN_A_CLONE = "configs/ppo.yml"
"""The config's path in the commands as documented: they are run from a clone's top level."""
MAX_EXP_ID = 10_000


# ---------------------------------------------------------------------- the zoo's train.py
def _python_literal(value: Any) -> str:
    """``value`` (plain JSON, as rtg's env kwargs are) as the Python source that the zoo's
    ``StoreDict`` ``eval()``-s back to it: strings quoted, ``True``, ``None``."""
    text = repr(value)
    if ast.literal_eval(text) != value:
        raise ValueError(f"{value!r:.80} has no Python literal that evaluates back to it")
    return text


def _zoo_kwargs(kwargs: dict[str, Any]) -> list[str]:
    """``KEY:VALUE`` words of a StoreDict flag (``--env-kwargs``, ``--eval-env-kwargs``)."""
    words = []
    for key, value in kwargs.items():
        if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", key):
            raise ValueError(f"env kwarg {key!r} cannot be written as a zoo flag")
        words.append(f"{key}:{_python_literal(value)}")
    return words


def zoo_train_args(
    env_id: str, config: str | os.PathLike[str] = CONFIG_IN_A_CLONE, seed: int = 0, algo: str = ZOO_ALGO
) -> list[str]:
    """The arguments of ``python -m rl_zoo3.train`` (rl_zoo3 2.9.2) that train ``env_id`` as
    ``rtg train ENV_ID --seed SEED`` does, from ``configs/ppo.yml``'s values for the id.

    * ``--env-kwargs``: rtg's ``env_kwargs`` (the zoo never reads the ``rtg:`` entry).
    * ``--eval-env-kwargs``: rtg's evaluation kwargs, whole: the zoo uses this mapping instead of
      ``--env-kwargs`` for its EvalCallback's env, it does not merge the two.
    * ``--eval-freq``, ``--eval-episodes``, ``--save-freq``: rtg's ``eval_freq``,
      ``eval_episodes`` and ``checkpoint_freq``. Both tools count them in steps over all envs
      (each divides by ``n_envs`` for its callback).
    * ``--seed``, ``--device cpu``, ``--num-threads 1``: rtg's defaults (the zoo's are a random
      seed, ``auto`` and torch's thread count).

    Each kwarg is ``KEY:VALUE`` with VALUE Python source, as the zoo ``eval()``-s it.

    :param config: the config's path as the command should name it (the default is right from
        a clone's top level; the test passes the installed file's path).
    :param algo: ``ppo``, ``sac`` or ``td3``: the values are then the packaged
        ``configs/ALGO.yml``'s (give its path as ``config``).
    """
    from rough_terrain_gym import envs
    from rough_terrain_gym.agents.training import load_config

    env_id = envs.registered_id(env_id)  # the zoo wants the registry's name, with --gym-packages
    conf = load_config(env_id, algo=algo)  # the packaged configs/ALGO.yml: the values rtg trains with
    args = [
        "--algo",
        algo,
        "--env",
        env_id,
        "--gym-packages",
        GYM_PACKAGE,
        "--conf-file",
        os.fspath(config),
        "--seed",
        str(int(seed)),
        "--device",
        "cpu",
        "--num-threads",
        "1",
    ]
    if conf.env_kwargs:  # nargs="+": an empty flag would be an error
        args += ["--env-kwargs", *_zoo_kwargs(conf.env_kwargs)]
    if conf.eval_env_kwargs:  # left out, the zoo evaluates on --env-kwargs' env: {} then, as rtg
        args += ["--eval-env-kwargs", *_zoo_kwargs(conf.eval_env_kwargs)]
    args += [
        "--eval-freq",
        str(int(conf.rtg.get("eval_freq", 50_000))),
        "--eval-episodes",
        str(int(conf.rtg.get("eval_episodes", 10))),
        "--save-freq",
        str(int(conf.rtg.get("checkpoint_freq", 50_000))),
    ]
    return args


_SHELL_SAFE = re.compile(r"[A-Za-z0-9_./:=+,@%-]+")
_SAFE_IN_DOUBLE_QUOTES = re.compile(r'[^"$`\\!]*')


def _shell_word(word: str) -> str:
    """``word`` as a POSIX shell reads it back, written for a person: ``terrain:"'rough'"``
    rather than shlex's ``'terrain:'"'"'rough'"'"''``."""
    if _SHELL_SAFE.fullmatch(word):
        return word
    key, colon, value = word.partition(":")
    if colon and _SHELL_SAFE.fullmatch(key) and _SAFE_IN_DOUBLE_QUOTES.fullmatch(value):
        return f'{key}:"{value}"'
    return shlex.quote(word)


def shell_line(argv: list[str]) -> str:
    """A command line that a POSIX shell splits back into ``argv``."""
    return " ".join(_shell_word(word) for word in argv)


def zoo_train_command(env_id: str, config: str | os.PathLike[str] = CONFIG_IN_A_CLONE, seed: int = 0) -> str:
    """The documented ``python -m rl_zoo3.train ...`` line for ``env_id`` (see :func:`zoo_train_args`)."""
    return shell_line(["python", "-m", "rl_zoo3.train", *zoo_train_args(env_id, config, seed)])


def zoo_enjoy_args(env_id: str, folder: str | os.PathLike[str], exp_id: int = 1, algo: str = ZOO_ALGO) -> list[str]:
    """The arguments of ``python -m rl_zoo3.enjoy`` that run an exported model, deterministically
    and without rendering, for ``-n 1000`` steps (the zoo's default)."""
    from rough_terrain_gym import envs

    return [
        "--algo",
        algo,
        "--env",
        envs.registered_id(env_id),
        "--gym-packages",
        GYM_PACKAGE,
        "-f",
        os.fspath(folder),
        "--exp-id",
        str(int(exp_id)),
        "--deterministic",
        "--no-render",
    ]


def zoo_enjoy_command(env_id: str, folder: str | os.PathLike[str], exp_id: int = 1, algo: str = ZOO_ALGO) -> str:
    return shell_line(["python", "-m", "rl_zoo3.enjoy", *zoo_enjoy_args(env_id, folder, exp_id, algo)])


# ---------------------------------------------------------------------- rtg export
@dataclasses.dataclass
class ExportResult:
    env_id: str
    source: str
    """What was exported: ``ppo`` (the shipped model) or the bundle's zip."""
    folder: Path
    """``OUT/ALGO/ENV_N``: the zoo's experiment folder."""
    exp_id: int
    files: list[Path]
    """Every file written, in the order listed in the module docstring."""
    env_wrapper: str | None = None
    """The wrapper the policy acts through (its config's ``env_wrapper``), or None."""
    algo: str = ZOO_ALGO
    """The model's algorithm: ``ppo``, ``sac`` or ``td3``, the zoo's folder name for it."""

    def as_json(self) -> dict[str, Any]:
        return {
            "env_id": self.env_id,
            "model": self.source,
            "folder": str(self.folder),
            "exp_id": self.exp_id,
            "files": [str(path) for path in self.files],
            "algo": self.algo,
            "enjoy": zoo_enjoy_command(self.env_id, self.folder.parent.parent, self.exp_id, self.algo),
            "env_wrapper": self.env_wrapper,
        }


def _resolve_model(model: str, env_id: str | None) -> tuple[Path, dict[str, str] | None, str, str | None]:
    """``(bundle path, checksums to hold it to, source label, env id)`` of ``rtg export``'s MODEL."""
    from rough_terrain_gym import envs
    from rough_terrain_gym.agents.evaluation import learned_prefix
    from rough_terrain_gym.agents.shipped import SHIPPED

    if env_id is not None:
        env_id = envs.registered_id(env_id)
    if not isinstance(model, str) or not model:
        raise ValueError("MODEL must be 'ppo' (the shipped model of --env), ALGO:PATH or a bundle's PATH")
    if model == "ppo":
        if env_id is None:
            raise ValueError(f"MODEL ppo is the shipped model of --env ENV_ID; choose from {list(envs.ENV_IDS)}")
        if env_id not in SHIPPED:
            raise ValueError(f"no shipped PPO model for {env_id}; shipped: {sorted(SHIPPED)}")
        entry = SHIPPED[env_id]
        return entry.model_path, entry.expected_sha256, "ppo", env_id
    prefix = learned_prefix(model)
    text = model[len(prefix) + 1 :] if prefix is not None else model
    if not text:
        raise ValueError(f"{prefix}: needs a path, e.g. {prefix}:runs/RUN/model.zip")
    path = Path(text)
    if not path.exists():
        raise ValueError(
            f"MODEL {model}: {path} does not exist (give ppo with --env, or a bundle's zip, sidecar or run folder)"
        )
    if path.is_dir():
        path = path / "model.zip"  # a run folder: its last model, as load_agent reads one
    return path, None, str(path), env_id


def _check_out(out: Path) -> None:
    """Refuse, before any work, an OUT that is a file or lies under one."""
    if out.exists() and not out.is_dir():
        raise ValueError(f"OUT {out} is a file, not a folder")
    for above in out.parents:
        if above.exists():
            if not above.is_dir():
                raise ValueError(f"OUT {out}: cannot create it: {above} is a file, not a folder")
            break


def _make_dirs(folder: Path, created: list[Path]) -> None:
    """``mkdir -p folder``, noting each folder it made (removed again if the export fails)."""
    missing = []
    for path in [folder, *folder.parents]:
        if path.exists():
            break
        missing.append(path)
    for path in reversed(missing):
        try:
            path.mkdir()
        except FileExistsError:
            continue
        created.append(path)


def _latest_exp_id(algo_dir: Path, env_id: str) -> int:
    """The zoo's ``get_latest_run_id``: the largest N of the folders ``ENV_N``."""
    latest = 0
    for path in algo_dir.glob(f"{env_id}_[0-9]*"):
        number = path.name[len(env_id) + 1 :]
        if number.isdigit():
            latest = max(latest, int(number))
    return latest


def _zoo_files(
    staging: Path, env_id: str, model_bytes: bytes, sidecar: dict[str, Any], normalization: Any, algo: str = ZOO_ALGO
) -> list[str]:
    """Write the experiment folder's files into ``staging``; returns their paths relative to it."""
    import yaml

    from rough_terrain_gym.agents import artifacts

    params = staging / env_id
    params.mkdir()
    written = [f"{env_id}.zip"]
    artifacts.atomic_write_bytes(staging / written[0], model_bytes)
    if normalization is not None:
        _save_vecnormalize(params / "vecnormalize.pkl", env_id, sidecar["env_kwargs"], normalization)
        written.append(f"{env_id}/vecnormalize.pkl")
    # config.yml: the hyperparameters as the zoo's train.py saves them (it reads back `normalize`
    # to decide whether to load vecnormalize.pkl)
    hyperparams = dict(sorted(sidecar["hyperparams"].items()))
    artifacts.atomic_write_bytes(params / "config.yml", yaml.safe_dump(hyperparams, sort_keys=True).encode())
    written.append(f"{env_id}/config.yml")
    # args.yml: what the zoo's train.py would have recorded; enjoy reads its env_kwargs
    rtg = sidecar["rtg"]
    eval_env_kwargs = {**sidecar["env_kwargs"], **rtg.get("eval_env_kwargs", {})}
    args = {
        "algo": algo,
        "conf_file": None,
        "device": "cpu",
        "env": env_id,
        "env_kwargs": sidecar["env_kwargs"] or None,
        "eval_env_kwargs": eval_env_kwargs or None,
        "eval_episodes": int(rtg.get("eval_episodes", 10)),
        "eval_freq": int(rtg.get("eval_freq", 50_000)),
        "gym_packages": [GYM_PACKAGE],
        "hyperparams": None,
        "n_timesteps": int(sidecar["total_timesteps"]),
        "num_threads": 1,
        "save_freq": int(rtg.get("checkpoint_freq", 50_000)),
        "seed": int(sidecar["seed"]),
    }
    artifacts.atomic_write_bytes(params / "args.yml", yaml.safe_dump(args, sort_keys=True).encode())
    written.append(f"{env_id}/args.yml")
    return written


def _save_vecnormalize(path: Path, env_id: str, env_kwargs: dict[str, Any], arrays: dict[str, Any]) -> None:
    """A real VecNormalize around the model's env, holding the bundle's statistics and
    settings, saved with ``VecNormalize.save``. ``training`` is left True, as the zoo's own
    files have it (its ``train.py -i`` goes on updating the statistics); the zoo's enjoy and
    the documented plain stable-baselines3 use turn it and ``norm_reward`` off."""
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from rough_terrain_gym.agents.artifacts import apply_normalization
    from rough_terrain_gym.agents.training import make_env

    venv = DummyVecEnv([lambda: make_env(env_id, env_kwargs)])
    try:
        vec = VecNormalize(
            venv,
            training=True,
            norm_obs=bool(arrays["norm_obs"]),
            norm_reward=bool(arrays["norm_reward"]),
            clip_obs=float(arrays["clip_obs"]),
            clip_reward=float(arrays["clip_reward"]),
            gamma=float(arrays["gamma"]),
            epsilon=float(arrays["epsilon"]),
        )
        apply_normalization(vec, arrays)
        vec.save(str(path))
    finally:
        venv.close()


def export_model(model: str, out: str | os.PathLike[str], env_id: str | None = None) -> ExportResult:
    """Write ``model`` in rl-baselines3-zoo's layout under ``out`` (see the module docstring).

    :param model: ``"ppo"`` (the shipped model of ``env_id``), ``"ppo:PATH"`` or ``PATH``: a
        bundle's zip, its sidecar, its stem, or a run folder (its ``model`` bundle).
    :param out: the zoo's log folder; ``out/ppo/ENV_N`` is written with N the next free
        experiment id (1 in a new folder), made whole under a temporary name and renamed in.
    :param env_id: for ``"ppo"``, which shipped model; for a path, the env the bundle must be of.
    :raises ValueError: (a ModelFileError for a bundle) with a one-line message, before
        anything is written.
    :raises OSError: a write that failed midway; what this call had written is removed.
    """
    from rough_terrain_gym.agents import artifacts
    from rough_terrain_gym.agents.artifacts import ModelFileError
    from rough_terrain_gym.agents.training import load_agent

    if not isinstance(out, (str, os.PathLike)):
        raise ValueError(f"OUT must be a path, got {out!r:.80}")
    if not os.fspath(out):
        raise ValueError("OUT must not be empty")
    out = Path(out)
    _check_out(out)
    from rough_terrain_gym.agents.evaluation import learned_prefix

    path, expected, source, env_id = _resolve_model(model, env_id)
    prefix = learned_prefix(model) if isinstance(model, str) else None
    agent = load_agent(path, expected_sha256=expected, algo=prefix)  # every check loading does
    sidecar = agent.sidecar
    if env_id is not None and sidecar["env_id"] != env_id:
        raise ValueError(f"model {path} was trained on {sidecar['env_id']}, not {env_id}")
    env_id = sidecar["env_id"]
    zip_path = artifacts.bundle_paths(artifacts.stem_of(path))[0]
    model_bytes = artifacts.read_limited(zip_path, artifacts.MAX_MODEL_BYTES, "model file")
    wanted = expected["model"] if expected is not None else sidecar["model_sha256"]
    if hashlib.sha256(model_bytes).hexdigest() != wanted:
        raise ModelFileError(f"model file {zip_path} changed while it was exported; refusing to copy it")

    algo_dir = out / agent.algo
    created: list[Path] = []
    staging = None
    try:
        try:
            _make_dirs(algo_dir, created)
            staging = Path(tempfile.mkdtemp(prefix=f".{env_id}_export-", dir=algo_dir))
        except OSError as err:
            raise ValueError(f"OUT {out}: cannot write there ({err.strerror or err})") from None
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(staging, 0o777 & ~umask)  # as mkdir would make it, not mkdtemp's 0700
        names = _zoo_files(staging, env_id, model_bytes, sidecar, agent.normalization, agent.algo)
        exp_id = _latest_exp_id(algo_dir, env_id) + 1
        while True:  # claim ENV_N with mkdir (atomic), then rename the whole folder onto it
            if exp_id > MAX_EXP_ID:
                raise ValueError(f"OUT {out}: {MAX_EXP_ID} experiments of {env_id} exist already")
            folder = algo_dir / f"{env_id}_{exp_id}"
            try:
                folder.mkdir()
            except FileExistsError:
                exp_id += 1
                continue
            try:
                os.rename(staging, folder)  # onto our own empty folder: one step
            except OSError:
                folder.rmdir()
                raise
            staging = None
            break
    except BaseException:
        if staging is not None:
            shutil.rmtree(staging, ignore_errors=True)
        for path_made in reversed(created):
            try:
                path_made.rmdir()
            except OSError:
                pass
        raise
    wrapper = sidecar["hyperparams"].get("env_wrapper")
    return ExportResult(env_id, source, folder, exp_id, [folder / name for name in names], wrapper, agent.algo)


def describe(result: ExportResult) -> str:
    """``rtg export``'s text report."""
    lines = [f"exported {result.source} ({result.env_id}) to {result.folder}:"]
    lines += [f"  {path}" for path in result.files]
    enjoy = zoo_enjoy_command(result.env_id, result.folder.parent.parent, result.exp_id, result.algo)
    lines.append(f"run it with the zoo: {enjoy}")
    lines.append(
        f"or in stable-baselines3: {result.algo.upper()}.load(ZIP, "
        'custom_objects={"learning_rate": 0.0, "lr_schedule": lambda _: 0.0}) '
        "and VecNormalize.load(PKL, venv), then training and norm_reward False"
    )
    wrapper = result.env_wrapper
    if wrapper is not None:
        lines.append(
            f"the policy acts through {wrapper} (config.yml's env_wrapper, which the zoo applies): "
            "step the env inside it, for its actions are not the env's own"
        )
    lines.append(
        "note: the .zip and vecnormalize.pkl are stable-baselines3's pickle-based formats, which run code when "
        "loaded: share and load them as you would a script"
    )
    return "\n".join(lines)


__all__ = [
    "ExportResult",
    "describe",
    "export_model",
    "shell_line",
    "zoo_enjoy_args",
    "zoo_enjoy_command",
    "zoo_train_args",
    "zoo_train_command",
]
