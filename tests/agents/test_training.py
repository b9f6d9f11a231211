"""``rtg train``: the config, the run folder, save/load/resume round trips, Ctrl-C, and refused
model files."""

import base64
import inspect
import json
import pickle
import re
import zipfile
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml

import envs
from agents.artifacts import ModelFileError, bundle_paths, sha256_of
from agents.cli import main
from agents.training import (
    EVAL_SEED_OFFSET,
    LinearSchedule,
    apply_normalization,
    default_config_path,
    load_agent,
    load_config,
    train,
)

ZOO_OWN_KEYS = {"n_envs", "n_timesteps", "normalize", "policy", "policy_kwargs", "env_wrapper", "frame_stack"}


@pytest.fixture(scope="module")
def srr_run(tmp_path_factory):
    """One short SRR run through the command line: 2,048 steps on two envs."""
    out = tmp_path_factory.mktemp("runs")
    code = main(["train", "SRRReconfig-v0", "--timesteps", "2048", "--n-envs", "2", "--out", str(out), "--json"])
    assert code == 0
    (run_dir,) = out.iterdir()
    return run_dir


# ---------------------------------------------------------------------- config
def test_shipped_config_has_every_id_and_valid_entries():
    for env_id in envs.ENV_IDS:
        config = load_config(env_id)
        assert config.n_envs >= 1 and config.n_timesteps >= 1
        kwargs = config.ppo_kwargs()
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
        ("[1, 2]", "must map env ids"),
        ("SRRReconfig-v0: {n_envs: [", "not valid YAML"),
    ],
)
def test_bad_config_raises_naming_the_problem(tmp_path, text, message):
    path = tmp_path / "ppo.yml"
    path.write_text(text)
    with pytest.raises(ValueError, match=re.escape(message)):
        load_config("SRRReconfig-v0", path)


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

    from agents.artifacts import load_normalization_arrays

    env = gym.make("SRRReconfig-v0", terrain_split="test")
    agent = load_agent(srr_run, env)
    reference = PPO.load(srr_run / "model.zip", device="cpu")  # our own fresh file: trusted here
    vec = VecNormalize(DummyVecEnv([lambda: gym.make("SRRReconfig-v0")]), training=False)
    apply_normalization(vec, load_normalization_arrays(srr_run / "model.vecnormalize.npz"))
    obs, _ = env.reset(seed=3)
    for _ in range(30):
        ours, _ = agent.predict(obs, deterministic=True)
        theirs, _ = reference.predict(vec.normalize_obs(obs[None]), deterministic=True)
        np.testing.assert_allclose(ours, theirs[0], atol=1e-4)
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
        "SRRReconfig-v0", timesteps=8192, n_envs=2, out=tmp_path, progress=False, learn_hook=interrupt_after_some_steps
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


@pytest.mark.parametrize("delay", [0.0, 0.13, 0.31])
def test_a_run_killed_at_any_moment_leaves_loadable_checkpoints(tmp_path, delay):
    """SIGKILL (no chance to clean up) while checkpoints are being written every few steps:
    every bundle the folder shows as complete loads, and the run resumes from the folder."""
    import os
    import signal
    import subprocess
    import sys
    import time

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
    argv = [sys.executable, "-m", "agents.cli", "train", "SRRReconfig-v0", "--config", str(config), "--out", str(out)]
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        while not list(out.glob("*/checkpoints/*.json")) and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(delay)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait()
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


@pytest.mark.parametrize("signame", ["SIGINT", "SIGTERM"])
def test_ctrl_c_or_sigterm_to_the_command_saves_and_says_how_to_resume(tmp_path, signame):
    import os
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "runs"
    argv = [sys.executable, "-m", "agents.cli", "train", "SRRReconfig-v0", "--n-envs", "2", "--out", str(out)]
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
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


def _tiny_config(tmp_path, **rtg):
    config = tmp_path / "ppo.yml"
    settings = {"checkpoint_freq": 64, "eval_freq": 64, "eval_episodes": 1, **rtg}
    config.write_text(
        yaml.safe_dump(
            {
                "SRRReconfig-v0": {"n_envs": 1, "n_steps": 32, "batch_size": 32, "n_epochs": 1, "n_timesteps": 128},
                "rtg": {"SRRReconfig-v0": settings},
            }
        )
    )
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

    from agents.training import _resume_target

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
    from agents.artifacts import complete_bundles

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
