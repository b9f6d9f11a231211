"""``rtg train``: the config, the run folder, save/load/resume round trips, Ctrl-C, and refused
model files."""

import base64
import inspect
import json
import pickle
import re
import subprocess
import sys
import zipfile
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml

from rough_terrain_gym import envs
from rough_terrain_gym.agents.artifacts import ModelFileError, bundle_paths, sha256_of
from rough_terrain_gym.agents.cli import main
from rough_terrain_gym.agents.training import (
    EVAL_SEED_OFFSET,
    LinearSchedule,
    apply_normalization,
    default_config_path,
    load_agent,
    load_config,
    train,
)

ZOO_OWN_KEYS = {"n_envs", "n_timesteps", "normalize", "policy", "policy_kwargs", "env_wrapper", "frame_stack"}


def _kill_once_there(argv, out, pattern, delay, poll):
    """Start ``argv``, wait for a file matching ``pattern`` under ``out``, then ``delay`` s more,
    and SIGKILL it: a run killed at a moment its own files choose."""
    import os
    import signal
    import subprocess
    import time

    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        while not list(out.glob(pattern)) and time.monotonic() < deadline:
            time.sleep(poll)
        time.sleep(delay)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait()


def _shipped_config_quick_to_clone(folder: Path, **entry) -> Path:
    """configs/ppo.yml with the SRR's cloning cut to 512 states and one epoch (the recipe's
    200,000 take a minute and a half), and ``entry``'s keys over the SRR's entry."""
    data = yaml.safe_load(default_config_path().read_text())
    data["rtg"]["SRRReconfig-v0"]["pretrain"] = {"reference": "cg", "samples": 512, "envs": 8, "epochs": 1}
    data["SRRReconfig-v0"].update(entry)
    path = folder / "ppo-quick.yml"
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.fixture(scope="module")
def srr_run(tmp_path_factory):
    """One short SRR run through the command line, of the shipped recipe but for the amount of
    cloning: 2,048 steps on two envs."""
    out = tmp_path_factory.mktemp("runs")
    config = _shipped_config_quick_to_clone(tmp_path_factory.mktemp("config"))
    argv = ["train", "SRRReconfig-v0", "--timesteps", "2048", "--n-envs", "2", "--out", str(out), "--json"]
    code = main([*argv, "--config", str(config)])
    assert code == 0
    (run_dir,) = out.iterdir()
    return run_dir


# ---------------------------------------------------------------------- config
def test_shipped_config_has_every_id_and_valid_entries():
    for env_id in envs.ENV_IDS:
        config = load_config(env_id)
        assert config.n_envs >= 1 and config.n_timesteps >= 1
        kwargs = config.model_kwargs()
        if env_id == "SRRReconfig-v0":
            # The clone of CG, kept: PPO's one rollout at learning rate 0 moves nothing.
            assert kwargs["learning_rate"] == 0.0 and config.rtg["pretrain"]["reference"] == "cg"
        else:
            assert isinstance(kwargs["learning_rate"], LinearSchedule)
            assert kwargs["learning_rate"](1.0) == pytest.approx(3e-4)
            assert kwargs["learning_rate"](0.5) == pytest.approx(1.5e-4)
        gym.make(env_id, **config.eval_env_kwargs).close()  # the env kwargs are real arguments


def test_config_reads_the_way_the_zoo_reads_it():
    """rl-baselines3-zoo looks up the id's own entry (YAML merge keys already applied) and passes
    every key it does not consume to PPO's constructor: each must be a PPO argument."""
    from stable_baselines3 import PPO

    data = yaml.safe_load(default_config_path().read_text())
    accepted = set(inspect.signature(PPO.__init__).parameters)
    for env_id in envs.ENV_IDS:
        entry = data[env_id]
        assert entry["policy"] == "MlpPolicy"
        rest = set(entry) - ZOO_OWN_KEYS
        assert rest <= accepted, rest - accepted
        assert isinstance(entry["normalize"], (bool, dict))  # the zoo would eval() a string
        assert isinstance(entry["policy_kwargs"], dict)
        for key in ("learning_rate", "clip_range"):
            value = entry.get(key)
            assert value is None or isinstance(value, float) or re.fullmatch(r"lin_[0-9.e+-]+", value)
        # rtg's own merged view agrees with the zoo's on every zoo key
        assert load_config(env_id).entry == {**data["default"], **entry}


def test_real_zoo_preprocesses_the_config_if_installed():
    exp_manager = pytest.importorskip("rl_zoo3.exp_manager")
    data = yaml.safe_load(default_config_path().read_text())
    for env_id in envs.ENV_IDS:
        manager = exp_manager.ExperimentManager.__new__(exp_manager.ExperimentManager)
        manager.verbose, manager.n_timesteps, manager.optimize_hyperparameters = 0, 0, False
        manager.n_evaluations, manager.normalize, manager.normalize_kwargs = 1, False, {}
        manager.frame_stack, manager.monitor_kwargs = None, {}
        hyperparams, *_ = manager._preprocess_hyperparams(dict(data[env_id]))
        from stable_baselines3 import PPO

        PPO(env=gym.make(env_id), **hyperparams)  # everything left is a valid PPO argument


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("SRRReconfig-v0: {n_step: 64}", "unknown hyperparameter 'n_step'"),
        ("SRRReconfig-v0: {policy_kwargs: 'dict(net_arch=[64])'}", "evaluates no strings"),
        ("SRRReconfig-v0: {normalize: 'dict(norm_obs=True)'}", "evaluates no strings"),
        ("SRRReconfig-v0: {learning_rate: exp_0.1}", "not a schedule"),
        ("SRRReconfig-v0: {n_envs: 0}", "n_envs must be a positive whole number"),
        ("SRRReconfig-v0: {policy_kwargs: {net_arch: [8], activation_fn: gelu}}", "activation_fn"),
        ("rtg: {SRRReconfig-v0: {env_kwarg: {}}}\nSRRReconfig-v0: {}", "unknown rtg setting 'env_kwarg'"),
        ("SRRReconfig-v0: {env_wrapper: os.system}", "env_wrapper must be one of"),
        ("[1, 2]", "must map env ids"),
        ("SRRReconfig-v0: {n_envs: [", "not valid YAML"),
    ],
)
def test_bad_config_raises_naming_the_problem(tmp_path, text, message):
    path = tmp_path / "ppo.yml"
    path.write_text(text)
    with pytest.raises(ValueError, match=re.escape(message)):
        load_config("SRRReconfig-v0", path)


def test_a_wrapper_is_refused_for_an_env_it_does_not_wrap(tmp_path):
    path = tmp_path / "ppo.yml"
    path.write_text("HighSpeedTraverse-v0: {env_wrapper: rough_terrain_gym.envs.srr.wrappers.JointDeltaAction}")
    with pytest.raises(ValueError, match="wraps only SRRReconfig-v0"):
        load_config("HighSpeedTraverse-v0", path)


# ---------------------------------------------------------------------- the run folder
def test_train_writes_the_run_folder(srr_run):
    assert re.fullmatch(r"SRRReconfig-v0__ppo__0__\d{8}-\d{6}", srr_run.name)
    for name in ("config.yml", "run.json", "model.zip", "model.json", "model.vecnormalize.npz", "progress.csv"):
        assert (srr_run / name).is_file(), name
    record = json.loads((srr_run / "run.json").read_text())
    assert record["status"] == "finished" and record["num_timesteps"] == 2048
    assert record["sessions"][0]["command"][:2] == ["rtg", "train"] or record["sessions"][0]["command"]
    sidecar = json.loads((srr_run / "model.json").read_text())
    assert sidecar["model_sha256"] == sha256_of(srr_run / "model.zip")
    assert sidecar["normalization_sha256"] == sha256_of(srr_run / "model.vecnormalize.npz")
    assert yaml.safe_load((srr_run / "config.yml").read_text())["SRRReconfig-v0"]["n_envs"] == 2
    pytest.importorskip("tensorboard")
    assert any((srr_run / "tb").iterdir())


def test_loaded_agent_acts_as_the_trained_model(srr_run):
    """Weights-only loading with the saved normalization gives the actions that stable-baselines3's
    own loader and VecNormalize give, within 1e-4."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from rough_terrain_gym.agents.artifacts import load_normalization_arrays

    env = gym.make("SRRReconfig-v0", terrain_split="test")
    agent = load_agent(srr_run, env)
    reference = PPO.load(srr_run / "model.zip", device="cpu")  # our own fresh file: trusted here
    vec = VecNormalize(DummyVecEnv([lambda: gym.make("SRRReconfig-v0")]), training=False)
    apply_normalization(vec, load_normalization_arrays(srr_run / "model.vecnormalize.npz"))
    assert agent.action_map is not None  # the shipped config's policy moves the joints
    obs, _ = env.reset(seed=3)
    for _ in range(30):
        ours, _ = agent.predict(obs, deterministic=True)
        theirs, _ = reference.predict(vec.normalize_obs(obs[None]), deterministic=True)
        np.testing.assert_allclose(ours, agent.action_map.targets(obs, theirs[0]), atol=1e-4)
        obs, _, terminated, truncated, _ = env.step(ours)
        if terminated or truncated:
            obs, _ = env.reset()


def test_resume_carries_the_step_count_and_normalization(srr_run, tmp_path):
    import shutil

    run = tmp_path / srr_run.name
    shutil.copytree(srr_run, run)
    before = json.loads((run / "model.json").read_text())
    count_before = float(np.load(run / "model.vecnormalize.npz")["obs_count"])
    result = train("SRRReconfig-v0", timesteps=4096, resume=run, progress=False)
    assert result.run_dir == run and result.num_timesteps == 4096 and not result.interrupted
    after = json.loads((run / "model.json").read_text())
    assert after["num_timesteps"] == 4096 and before["num_timesteps"] == 2048
    assert after["seed"] == before["seed"] and after["hyperparams"] == before["hyperparams"]
    # the normalization went on from the saved statistics instead of starting afresh
    assert float(np.load(run / "model.vecnormalize.npz")["obs_count"]) > count_before + 2000
    record = json.loads((run / "run.json").read_text())
    assert len(record["sessions"]) == 2 and record["num_timesteps"] == 4096


def test_ctrl_c_saves_before_exiting_and_the_save_resumes(tmp_path):
    def interrupt_after_some_steps(model):
        inner = model.get_env().venv
        original = inner.step_wait
        calls = {"n": 0}

        def step_wait():
            calls["n"] += 1
            if calls["n"] == 700:
                raise KeyboardInterrupt
            return original()

        inner.step_wait = step_wait

    result = train(
        "SRRReconfig-v0",
        timesteps=8192,
        n_envs=2,
        config_path=_shipped_config_quick_to_clone(tmp_path, learning_rate="lin_3e-4"),
        out=tmp_path / "runs",
        progress=False,
        learn_hook=interrupt_after_some_steps,
    )
    assert result.interrupted
    sidecar = json.loads((result.run_dir / "model.json").read_text())
    assert 0 < sidecar["num_timesteps"] < 8192
    assert json.loads((result.run_dir / "run.json").read_text())["status"] == "interrupted"
    load_agent(result.run_dir)  # whole and loadable
    resumed = train("SRRReconfig-v0", timesteps=sidecar["num_timesteps"] + 512, resume=result.model, progress=False)
    assert resumed.num_timesteps >= sidecar["num_timesteps"] + 512


def test_evaluate_takes_a_run_folder_as_ppo_path(srr_run, capsys):
    code = main(["evaluate", "SRRReconfig-v0", "--policy", f"ppo:{srr_run}", "--episodes", "1", "--json"])
    assert code == 0
    report = json.loads(capsys.readouterr().out)
    entry = report["policies"][f"ppo:{srr_run}"]
    assert set(entry["stats"]["mean_stability_deg"]) == {"n", "mean", "iqm", "ci95_low", "ci95_high"}


# ---------------------------------------------------------------------- refused files
def _copy_bundle(run: Path, dest: Path) -> Path:
    dest.mkdir()
    for path in bundle_paths(run / "model"):
        (dest / path.name).write_bytes(path.read_bytes())
    return dest / "model.zip"


def test_tampered_model_is_refused(srr_run, tmp_path, capsys):
    model = _copy_bundle(srr_run, tmp_path / "b")
    data = bytearray(model.read_bytes())
    data[len(data) // 2] ^= 0xFF
    model.write_bytes(bytes(data))
    with pytest.raises(ModelFileError, match="does not match its checksum"):
        load_agent(model)
    code = main(["evaluate", "SRRReconfig-v0", "--policy", f"ppo:{model}", "--episodes", "1"])
    err = capsys.readouterr().err
    assert code == 2 and "does not match its checksum" in err and len(err.strip().splitlines()) == 1


def test_truncated_model_is_refused(srr_run, tmp_path):
    model = _copy_bundle(srr_run, tmp_path / "b")
    model.write_bytes(model.read_bytes()[:1000])
    with pytest.raises(ModelFileError, match="truncated or was altered"):
        load_agent(model)


def test_model_without_sidecar_is_refused_as_incomplete(srr_run, tmp_path):
    model = _copy_bundle(srr_run, tmp_path / "b")
    (tmp_path / "b" / "model.json").unlink()
    with pytest.raises(ModelFileError, match="incomplete"):
        load_agent(model)


def test_tampered_normalization_is_refused(srr_run, tmp_path):
    model = _copy_bundle(srr_run, tmp_path / "b")
    npz = tmp_path / "b" / "model.vecnormalize.npz"
    npz.write_bytes(npz.read_bytes()[:-10])
    with pytest.raises(ModelFileError, match="normalization file"):
        load_agent(model)


class _Payload:
    def __init__(self, marker: str) -> None:
        self.marker = marker

    def __reduce__(self):
        return (Path.touch, (Path(self.marker),))


def test_loading_executes_nothing_even_with_a_pickle_in_the_model(srr_run, tmp_path):
    """A model whose pickled ``data`` entry would run code, with a sidecar that vouches for it:
    loading reads the weights and never unpickles, so the code never runs."""
    model = _copy_bundle(srr_run, tmp_path / "b")
    marker = tmp_path / "executed"
    evil = {"observation_space": {":type:": "x", ":serialized:": base64.b64encode(pickle.dumps(_Payload(str(marker))))}}
    evil["observation_space"][":serialized:"] = evil["observation_space"][":serialized:"].decode()
    rebuilt = tmp_path / "rebuilt.zip"
    with zipfile.ZipFile(model) as src, zipfile.ZipFile(rebuilt, "w") as dst:
        for item in src.infolist():
            dst.writestr(item, json.dumps(evil) if item.filename == "data" else src.read(item.filename))
    model.write_bytes(rebuilt.read_bytes())
    sidecar_path = tmp_path / "b" / "model.json"
    sidecar = json.loads(sidecar_path.read_text())
    sidecar["model_sha256"] = sha256_of(model)
    sidecar_path.write_text(json.dumps(sidecar))
    agent = load_agent(model)
    agent.predict(np.zeros(31, dtype=np.float32))
    assert not marker.exists()


def test_checkpoints_are_written_whole(tmp_path):
    """Checkpoints go through a temporary file and a rename: the folder never holds a partial
    bundle, and no temporary file is left behind."""
    config = tmp_path / "ppo.yml"
    config.write_text(
        yaml.safe_dump(
            {
                "SRRReconfig-v0": {"n_envs": 2, "n_steps": 64, "batch_size": 64, "n_epochs": 1, "n_timesteps": 512},
                "rtg": {"SRRReconfig-v0": {"checkpoint_freq": 128, "eval_freq": 256, "eval_episodes": 1}},
            }
        )
    )
    result = train("SRRReconfig-v0", config_path=config, out=tmp_path / "runs", progress=False)
    checkpoints = sorted((result.run_dir / "checkpoints").iterdir())
    stems = {p.name.split(".")[0] for p in checkpoints}
    assert len(stems) == 4  # at 128, 256, 384 and 512 steps
    for stem in stems:
        load_agent(result.run_dir / "checkpoints" / f"{stem}.zip")
    assert not list(result.run_dir.rglob("*.tmp"))
    evaluations = np.load(result.run_dir / "eval" / "evaluations.npz")
    assert list(evaluations["timesteps"]) == [256, 512]
    assert EVAL_SEED_OFFSET >= 10_000


@pytest.mark.slow
@pytest.mark.parametrize("delay", [0.0, 0.13, 0.31])
def test_a_run_killed_at_any_moment_leaves_loadable_checkpoints(tmp_path, delay):
    """SIGKILL (no chance to clean up) while checkpoints are being written every few steps:
    every bundle the folder shows as complete loads, and the run resumes from the folder."""
    import sys

    config = tmp_path / "ppo.yml"
    config.write_text(
        yaml.safe_dump(
            {
                "SRRReconfig-v0": {"n_envs": 1, "n_steps": 32, "batch_size": 32, "n_epochs": 1, "n_timesteps": 10**6},
                "rtg": {"SRRReconfig-v0": {"checkpoint_freq": 32, "eval_freq": 10**9}},
            }
        )
    )
    out = tmp_path / "runs"
    argv = [
        sys.executable,
        "-m",
        "rough_terrain_gym.agents.cli",
        "train",
        "SRRReconfig-v0",
        "--config",
        str(config),
        "--out",
        str(out),
    ]
    _kill_once_there(argv, out, "*/checkpoints/*.json", delay, poll=0.05)
    (run,) = out.iterdir()
    complete = list((run / "checkpoints").glob("*.json"))
    assert complete
    for sidecar in complete:
        load_agent(sidecar)
    resumed = train("SRRReconfig-v0", timesteps=None, resume=run, progress=False, learn_hook=_stop_at_once)
    assert resumed.interrupted and resumed.num_timesteps >= max(
        json.loads(s.read_text())["num_timesteps"] for s in complete
    )


def _stop_at_once(model):
    raise KeyboardInterrupt


@pytest.mark.slow
@pytest.mark.parametrize("signame", ["SIGINT", "SIGTERM"])
def test_ctrl_c_or_sigterm_to_the_command_saves_and_says_how_to_resume(tmp_path, signame):
    import os
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "runs"
    argv = [
        sys.executable,
        "-m",
        "rough_terrain_gym.agents.cli",
        "train",
        "SRRReconfig-v0",
        "--n-envs",
        "2",
        "--out",
        str(out),
        "--config",
        # Long enough that the signal lands inside learn(): the recipe's own 2,048 steps may not be.
        str(_shipped_config_quick_to_clone(tmp_path, n_timesteps=100_000)),
    ]
    # A suite started in the background by a shell (nohup ... &) ignores SIGINT, and a child
    # inherits that: Python then installs no Ctrl-C handler. The child gets the default back.
    proc = subprocess.Popen(
        argv,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    deadline = time.monotonic() + 120
    while not list(out.glob("*/progress.csv")) and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(1.0)  # well inside learn()
    os.kill(proc.pid, getattr(signal, signame))
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr[-500:]
    assert "interrupted at" in stdout and "--resume" in stdout
    (run,) = out.iterdir()
    assert json.loads((run / "run.json").read_text())["status"] == "interrupted"
    load_agent(run)


def _tiny_config(tmp_path, entry=None, **rtg):
    config = tmp_path / "ppo.yml"
    settings = {"checkpoint_freq": 64, "eval_freq": 64, "eval_episodes": 1, **rtg}
    hyper = {"n_envs": 1, "n_steps": 32, "batch_size": 32, "n_epochs": 1, "n_timesteps": 128, **(entry or {})}
    config.write_text(yaml.safe_dump({"SRRReconfig-v0": hyper, "rtg": {"SRRReconfig-v0": settings}}))
    return config


def test_resume_keeps_the_evaluation_history_and_every_sessions_log(tmp_path):
    first = train("SRRReconfig-v0", config_path=_tiny_config(tmp_path), out=tmp_path / "runs", progress=False)
    evaluations = np.load(first.run_dir / "eval" / "evaluations.npz")
    assert list(evaluations["timesteps"]) == [64, 128]
    train("SRRReconfig-v0", timesteps=256, resume=first.run_dir, progress=False)
    evaluations = np.load(first.run_dir / "eval" / "evaluations.npz")
    assert list(evaluations["timesteps"]) == [64, 128, 192, 256]
    assert (first.run_dir / "progress.csv").stat().st_size > 0
    assert (first.run_dir / "progress-2.csv").stat().st_size > 0


def test_resume_from_a_folder_skips_a_bundle_whose_files_disagree(srr_run, tmp_path):
    """A kill between a bundle's renames leaves a new zip beside the old sidecar: the run
    resumes from the newest bundle that passes its checks instead of stopping."""
    import shutil

    from rough_terrain_gym.agents.training import _resume_target

    run = tmp_path / srr_run.name
    shutil.copytree(srr_run, run)
    ckpt = run / "checkpoints"
    ckpt.mkdir(exist_ok=True)
    for path in bundle_paths(run / "model"):
        shutil.copy(path, ckpt / path.name.replace("model", "step_000001024"))
    sidecar = json.loads((ckpt / "step_000001024.json").read_text())
    sidecar["num_timesteps"] = 1024
    (ckpt / "step_000001024.json").write_text(json.dumps(sidecar))
    (run / "model.zip").write_bytes((run / "model.zip").read_bytes()[::-1])  # torn: disagrees with model.json
    assert _resume_target(run) == (run, ckpt / "step_000001024")


def test_run_json_is_not_taken_for_a_bundle(srr_run):
    from rough_terrain_gym.agents.artifacts import complete_bundles

    assert [stem.name for _steps, stem in complete_bundles(srr_run)] == ["model"]


def test_a_run_that_fails_says_so_in_run_json(tmp_path):
    def explode(model):
        raise RuntimeError("boom")

    with pytest.raises(RuntimeError, match="boom"):
        train("SRRReconfig-v0", config_path=_tiny_config(tmp_path), out=tmp_path / "runs", learn_hook=explode)
    (run,) = (tmp_path / "runs").iterdir()
    assert json.loads((run / "run.json").read_text())["status"] == "failed"


@pytest.mark.parametrize("key", ["checkpoint_freq", "eval_freq", "eval_episodes"])
def test_rtg_frequencies_must_be_whole_numbers(tmp_path, key):
    with pytest.raises(ValueError, match=f"rtg.{key} must be a whole number"):
        load_config("SRRReconfig-v0", _tiny_config(tmp_path, **{key: 0}))


def test_a_model_for_other_spaces_is_refused_by_shape_not_as_corrupt(srr_run):
    env = gym.make("SRRReconfig-v0", reconfigure="shoulders")
    with pytest.raises(ValueError, match=r"action_space of shape \(5,\)"):
        load_agent(srr_run, env)


# ---------------------------------------------------------------------- workers in fresh processes
def _one_line_error(err: str, message: str) -> None:
    line = err.rsplit("\r", 1)[-1]  # a progress bar may draw first, erasing itself with carriage returns
    assert "Traceback" not in err and err.count("\n") == 1, err
    assert line.startswith("rtg: error: ") and message in line, err


VEC_CONFIG = {"n_envs": 2, "n_steps": 16, "batch_size": 32, "n_timesteps": 32}


@pytest.mark.parametrize(
    ("vec_env", "start_method"),
    [
        ("dummy", None),
        ("native", None),
        ("subproc", None),
        ("subproc", "fork"),
        ("subproc", "forkserver"),
        ("subproc", "spawn"),
    ],
)
def test_every_vec_env_and_start_method_trains_through_the_cli(tmp_path, monkeypatch, capsys, vec_env, start_method):
    """forkserver and spawn workers start as fresh interpreters that never imported ``envs``:
    the ids they are handed must resolve there. Each run completes with its model bundle."""
    import multiprocessing

    methods = []
    real_get_context = multiprocessing.get_context
    monkeypatch.setattr(multiprocessing, "get_context", lambda m=None: methods.append(m) or real_get_context(m))
    config = _tiny_config(tmp_path, VEC_CONFIG, checkpoint_freq=32, eval_freq=32)
    argv = ["train", "SRRReconfig-v0", "--config", str(config), "--out", str(tmp_path / "runs"), "--json"]
    argv += ["--vec-env", vec_env] + (["--start-method", start_method] if start_method else [])
    assert main(argv) == 0, capsys.readouterr().err[-2000:]
    payload = json.loads(capsys.readouterr().out)
    run = Path(payload["run_dir"])
    assert payload["num_timesteps"] == 32 and json.loads((run / "run.json").read_text())["status"] == "finished"
    for stem in ("model", "best", "checkpoints/step_000000032"):
        load_agent(run / f"{stem}.zip")
    assert sorted(p.name for p in (run / "monitor" / "session-1").iterdir()) == ["0.monitor.csv", "1.monitor.csv"]
    if start_method is not None:
        assert start_method in methods


def test_ids_given_to_workers_resolve_in_a_fresh_interpreter():
    """What a spawned worker does: gym.make of the id with nothing of ours imported."""
    from rough_terrain_gym.agents.training import qualified_id

    ids = [qualified_id(env_id) for env_id in envs.ENV_IDS]
    code = (
        "import sys, gymnasium as gym\n"
        "for i in sys.argv[1:]: gym.make(i).close()\n"
        "assert 'rough_terrain_gym.envs' in sys.modules"
    )
    proc = subprocess.run([sys.executable, "-c", code, *ids], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    bare = subprocess.run([sys.executable, "-c", code, envs.ENV_IDS[0]], capture_output=True, text=True, timeout=120)
    assert bare.returncode != 0 and "NameNotFound" in bare.stderr  # why the ids are qualified


def test_every_id_training_and_loading_hand_to_gymnasium_is_module_qualified(tmp_path, monkeypatch):
    import gymnasium

    made = []
    real_make = gymnasium.make
    monkeypatch.setattr(gymnasium, "make", lambda env_id, **kw: made.append(env_id) or real_make(env_id, **kw))
    result = train("SRRReconfig-v0", config_path=_tiny_config(tmp_path), out=tmp_path / "runs", progress=False)
    train("SRRReconfig-v0", timesteps=192, resume=result.run_dir, progress=False)
    load_agent(result.run_dir)
    assert made and set(made) == {"rough_terrain_gym:SRRReconfig-v0"}


# ---------------------------------------------------------------------- arguments and outputs
BAD_TRAIN_FLAGS = [
    (["--seed", "-1"], "seed must be from 0 to 4294967295"),
    (["--seed", str(2**32)], "seed must be from 0 to 4294967295"),
    (["--timesteps", "0"], "timesteps must be at least 1"),
    (["--n-envs", "0"], "n_envs must be from 1 to 256"),
    (["--n-envs", "100000"], "n_envs must be from 1 to 256"),
    (["--threads", "0"], "threads must be from 1"),
    (["--exp", "../../x"], "exp must be"),
    (["--exp", "a/b"], "exp must be"),
    (["--exp", "."], "exp must be"),
    (["--exp", ".."], "exp must be"),
    (["--exp", ""], "exp must be"),
    (["--exp", "x" * 65], "exp must be"),
    (["--start-method", "spawn"], "applies to vec_env 'subproc' only"),
]


@pytest.mark.parametrize(("flags", "message"), BAD_TRAIN_FLAGS)
def test_bad_train_flags_are_refused_before_any_folder_exists(tmp_path, capsys, flags, message):
    out = tmp_path / "runs"
    argv = ["train", "SRRReconfig-v0", "--config", str(_tiny_config(tmp_path)), "--out", str(out), *flags]
    assert main(argv) == 2
    _one_line_error(capsys.readouterr().err, message)
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["ppo.yml"]


def _unwritable_folder(tmp_path):
    import os

    if os.geteuid() == 0:
        pytest.skip("root writes into a read-only folder")
    folder = tmp_path / "readonly"
    folder.mkdir()
    folder.chmod(0o500)
    return folder


@pytest.mark.parametrize(
    ("where", "message"),
    [
        ("a file", "is not a folder"),
        ("under a file", "cannot create it"),
        ("read-only", "cannot create a run folder there"),
        ("under read-only", "cannot create it"),
    ],
)
def test_an_unusable_out_is_refused_in_one_line_before_any_work(tmp_path, capsys, where, message):
    afile = tmp_path / "afile"
    afile.write_text("x")
    out = {
        "a file": lambda: afile,
        "under a file": lambda: afile / "runs",
        "read-only": lambda: _unwritable_folder(tmp_path),
        "under read-only": lambda: _unwritable_folder(tmp_path) / "runs",
    }[where]()
    config = _tiny_config(tmp_path)
    assert main(["train", "SRRReconfig-v0", "--config", str(config), "--out", str(out)]) == 2
    _one_line_error(capsys.readouterr().err, message)
    assert afile.read_text() == "x" and not (out.is_dir() and any(out.iterdir()))


BAD_TRAIN_ARGUMENTS = [
    ({"timesteps": True}, "timesteps must be a whole number"),
    ({"timesteps": 64.0}, "timesteps must be a whole number"),
    ({"timesteps": "64"}, "timesteps must be a whole number"),
    ({"timesteps": -3}, "timesteps must be at least 1"),
    ({"seed": True}, "seed must be a whole number"),
    ({"seed": 1.0}, "seed must be a whole number"),
    ({"seed": -1}, "seed must be from 0"),
    ({"seed": 2**32}, "seed must be from 0"),
    ({"n_envs": 2.0}, "n_envs must be a whole number"),
    ({"n_envs": 0}, "n_envs must be from 1"),
    ({"threads": False}, "threads must be a whole number"),
    ({"progress": "yes"}, "progress must be true or false"),
    ({"command": "rtg train"}, "command must be a list of strings"),
    ({"learn_hook": 5}, "learn_hook must be callable"),
    ({"exp": 3}, "exp must be"),
    ({"algo": "a2c"}, "algo must be one of"),
    ({"exp": "../x"}, "exp must be"),
    ({"out": 5}, "out must be a path"),
    ({"vec_env": "thread"}, "vec_env must be one of"),
    ({"vec_env": "subproc", "start_method": "thread"}, "start_method must be one of"),
    ({"resume": 5}, "does not exist"),
]


@pytest.mark.parametrize(("kwargs", "message"), BAD_TRAIN_ARGUMENTS)
def test_train_checks_its_arguments_as_a_library_call(tmp_path, kwargs, message):
    kwargs = {"config_path": _tiny_config(tmp_path), "out": tmp_path / "runs", "progress": False, **kwargs}
    with pytest.raises(ValueError, match=re.escape(message)):
        train("SRRReconfig-v0", **kwargs)
    assert not (tmp_path / "runs").exists()


def test_numpy_integers_are_whole_numbers(tmp_path):
    result = train(
        "SRRReconfig-v0",
        timesteps=np.int64(32),
        seed=np.uint32(2**32 - 1),
        config_path=_tiny_config(tmp_path),
        out=tmp_path / "runs",
        progress=False,
    )
    assert result.num_timesteps == 32 and result.run_dir.name.startswith("SRRReconfig-v0__ppo__4294967295__")
    resumed = train("SRRReconfig-v0", timesteps=64, resume=result.run_dir, progress=False)  # seed + steps wraps
    assert resumed.num_timesteps == 64


def test_a_resume_keeps_its_own_settings(tmp_path):
    result = train("SRRReconfig-v0", config_path=_tiny_config(tmp_path), out=tmp_path / "runs", progress=False)
    for kwargs in ({"n_envs": 2}, {"config_path": _tiny_config(tmp_path)}):
        with pytest.raises(ValueError, match="keeps its own settings"):
            train("SRRReconfig-v0", resume=result.run_dir, progress=False, **kwargs)


# ---------------------------------------------------------------------- a full disk
def _failing_writes(monkeypatch, fail_at: int, until: int | None = None):
    """The atomic writer, failing with ENOSPC on calls ``fail_at`` to ``until`` (all later ones
    if None); returns the list of paths it was asked to write."""
    import errno

    from rough_terrain_gym.agents import artifacts

    real = artifacts.atomic_write_bytes
    calls = []

    def write(path, data):
        calls.append(Path(path).name)
        n = len(calls)
        if n >= fail_at and (until is None or n <= until):
            raise OSError(errno.ENOSPC, "No space left on device", str(path))
        return real(path, data)

    monkeypatch.setattr(artifacts, "atomic_write_bytes", write)
    return calls


def test_a_full_disk_at_any_save_fails_the_run_in_one_line(tmp_path, monkeypatch, capsys):
    """ENOSPC at each write of a run in turn (config, run.json, checkpoint, best, evaluations,
    the last model, run.json again): one line, exit 2, and run.json says failed with the
    reason wherever it can still be written."""
    config = _tiny_config(tmp_path, {"n_timesteps": 64}, checkpoint_freq=32, eval_freq=32)
    with monkeypatch.context() as m:
        writes = _failing_writes(m, fail_at=10**9)
        assert main(["train", "SRRReconfig-v0", "--config", str(config), "--out", str(tmp_path / "ok")]) == 0
    capsys.readouterr()
    names = list(writes)
    assert {"config.yml", "run.json", "step_000000032.zip", "best.zip", "evaluations.npz", "model.json"} <= set(names)
    for n, name in enumerate(names, start=1):
        out = tmp_path / f"runs{n}"
        with monkeypatch.context() as m:
            _failing_writes(m, fail_at=n, until=n)
            code = main(["train", "SRRReconfig-v0", "--config", str(config), "--out", str(out)])
        err = capsys.readouterr().err
        assert code == 2, (n, name, err)
        _one_line_error(err, "No space left on device")
        runs = list(out.iterdir()) if out.exists() else []
        if n == 1:  # config.yml: refused as an unusable out, and the empty folder removed
            assert runs == []
            continue
        (run,) = runs
        if n == 2:  # the first run.json
            assert not (run / "run.json").exists() and "could not be updated" in err
            continue
        record = json.loads((run / "run.json").read_text())
        if n == len(names):  # the last run.json
            assert record["status"] == "running" and "could not be updated" in err
        else:
            assert record["status"] == "failed" and "No space left on device" in record["error"], (n, name)
            assert record["sessions"][-1]["status"] == "failed" and "run.json says failed" in err


@pytest.mark.parametrize("fail_from", [3, 6, 9])
def test_a_disk_that_stays_full_still_ends_in_one_line(tmp_path, monkeypatch, capsys, fail_from):
    from rough_terrain_gym.agents.training import TrainingStopped

    config = _tiny_config(tmp_path, {"n_timesteps": 64}, checkpoint_freq=32, eval_freq=32)
    with monkeypatch.context() as m:
        _failing_writes(m, fail_at=fail_from)
        assert main(["train", "SRRReconfig-v0", "--config", str(config), "--out", str(tmp_path / "cli")]) == 2
    _one_line_error(capsys.readouterr().err, "No space left on device")
    _failing_writes(monkeypatch, fail_at=fail_from)
    with pytest.raises(TrainingStopped) as info:
        train("SRRReconfig-v0", config_path=config, out=tmp_path / "api", progress=False)
    assert info.value.errno == 28 and isinstance(info.value, OSError)
    (run,) = (tmp_path / "api").iterdir()
    assert json.loads((run / "run.json").read_text())["status"] == "running"  # nothing could be written


# ---------------------------------------------------------------------- evaluations
def test_evaluations_are_never_written_in_place(tmp_path, monkeypatch):
    """stable-baselines3 np.savez-es straight onto eval/evaluations.npz; here every savez goes to
    memory and the file only ever appears whole, through the atomic writer."""
    from rough_terrain_gym.agents import artifacts

    targets, written = [], []
    real_savez, real_write = np.savez, artifacts.atomic_write_bytes
    monkeypatch.setattr(np, "savez", lambda file, *a, **k: targets.append(file) or real_savez(file, *a, **k))
    monkeypatch.setattr(artifacts, "atomic_write_bytes", lambda p, d: written.append(Path(p).name) or real_write(p, d))
    train("SRRReconfig-v0", config_path=_tiny_config(tmp_path), out=tmp_path / "runs", progress=False)
    assert targets and not any(isinstance(t, (str, Path)) for t in targets)
    assert written.count("evaluations.npz") == 2


def _valid_npz(**arrays) -> bytes:
    import io

    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    return buffer.getvalue()


TORN_EVALUATIONS = {
    "empty": lambda whole: b"",
    "first 100 bytes": lambda whole: whole[:100],
    "half": lambda whole: whole[: len(whole) // 2],
    "all but the last byte": lambda whole: whole[:-1],
    "garbage": lambda whole: b"PK\x03\x04" + bytes(range(256)) * 4,
    "no results": lambda whole: _valid_npz(timesteps=np.array([64]), ep_lengths=np.array([[100]])),
    "ragged": lambda whole: _valid_npz(
        timesteps=np.array([64, 128]), results=np.zeros((1, 1)), ep_lengths=np.zeros((2, 1), int)
    ),
    "not finite": lambda whole: _valid_npz(
        timesteps=np.array([64]), results=np.array([[np.nan]]), ep_lengths=np.array([[100]])
    ),
}


@pytest.mark.parametrize("damage", sorted(TORN_EVALUATIONS))
def test_a_torn_evaluations_file_is_set_aside_and_the_run_resumes(tmp_path, capsys, damage):
    first = train("SRRReconfig-v0", config_path=_tiny_config(tmp_path), out=tmp_path / "runs", progress=False)
    path = first.run_dir / "eval" / "evaluations.npz"
    torn = TORN_EVALUATIONS[damage](path.read_bytes())
    path.write_bytes(torn)
    capsys.readouterr()
    assert main(["train", "SRRReconfig-v0", "--resume", str(first.run_dir), "--timesteps", "192", "--json"]) == 0
    err = capsys.readouterr().err
    assert "Traceback" not in err
    warnings = [line for line in err.splitlines() if line.startswith("rtg: warning:")]
    assert len(warnings) == 1 and "evaluations.npz is unreadable" in warnings[0], err
    assert list(np.load(path)["timesteps"]) == [192]  # afresh, from this session on
    assert (path.parent / "evaluations.npz.unreadable").read_bytes() == torn


def test_the_best_models_bar_survives_a_torn_history(tmp_path):
    """After a torn history (or a kill between the best model's save and the evaluations'),
    the best model's own recorded mean keeps a worse evaluation from replacing it."""
    import types

    from rough_terrain_gym.agents.training import _continue_evaluations

    eval_dir = tmp_path / "eval"
    eval_dir.mkdir()
    best = tmp_path / "best.json"
    for best_reward, history, torn, expected in [
        (5.0, [[1.0, 2.0]], False, 5.0),
        (5.0, [[7.0, 9.0]], False, 8.0),
        (5.0, None, True, 5.0),
        (None, [[3.0]], False, 3.0),
        (None, None, True, -np.inf),
    ]:
        best.write_text(json.dumps({} if best_reward is None else {"eval_mean_reward": best_reward}))
        path = eval_dir / "evaluations.npz"
        if torn:
            path.write_bytes(b"PK\x03\x04torn")
        else:
            n = len(history)
            path.write_bytes(
                _valid_npz(timesteps=np.arange(n) + 1, results=np.array(history), ep_lengths=np.ones((n, 1), int))
            )
        callback = types.SimpleNamespace(
            best_mean_reward=-np.inf, evaluations_timesteps=[], evaluations_results=[], evaluations_length=[]
        )
        _continue_evaluations(callback, path, best)
        assert callback.best_mean_reward == expected
        assert len(callback.evaluations_timesteps) == (0 if torn else len(history))


SLOW_ZIP_WRITES = """
import sys, time, zipfile
write = zipfile._ZipWriteFile.write
def slow(self, data):
    time.sleep(0.03)  # every zip write slowed: a kill lands inside a save, not between saves
    return write(self, data)
zipfile._ZipWriteFile.write = slow
from rough_terrain_gym.agents.cli import main
sys.exit(main(sys.argv[1:]))
"""


@pytest.mark.slow
@pytest.mark.parametrize("delay", [0.0, 0.15])
def test_a_run_killed_while_it_evaluates_resumes(tmp_path, capsys, delay):
    """SIGKILL while evaluations.npz is being saved (zip writes slowed so that the kill lands
    inside the save): the file on disk is whole or absent, and the run resumes."""

    config = _tiny_config(tmp_path, {"n_timesteps": 10**6}, eval_freq=32, eval_episodes=2, checkpoint_freq=10**6)
    out = tmp_path / "runs"
    argv = [sys.executable, "-c", SLOW_ZIP_WRITES, "train", "SRRReconfig-v0", "--config", str(config)]
    _kill_once_there([*argv, "--out", str(out)], out, "*/eval/evaluations.npz", delay, poll=0.005)
    (run,) = out.iterdir()
    with np.load(run / "eval" / "evaluations.npz") as whole:  # stable-baselines3's own write tears here
        assert len(whole["timesteps"]) == len(whole["results"]) == len(whole["ep_lengths"]) >= 1
    steps = json.loads((run / "run.json").read_text())["num_timesteps"]
    assert main(["train", "SRRReconfig-v0", "--resume", str(run), "--timesteps", str(steps + 64), "--json"]) == 0
    err = capsys.readouterr().err
    assert "Traceback" not in err and "unreadable" not in err
    assert json.loads((run / "run.json").read_text())["status"] == "finished"


# ---------------------------------------------------------------------- sessions, locks and names
def test_each_session_keeps_its_own_monitor_files(tmp_path):
    first = train("SRRReconfig-v0", config_path=_tiny_config(tmp_path), out=tmp_path / "runs", progress=False)
    session1 = first.run_dir / "monitor" / "session-1" / "0.monitor.csv"
    before = session1.read_bytes()
    assert before.count(b"\n") > 2  # header lines and episodes
    train("SRRReconfig-v0", timesteps=192, resume=first.run_dir, progress=False)
    train("SRRReconfig-v0", timesteps=256, resume=first.run_dir, progress=False)
    assert session1.read_bytes() == before
    for n in (2, 3):
        assert (first.run_dir / "monitor" / f"session-{n}" / "0.monitor.csv").stat().st_size > 0
    assert sorted(p.name for p in (first.run_dir / "monitor").iterdir()) == ["session-1", "session-2", "session-3"]


def _lock_is_held(run_dir: Path) -> bool:
    import fcntl
    import os

    fd = os.open(run_dir / "run.lock", os.O_RDWR)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    finally:
        os.close(fd)
    return False


def test_a_run_folder_is_locked_while_it_trains(tmp_path, capsys):
    import fcntl
    import os

    seen = []

    def look(model):
        seen.append(_lock_is_held(Path(model.logger.dir)))

    first = train(
        "SRRReconfig-v0", config_path=_tiny_config(tmp_path), out=tmp_path / "runs", progress=False, learn_hook=look
    )
    train("SRRReconfig-v0", timesteps=192, resume=first.run_dir, progress=False, learn_hook=look)
    assert seen == [True, True] and not _lock_is_held(first.run_dir)
    record = (first.run_dir / "run.json").read_text()
    fd = os.open(first.run_dir / "run.lock", os.O_RDWR)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)  # another rtg train, as the kernel sees it
        checkpoint = first.run_dir / "checkpoints" / "step_000000128.zip"
        for target in (first.run_dir, first.run_dir / "model.zip", checkpoint):
            assert main(["train", "SRRReconfig-v0", "--resume", str(target), "--timesteps", "256"]) == 2
            _one_line_error(capsys.readouterr().err, f"it holds the lock {first.run_dir / 'run.lock'}")
    finally:
        os.close(fd)
    assert (first.run_dir / "run.json").read_text() == record


def test_runs_started_in_the_same_second_get_their_own_folders(tmp_path, monkeypatch):
    import threading

    from rough_terrain_gym.agents import training

    monkeypatch.setattr(training, "run_name", lambda env_id, exp, seed, when=None: "SAME")
    names = [
        train("SRRReconfig-v0", config_path=_tiny_config(tmp_path), out=tmp_path / "runs", progress=False).run_dir.name
        for _ in range(3)
    ]
    assert names == ["SAME", "SAME-2", "SAME-3"]
    made = []
    threads = [
        threading.Thread(target=lambda: made.append(training._create_run_dir(tmp_path / "race", "E", "x", 0)))
        for _ in range(16)
    ]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert len(set(made)) == 16 and all(p.is_dir() for p in made)


# ---------------------------------------------------------------------- schedules and the progress bar
def _checkpoint_steps(run_dir: Path) -> list[int]:
    return sorted({int(p.name.split(".")[0][len("step_") :]) for p in (run_dir / "checkpoints").iterdir()})


def test_a_run_resumed_mid_interval_evaluates_and_checkpoints_on_the_runs_own_multiples(tmp_path):
    """Every 64 steps over both envs, from the run's start: a run stopped at 96 and resumed
    evaluates at 128, 192 and 256 (stable-baselines3's own count of its calls would say 160 and
    224), and checkpoints there too."""
    entry = {"n_envs": 2, "n_steps": 16, "batch_size": 32}
    config = _tiny_config(tmp_path, entry, eval_freq=64, checkpoint_freq=64)
    first = train("SRRReconfig-v0", timesteps=96, config_path=config, out=tmp_path / "runs", progress=False)
    assert first.num_timesteps == 96
    assert list(np.load(first.run_dir / "eval" / "evaluations.npz")["timesteps"]) == [64]
    assert train("SRRReconfig-v0", timesteps=256, resume=first.run_dir, progress=False).num_timesteps == 256
    assert list(np.load(first.run_dir / "eval" / "evaluations.npz")["timesteps"]) == [64, 128, 192, 256]
    assert _checkpoint_steps(first.run_dir) == [64, 128, 192, 256]


def test_an_evaluation_a_stop_cut_short_is_made_before_the_resumed_runs_first_step(tmp_path):
    """The model was saved at 128 but its evaluation there never reached evaluations.npz (Ctrl-C
    or a kill inside it): the resumed session evaluates at 128 first, then goes on at 192."""
    first = train("SRRReconfig-v0", config_path=_tiny_config(tmp_path), out=tmp_path / "runs", progress=False)
    path = first.run_dir / "eval" / "evaluations.npz"
    with np.load(path) as data:
        assert list(data["timesteps"]) == [64, 128]
        path.write_bytes(_valid_npz(**{key: data[key][:1] for key in data.files}))  # as before the one at 128
    train("SRRReconfig-v0", timesteps=192, resume=first.run_dir, progress=False)
    assert list(np.load(path)["timesteps"]) == [64, 128, 192]


def _record_postfixes(monkeypatch) -> list[str]:
    import tqdm

    shown: list[str] = []

    class Recording(tqdm.tqdm):
        def set_postfix_str(self, s="", refresh=True):
            shown.append(s)
            super().set_postfix_str(s, refresh=refresh)

    monkeypatch.setattr(tqdm, "tqdm", Recording)
    return shown


def _monitor_returns(run_dir: Path, session: int) -> list[float]:
    import csv

    with open(run_dir / "monitor" / f"session-{session}" / "0.monitor.csv") as file:
        next(file)  # Monitor's JSON header line
        return [float(row["r"]) for row in csv.DictReader(file)]


def test_the_progress_bar_shows_the_latest_evaluation_and_training_return(tmp_path, monkeypatch, capsys):
    """The bar's postfix: the latest held-out evaluation's mean return and its step, and the
    mean return of the training episodes so far, each as it comes; a resumed run's bar starts
    from the history's last evaluation."""
    import itertools

    shown = _record_postfixes(monkeypatch)
    config = _tiny_config(tmp_path, {"n_timesteps": 256})
    run = train("SRRReconfig-v0", config_path=config, out=tmp_path / "runs").run_dir
    with np.load(run / "eval" / "evaluations.npz") as data:
        steps, means = list(data["timesteps"]), [float(np.mean(r)) for r in data["results"]]
    assert steps == [64, 128, 192, 256]
    returns = _monitor_returns(run, 1)
    assert len(returns) >= 2  # SRR episodes are 100 steps at most
    assert shown[0] == ""  # nothing known yet
    assert f"eval {means[0]:.1f} @ 64" in shown
    trained = [key for key, _ in itertools.groupby(s.split("train ")[1] for s in shown if "train " in s)]
    expected = [key for key, _ in itertools.groupby(f"{np.mean(returns[: k + 1]):.1f}" for k in range(len(returns)))]
    assert trained == expected  # each episode's end, as it came
    assert shown[-1] == f"eval {means[-1]:.1f} @ 256, train {np.mean(returns):.1f}"
    err = capsys.readouterr().err
    assert f"eval {means[-1]:.1f} @ 256" in err and "timesteps" in err  # drawn on stderr
    shown.clear()
    train("SRRReconfig-v0", timesteps=320, resume=run)
    assert shown[0] == f"eval {means[-1]:.1f} @ 256"
    assert shown[-1].startswith(
        f"eval {float(np.mean(np.load(run / 'eval' / 'evaluations.npz')['results'][-1])):.1f} @ 320"
    )


def test_the_bars_step_counts_are_short():
    from rough_terrain_gym.agents.training import short_steps

    cases = {64: "64", 999: "999", 1000: "1k", 50_000: "50k", 999_499: "999k", 999_500: "1M", 1_050_000: "1.05M"}
    assert {n: short_steps(n) for n in cases} == cases


@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_under_a_critic_warmup_the_updates_move_the_critic_alone_until_its_steps(algo):
    import dataclasses

    import torch

    from rough_terrain_gym.agents import training
    from rough_terrain_gym.agents.algorithms import acting_parameters

    config = training.load_config("HighSpeedTraverse-v0", algo=algo)
    if algo == "ppo":
        small = {"n_steps": 32, "batch_size": 32, "n_epochs": 2}
    else:
        small = {"learning_starts": 0, "batch_size": 16}
    config = dataclasses.replace(config, entry={**config.entry, **small, "learning_rate": 1e-3})
    venv = training._wrap_normalize(training.make_vec_env("HighSpeedTraverse-v0", 1, 0, {}), config, training=True)
    model = training.build_model(config, venv, 0)
    critic = model.policy.mlp_extractor.value_net if algo == "ppo" else model.policy.critic

    def snapshot(parameters):
        return [p.detach().clone() for p in parameters]

    acting, critic_before = snapshot(acting_parameters(algo, model.policy)), snapshot(critic.parameters())
    warmup = training.critic_warmup(64, algo)
    model.learn(64, callback=warmup)
    assert all(torch.equal(a, b) for a, b in zip(acting, acting_parameters(algo, model.policy)))
    assert not all(torch.equal(a, b) for a, b in zip(critic_before, critic.parameters()))
    model.learn(64, callback=warmup, reset_num_timesteps=False)
    assert not all(torch.equal(a, b) for a, b in zip(acting, acting_parameters(algo, model.policy)))


def test_frozen_observation_normalization_holds_the_statistics_through_training():
    import dataclasses

    from rough_terrain_gym.agents import training

    config = training.load_config("HighSpeedTraverse-v0")
    config = dataclasses.replace(config, entry={**config.entry, "n_steps": 32, "batch_size": 32, "n_epochs": 1})
    held = {}
    for frozen in (False, True):
        venv = training._wrap_normalize(training.make_vec_env("HighSpeedTraverse-v0", 1, 0, {}), config, training=True)
        model = training.build_model(config, venv, 0)
        venv.obs_rms.mean[:], venv.obs_rms.var[:], venv.obs_rms.count = 3.0, 4.0, 1000.0
        model.learn(64, callback=training.frozen_observation_normalization(venv) if frozen else None)
        held[frozen] = (venv.obs_rms.mean.copy(), venv.obs_rms.var.copy(), venv.obs_rms.count)
    assert not np.allclose(held[False][0], 3.0) and held[False][2] > 1000.0
    np.testing.assert_array_equal(held[True][0], np.full_like(held[True][0], 3.0))
    np.testing.assert_array_equal(held[True][1], np.full_like(held[True][1], 4.0))
    assert held[True][2] == 1000.0
