"""``rtg export``: a shipped model or an ``rtg train`` bundle in rl-baselines3-zoo's layout, read
by plain stable-baselines3 (``PPO.load``, ``VecNormalize.load``) and by ``rl_zoo3.enjoy``; bad
input refused in one line with nothing written."""

import errno
import importlib.util
import json
import os
import shutil
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
import yaml

from rough_terrain_gym import envs
from rough_terrain_gym.agents import export as export_module
from rough_terrain_gym.agents import training as training_module
from rough_terrain_gym.agents.artifacts import bundle_paths, load_normalization_arrays, sha256_of
from rough_terrain_gym.agents.cli import main
from rough_terrain_gym.agents.export import export_model, zoo_enjoy_args
from rough_terrain_gym.agents.shipped import SHIPPED, ShippedModel, load_shipped
from rough_terrain_gym.agents.training import load_agent, train


def _files(env_id, out, exp_id=1):
    folder = out / "ppo" / f"{env_id}_{exp_id}"
    return {
        "zip": folder / f"{env_id}.zip",
        "pkl": folder / env_id / "vecnormalize.pkl",
        "config": folder / env_id / "config.yml",
        "args": folder / env_id / "args.yml",
    }


CUSTOM_OBJECTS = {"learning_rate": 0.0, "lr_schedule": lambda _: 0.0}
"""What the README tells ``PPO.load`` (as the zoo's enjoy does): the schedules pickled in the
shipped zips name the module ``agents.training``, importable only from a clone's top level."""


@pytest.fixture(autouse=True)
def outside_a_clone(monkeypatch):
    """Run as a user would, outside a clone: ``python -m pytest`` puts the clone's top level on
    sys.path, where ``agents`` imports as a module of its own."""
    monkeypatch.setitem(sys.modules, "agents", None)  # import agents... raises ImportError


def _sb3(env_id, files, env_kwargs):
    """The documented plain stable-baselines3 use of an export."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    model = PPO.load(files["zip"], custom_objects=CUSTOM_OBJECTS, device="cpu")
    venv = VecNormalize.load(files["pkl"], DummyVecEnv([lambda: gym.make(envs.public_id(env_id), **env_kwargs)]))
    venv.training, venv.norm_reward = False, False
    return model, venv


def _observations(env_id, env_kwargs, agent, count=6):
    """A few observations of the env: resets of several seeds and steps along the agent's way."""
    env = gym.make(envs.public_id(env_id), **env_kwargs)
    seen = []
    for seed in range(2):
        obs, _ = env.reset(seed=seed)
        seen.append(obs)
        for _ in range(count // 2 - 1):
            obs, *_ = env.step(agent.predict(obs)[0])
            seen.append(obs)
    env.close()
    return seen


@pytest.fixture(scope="module")
def shipped_exports(tmp_path_factory):
    """Both shipped models exported into one folder through the command line."""
    out = tmp_path_factory.mktemp("zoo")
    for env_id in envs.ENV_IDS:
        assert main(["export", "ppo", str(out), "--env", env_id, "--json"]) == 0
    return out


@pytest.mark.parametrize("env_id", envs.ENV_IDS)
def test_plain_sb3_acts_as_the_shipped_agent(shipped_exports, env_id):
    if np.lib.NumpyVersion(np.__version__) < "2.0.0":
        # stable-baselines3's PPO.load unpickles the zip's data, which the shipped models pickled
        # under numpy 2 (numpy._core); rtg's own weights-only loading is not affected.
        pytest.skip("PPO.load of the shipped zips needs numpy >= 2")
    entry = SHIPPED[env_id]
    agent = load_shipped(env_id)
    files = _files(env_id, shipped_exports)
    assert sha256_of(files["zip"]) == entry.model_sha256  # the shipped file, byte for byte
    env_kwargs = agent.sidecar["env_kwargs"]
    model, venv = _sb3(env_id, files, env_kwargs)
    # the statistics are the bundle's, exactly
    arrays = load_normalization_arrays(bundle_paths(entry.model_path.with_suffix(""))[1])
    assert np.array_equal(venv.obs_rms.mean, arrays["obs_mean"]) and np.array_equal(venv.obs_rms.var, arrays["obs_var"])
    assert venv.obs_rms.count == float(arrays["obs_count"]) and venv.clip_obs == float(arrays["clip_obs"])
    assert venv.epsilon == float(arrays["epsilon"]) and venv.gamma == float(arrays["gamma"])
    # The plain route steps the env inside the config's env_wrapper, imported by its name as the
    # zoo imports it (the SRR policy moves the joints); rtg's agent acts on the env itself.
    plain, through = gym.make(envs.public_id(env_id), **env_kwargs), gym.make(envs.public_id(env_id), **env_kwargs)
    wrapper = agent.sidecar["hyperparams"].get("env_wrapper")
    if wrapper is not None:
        module, _, name = wrapper.rpartition(".")
        through = getattr(importlib.import_module(module), name)(through)
    assert (wrapper is not None) == (env_id == "SRRReconfig-v0")
    for seed in range(2):
        ours_obs, _ = plain.reset(seed=seed)
        theirs_obs, _ = through.reset(seed=seed)
        for _ in range(3):
            theirs, _ = model.predict(venv.normalize_obs(theirs_obs[None]), deterministic=True)
            ours, _ = agent.predict(ours_obs)
            ours_obs, *_ = plain.step(ours)
            theirs_obs, *_ = through.step(theirs[0])
            np.testing.assert_allclose(theirs_obs, ours_obs, atol=1e-5, rtol=0)
    venv.close()


def test_the_export_is_the_zoo_layout_with_rtgs_settings(shipped_exports):
    for env_id in envs.ENV_IDS:
        sidecar = load_shipped(env_id).sidecar
        files = _files(env_id, shipped_exports)
        assert sorted(p for p in files["zip"].parent.rglob("*") if p.is_file()) == sorted(files.values())
        config = yaml.safe_load(files["config"].read_text())  # plain YAML, though the zoo reads it unsafely
        assert config == sidecar["hyperparams"] and config["normalize"] is True
        args = yaml.safe_load(files["args"].read_text())
        assert args["env"] == env_id and args["env_kwargs"] == sidecar["env_kwargs"]
        assert args["eval_env_kwargs"] == {**sidecar["env_kwargs"], **sidecar["rtg"].get("eval_env_kwargs", {})}
        assert args["gym_packages"] == ["rough_terrain_gym"]
    traverse = yaml.safe_load(_files("HighSpeedTraverse-v0", shipped_exports)["args"].read_text())
    assert traverse["env_kwargs"]["terrain"] == "rough"  # not the single hill


@pytest.mark.slow
@pytest.mark.parametrize("env_id", envs.ENV_IDS)
def test_the_zoo_enjoys_an_exported_shipped_model(shipped_exports, env_id, tmp_path):
    pytest.importorskip("rl_zoo3")
    assert zoo_enjoy_args(env_id, shipped_exports) == [
        "--algo", "ppo", "--env", env_id, "--gym-packages", "rough_terrain_gym", "-f", str(shipped_exports),
        "--exp-id", "1", "--deterministic", "--no-render",
    ]  # fmt: skip
    command = [sys.executable, "-m", "rl_zoo3.enjoy", *zoo_enjoy_args(env_id, shipped_exports), "-n", "50"]
    done = subprocess.run(command, cwd=tmp_path, capture_output=True, text=True, timeout=300)  # not in a clone
    assert done.returncode == 0, done.stderr[-3000:]
    assert "Loading running average" in done.stdout  # it found and used vecnormalize.pkl


def test_json_is_one_object_naming_the_files_written(capsys, tmp_path):
    out = tmp_path / "zoo"
    assert main(["export", "ppo", str(out), "--env", "rough_terrain_gym:SRRReconfig-v0", "--json"]) == 0
    stdout = capsys.readouterr().out
    payload = json.loads(stdout)  # one object, nothing else
    assert stdout.count("\n") == 1
    assert payload["files"] == [str(p) for p in _files("SRRReconfig-v0", out).values()]
    assert all(os.path.isfile(p) for p in payload["files"])
    assert payload["exp_id"] == 1 and payload["env_id"] == "SRRReconfig-v0" and payload["model"] == "ppo"
    # a second export of the id takes the zoo's next experiment id
    assert main(["export", "ppo", str(out), "--env", "SRRReconfig-v0"]) == 0
    text = capsys.readouterr().out
    assert str(_files("SRRReconfig-v0", out, 2)["zip"]) in text and "--exp-id 2" in text and "pickle" in text
    assert sorted(p.name for p in (out / "ppo").iterdir()) == ["SRRReconfig-v0_1", "SRRReconfig-v0_2"]


TINY_CONFIG = """
SRRReconfig-v0:
  policy: MlpPolicy
  n_envs: 1
  n_timesteps: 64
  normalize: {normalize}
  n_steps: 32
  batch_size: 32
  n_epochs: 1
  policy_kwargs: {{net_arch: [8]}}
rtg:
  SRRReconfig-v0:
    env_kwargs: {{reconfigure: arm}}
"""


@pytest.mark.parametrize("normalize", [True, False])
def test_an_rtg_train_bundle_exports_and_acts_the_same(tmp_path, normalize):
    from stable_baselines3 import PPO

    config = tmp_path / "ppo.yml"
    config.write_text(TINY_CONFIG.format(normalize=str(normalize).lower()))
    run = train("SRRReconfig-v0", config_path=config, out=tmp_path / "runs", progress=False).run_dir
    out = tmp_path / "zoo"
    result = export_model(f"ppo:{run}", out)  # a run folder: its model bundle
    files = _files("SRRReconfig-v0", out)
    assert result.files == [p for key, p in files.items() if normalize or key != "pkl"]
    agent = load_agent(run)
    assert yaml.safe_load(files["args"].read_text())["env_kwargs"] == {"reconfigure": "arm"}
    assert yaml.safe_load(files["config"].read_text())["normalize"] is normalize
    if normalize:
        model, venv = _sb3("SRRReconfig-v0", files, {"reconfigure": "arm"})
        prepare = venv.normalize_obs
    else:
        model, prepare = PPO.load(files["zip"], custom_objects=CUSTOM_OBJECTS, device="cpu"), (lambda obs: obs)
    for obs in _observations("SRRReconfig-v0", {"reconfigure": "arm"}, agent, count=4):
        theirs, _ = model.predict(prepare(obs[None]), deterministic=True)
        np.testing.assert_allclose(theirs[0], agent.predict(obs)[0], atol=1e-5, rtol=0)
    # the sidecar or the zip name the same bundle
    assert export_model(str(run / "model.json"), out, "SRRReconfig-v0").exp_id == 2


@pytest.mark.parametrize("algo", ["sac", "td3"])
def test_an_off_policy_bundle_exports_under_its_algorithm_and_acts_the_same(tmp_path, algo):
    import stable_baselines3

    data = yaml.safe_load(training_module.default_config_path(algo).read_text())
    entry = {**data["HighSpeedTraverse-v0"], "learning_starts": 50, "batch_size": 16, "buffer_size": 1000}
    entry.update(n_timesteps=100, policy_kwargs={"net_arch": [8]})
    data["HighSpeedTraverse-v0"] = entry
    data["rtg"]["HighSpeedTraverse-v0"] = {"env_kwargs": {"terrain": "flat"}, "eval_freq": 10**6}
    config = tmp_path / f"{algo}.yml"
    config.write_text(yaml.safe_dump(data))
    run = train("HighSpeedTraverse-v0", config_path=config, out=tmp_path / "runs", progress=False, algo=algo).run_dir
    out = tmp_path / "zoo"
    result = export_model(f"{algo}:{run}", out)
    assert result.algo == algo and result.folder == out / algo / "HighSpeedTraverse-v0_1"
    assert f"--algo {algo}" in result.as_json()["enjoy"]
    args = yaml.safe_load((result.folder / "HighSpeedTraverse-v0" / "args.yml").read_text())
    assert args["algo"] == algo and args["env_kwargs"] == {"terrain": "flat"}
    model = getattr(stable_baselines3, algo.upper()).load(result.files[0], custom_objects=CUSTOM_OBJECTS, device="cpu")
    agent = load_agent(run)
    prepare = lambda obs: obs  # noqa: E731
    if agent.normalization is not None:
        from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

        env = DummyVecEnv([lambda: gym.make("rough_terrain_gym:HighSpeedTraverse-v0", terrain="flat")])
        venv = VecNormalize.load(result.files[1], env)
        venv.training, venv.norm_reward = False, False
        prepare = venv.normalize_obs
    for obs in _observations("HighSpeedTraverse-v0", {"terrain": "flat"}, agent, count=4):
        theirs, _ = model.predict(prepare(obs[None]), deterministic=True)
        np.testing.assert_allclose(theirs[0], agent.predict(obs)[0], atol=1e-5, rtol=0)
    if importlib.util.find_spec("rl_zoo3") is not None:  # the zoo's enjoy runs it, as it runs the shipped PPO
        enjoy = [sys.executable, "-m", "rl_zoo3.enjoy", *zoo_enjoy_args("HighSpeedTraverse-v0", out, 1, algo)]
        done = subprocess.run([*enjoy, "-n", "20"], cwd=tmp_path, capture_output=True, text=True, timeout=300)
        assert done.returncode == 0, done.stderr[-3000:]
    # A prefix names the algorithm the bundle must be of.
    other = "td3" if algo == "sac" else "sac"
    with pytest.raises(ValueError, match=f"{algo}"):
        export_model(f"{other}:{run}", out)


# ---------------------------------------------------------------------- refused
def _one_error_line(capsys, message):
    captured = capsys.readouterr()
    assert captured.out == "" and "Traceback" not in captured.err
    assert captured.err.count("\n") == 1 and captured.err.startswith("rtg: error: "), captured.err
    assert message in captured.err, captured.err


def _tampered_copy(env_id, folder, vouch=False):
    """A copy of a shipped bundle with one byte of its model changed; with ``vouch``, its
    sidecar rewritten to list the changed file's checksum."""
    folder.mkdir()
    stem = SHIPPED[env_id].model_path.with_suffix("")
    for path in bundle_paths(stem):
        shutil.copy(path, folder / path.name)
    model = folder / f"{stem.name}.zip"
    data = bytearray(model.read_bytes())
    data[-100] ^= 0x01
    model.write_bytes(bytes(data))
    if vouch:
        sidecar_path = folder / f"{stem.name}.json"
        sidecar = json.loads(sidecar_path.read_text())
        sidecar["model_sha256"] = sha256_of(model)
        sidecar_path.write_text(json.dumps(sidecar))
    return model


def test_refused_input_is_one_line_exit_2_and_writes_nothing(capsys, tmp_path):
    out = tmp_path / "zoo"
    cases = [
        (["export", "ppo", str(out), "--env", "Nope-v0"], "unknown environment id 'Nope-v0'"),
        (["export", "ppo", str(out)], "MODEL ppo is the shipped model of --env"),
        (["export", str(tmp_path / "missing.zip"), str(out)], "does not exist"),
        (["export", "ppo:", str(out)], "ppo: needs a path"),
        (["export", "ppo", "", "--env", "SRRReconfig-v0"], "OUT must not be empty"),
        (["export", str(SHIPPED["SRRReconfig-v0"].model_path), str(out), "--env", "HighSpeedTraverse-v0"],
         "was trained on SRRReconfig-v0, not HighSpeedTraverse-v0"),
        (["export", str(_tampered_copy("SRRReconfig-v0", tmp_path / "tampered")), str(out), "--json"],
         "does not match its checksum"),
    ]  # fmt: skip
    for argv, message in cases:
        assert main(argv) == 2, argv
        _one_error_line(capsys, message)
        assert not out.exists(), argv


def test_a_shipped_model_is_held_to_the_listed_checksums(capsys, monkeypatch, tmp_path):
    """Even with its sidecar rewritten to vouch for the changed file."""
    model = _tampered_copy("SRRReconfig-v0", tmp_path / "shipped", vouch=True)
    monkeypatch.setattr(ShippedModel, "model_path", property(lambda self: model))
    out = tmp_path / "zoo"
    assert main(["export", "ppo", str(out), "--env", "SRRReconfig-v0"]) == 2
    _one_error_line(capsys, "does not match its checksum")
    assert not out.exists()


def test_an_unwritable_out_is_refused_and_nothing_is_left(capsys, monkeypatch, tmp_path):
    (tmp_path / "file").write_text("")
    argv = ["export", "ppo", "OUT", "--env", "SRRReconfig-v0"]
    for out, message in [(tmp_path / "file", "is a file"), (tmp_path / "file" / "zoo", "is a file")]:
        argv[2] = str(out)
        assert main(argv) == 2
        _one_error_line(capsys, message)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]

    # a folder that refuses new files (what a read-only folder is to a user, or a read-only
    # mount to root): simulated, so that it runs as root too
    def refuse(*args, **kwargs):
        raise PermissionError(errno.EACCES, "Permission denied")

    monkeypatch.setattr(export_module.tempfile, "mkdtemp", refuse)
    argv[2] = str(tmp_path / "new" / "zoo")
    assert main(argv) == 2
    _one_error_line(capsys, "cannot write there (Permission denied)")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]  # the folders it made are gone


@pytest.mark.skipif(hasattr(os, "geteuid") and os.geteuid() == 0, reason="root writes in read-only folders")
def test_a_read_only_out_is_refused(capsys, tmp_path):
    folder = tmp_path / "ro"
    folder.mkdir()
    folder.chmod(0o500)
    try:
        assert main(["export", "ppo", str(folder), "--env", "SRRReconfig-v0"]) == 2
        _one_error_line(capsys, "cannot write there")
        assert list(folder.iterdir()) == []
    finally:
        folder.chmod(0o700)


def test_a_write_that_fails_midway_leaves_nothing(capsys, monkeypatch, tmp_path):
    from stable_baselines3.common.vec_env import VecNormalize

    def full(self, path):
        raise OSError(errno.ENOSPC, "No space left on device", path)

    monkeypatch.setattr(VecNormalize, "save", full)
    out = tmp_path / "zoo"
    assert main(["export", "ppo", str(out), "--env", "SRRReconfig-v0"]) == 2
    _one_error_line(capsys, "No space left on device")
    assert not out.exists()
    out.mkdir()  # a folder that was there is kept, empty as it was
    assert main(["export", "ppo", str(out), "--env", "SRRReconfig-v0"]) == 2
    capsys.readouterr()
    assert list(out.iterdir()) == []


def test_the_help_says_the_formats_run_code(capsys):
    with pytest.raises(SystemExit):
        main(["export", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "pickle-based formats" in text and "executes code" in text and "rtg itself never loads them" in text


def test_the_report_says_which_wrapper_the_policy_acts_through(shipped_exports, capsys, tmp_path):
    assert main(["export", "ppo", str(tmp_path / "zoo"), "--env", "SRRReconfig-v0"]) == 0
    out = capsys.readouterr().out
    assert "acts through rough_terrain_gym.envs.srr.wrappers.JointDeltaAction" in out
    assert main(["export", "ppo", str(tmp_path / "zoo"), "--env", "HighSpeedTraverse-v0", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["env_wrapper"] is None
