"""``--vec-env native``: the stable-baselines3 adapter over the native vector SRRReconfig-v0 gives
what DummyVecEnv over Monitor-wrapped single envs gives, step for step, resets included; rtg
trains from it; and ids without a native vector env are refused."""

import csv
import json
import re
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import yaml
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv

from rough_terrain_gym import envs
from rough_terrain_gym.agents.cli import main
from rough_terrain_gym.agents.native_vec import NativeVecEnv
from rough_terrain_gym.agents.training import load_agent, make_vec_env, train
from rough_terrain_gym.envs.srr.env import joints_to_action
from rough_terrain_gym.envs.srr.rover import RoverParams
from rough_terrain_gym.envs.srr.vector import AutoresetMode

ENV_ID = envs.public_id("SRRReconfig-v0")


def episode_actions(n, steps, seed=0):
    """Even envs hold near the nominal pose and reach the 100-step time limit; odd envs act at
    random in [-1, 1] and tip within tens of steps (at the default difficulty 0.7)."""
    rng = np.random.default_rng(seed)
    params = RoverParams.from_yaml()
    nominal = joints_to_action(params, "both", params.joint_nominal)
    actions = rng.uniform(-1.0, 1.0, (steps, n, nominal.size))
    calm = np.clip(nominal + 0.05 * rng.standard_normal((steps, n, nominal.size)), -1.0, 1.0)
    actions[:, ::2] = calm[:, ::2]
    return actions.astype(np.float32)


def assert_same_info(got, want, where):
    # The same keys; not always in the same order: rl_zoo3's import (tests/agents/test_zoo.py,
    # test_training.py) swaps gymnasium's TimeLimit for one that writes TimeLimit.truncated itself.
    assert sorted(got) == sorted(want), where
    for key, value in want.items():
        theirs = got[key]
        if key == "episode":  # Monitor's record; its time is the wall clock's
            assert {k: v for k, v in theirs.items() if k != "t"} == {k: v for k, v in value.items() if k != "t"}, where
            assert type(theirs["r"]) is type(value["r"]) and type(theirs["l"]) is type(value["l"]), where
        elif isinstance(value, np.ndarray):
            assert theirs.dtype == value.dtype and np.array_equal(theirs, value), (where, key)
        else:
            assert type(theirs) is type(value) and theirs == value, (where, key, theirs, value)


def monitor_rows(folder, n):
    rows = []
    for i in range(n):
        with open(folder / f"{i}.monitor.csv") as file:
            header = json.loads(next(file)[1:])
            rows.append([(row["r"], row["l"]) for row in csv.DictReader(file)])
            assert header["env_id"] == "SRRReconfig-v0"
    return rows


def assert_steps_match(dummy, native, actions):
    """Step both with ``actions`` (shape (steps, n, width)) and compare everything they return;
    returns the endings seen, as (step, env, failure, TimeLimit.truncated)."""
    endings = []
    for k, action in enumerate(actions):
        want_obs, want_rewards, want_dones, want_infos = dummy.step(action)
        obs, rewards, dones, infos = native.step(action)
        assert obs.dtype == np.float32 and np.array_equal(obs, want_obs), k
        assert rewards.dtype == want_rewards.dtype == np.float32 and np.array_equal(rewards, want_rewards), k
        assert dones.dtype == want_dones.dtype and np.array_equal(dones, want_dones), k
        assert isinstance(infos, list) and len(infos) == len(want_infos)
        for i, want in enumerate(want_infos):
            assert_same_info(infos[i], want, (k, i))
            if dones[i]:
                assert_same_info(native.reset_infos[i], dummy.reset_infos[i], (k, "reset", i))
                endings.append((k, i, infos[i]["failure"], infos[i]["TimeLimit.truncated"]))
    return endings


def assert_resets_match(dummy, native):
    want, got = dummy.reset(), native.reset()
    assert got.dtype == want.dtype == np.float32 and np.array_equal(got, want)
    for i, info in enumerate(dummy.reset_infos):
        assert_same_info(native.reset_infos[i], info, ("reset", i))


@pytest.mark.parametrize("n", [3, 8])
def test_native_steps_as_dummy_vec_env_over_monitored_single_envs(tmp_path, n):
    """Observations bit for bit, float32 rewards, dones, every info key (terminal_observation and
    TimeLimit.truncated included), Monitor's episode records and files, and the reset infos, over
    episodes that tip early and episodes that reach the time limit, then again after a reseed."""
    steps = 260
    actions = episode_actions(n, 2 * steps)
    dummy = make_vec_env("SRRReconfig-v0", n, 7, {}, "dummy", tmp_path / "dummy")
    native = make_vec_env("SRRReconfig-v0", n, 7, {}, "native", tmp_path / "native")
    assert isinstance(dummy, DummyVecEnv) and isinstance(native, NativeVecEnv)
    assert native.observation_space == dummy.observation_space and native.action_space == dummy.action_space
    assert native.render_mode == dummy.render_mode == "rgb_array"
    assert_resets_match(dummy, native)
    endings = assert_steps_match(dummy, native, actions[:steps])
    assert native.seed(3) == dummy.seed(3) == [3 + i for i in range(n)]  # applied at the next reset
    assert_resets_match(dummy, native)
    endings += assert_steps_match(dummy, native, actions[steps:])
    tipped = sum(failure is not None and not limit for _, _, failure, limit in endings)
    timed_out = sum(failure is None and limit for _, _, failure, limit in endings)
    assert tipped >= n and timed_out >= n and tipped + timed_out == len(endings), endings
    dummy.close()
    native.close()
    assert monitor_rows(tmp_path / "native", n) == monitor_rows(tmp_path / "dummy", n)


def test_a_rover_that_fails_on_the_time_limits_step_is_no_time_limit_truncation():
    """terminated and truncated together: done, with TimeLimit.truncated False, as in DummyVecEnv
    (PPO must not bootstrap a failure). The limit is set to the step a random episode tips at."""
    rng = np.random.default_rng(4)
    actions = rng.uniform(-1.0, 1.0, (100, 2, 5)).astype(np.float32)
    actions[:, 1] = episode_actions(2, 100)[:, 0]  # env 1 holds its pose: truncated only
    probe = gym.make(ENV_ID)
    probe.reset(seed=11)
    tip = next(k for k, a in enumerate(actions[:, 0], 1) if probe.step(a)[2])
    probe.close()
    dummy = DummyVecEnv([lambda: Monitor(gym.make(ENV_ID, max_episode_steps=tip)) for _ in range(2)])
    venv = gym.make_vec(
        ENV_ID, num_envs=2, vectorization_mode="vector_entry_point", max_episode_steps=tip, autoreset_mode="SameStep"
    )
    native = NativeVecEnv(venv)
    dummy.seed(11)
    native.seed(11)
    assert_resets_match(dummy, native)
    endings = assert_steps_match(dummy, native, actions[: tip + 5])
    assert endings[:2] == [(tip - 1, 0, "tipover", False), (tip - 1, 1, None, True)], endings
    dummy.close()
    native.close()


def test_native_vec_env_api_beyond_stepping():
    native = make_vec_env("SRRReconfig-v0", 2, 0, {"reconfigure": "arm"}, "native")
    assert native.venv.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP and native.venv.num_envs == 2
    single = gym.make(ENV_ID, reconfigure="arm")
    assert native.get_attr("observation_space") == [single.observation_space] * 2
    assert native.get_attr("action_space", indices=[1]) == [single.action_space]
    assert native.get_attr("render_mode") == ["rgb_array", "rgb_array"] and native.has_attr("render_mode")
    assert not native.has_attr("no_such_attribute")
    assert native.env_is_wrapped(Monitor) == [True, True] and native.env_is_wrapped(gym.wrappers.TimeLimit) == [
        False,
        False,
    ]
    with pytest.raises(NotImplementedError, match="set_attr"):
        native.set_attr("difficulty", 0.1)
    with pytest.raises(NotImplementedError, match="env_method"):
        native.env_method("reset")
    native.set_options([{"terrain": "flat"}, {}])
    with pytest.raises(ValueError, match="different options"):
        native.reset()
    native.set_options({"terrain": "flat"})
    native.reset()
    assert [info["terrain"] for info in native.reset_infos] == ["flat", "flat"]
    frames = native.get_images()
    assert len(frames) == 2 and frames[0].dtype == np.uint8 and frames[0].ndim == 3
    native.close()
    single.close()


def test_native_vec_env_needs_a_same_step_vector_env():
    venv = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="vector_entry_point")  # NEXT_STEP
    with pytest.raises(ValueError, match="SAME_STEP"):
        NativeVecEnv(venv)
    venv.close()
    with pytest.raises(ValueError, match="gymnasium VectorEnv"):
        NativeVecEnv(gym.make(ENV_ID))
    venv = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="vector_entry_point", autoreset_mode="SameStep")
    with pytest.raises(ValueError, match="needs monitor=True"):
        NativeVecEnv(venv, monitor=False, monitor_dir="somewhere")
    venv.close()


# ---------------------------------------------------------------------- rtg train
def _tiny_config(tmp_path, n_envs):
    config = tmp_path / "ppo.yml"
    hyper = {"n_envs": n_envs, "normalize": True, "n_steps": 64, "batch_size": 64, "n_epochs": 1, "n_timesteps": 256}
    settings = {"checkpoint_freq": 128, "eval_freq": 128, "eval_episodes": 1}
    config.write_text(yaml.safe_dump({"SRRReconfig-v0": hyper, "rtg": {"SRRReconfig-v0": settings}}))
    return config


def test_rtg_train_native_trains_from_the_vector_env_and_writes_its_bundle(tmp_path, monkeypatch, capsys):
    stepped = []
    real_step_wait = NativeVecEnv.step_wait
    monkeypatch.setattr(NativeVecEnv, "step_wait", lambda self: stepped.append(self.num_envs) or real_step_wait(self))
    argv = ["train", "SRRReconfig-v0", "--vec-env", "native", "--timesteps", "256", "--json"]
    argv += ["--config", str(_tiny_config(tmp_path, 2)), "--out", str(tmp_path / "runs")]
    assert main(argv) == 0, capsys.readouterr().err[-2000:]
    payload = json.loads(capsys.readouterr().out)
    assert payload["num_timesteps"] == 256 and not payload["interrupted"]
    assert stepped == [2] * 128  # every training step went through the adapter, over both rovers
    run = Path(payload["run_dir"])
    assert json.loads((run / "run.json").read_text())["status"] == "finished"
    for stem in ("model", "best", "checkpoints/step_000000128", "checkpoints/step_000000256"):
        load_agent(run / f"{stem}.zip")
    assert (run / "model.vecnormalize.npz").is_file()
    rows = monitor_rows(run / "monitor" / "session-1", 2)
    assert all(rows)  # 128 steps each: every rover ended an episode (time limit 100)
    with open(run / "progress.csv") as file:
        logged = [row["rollout/ep_rew_mean"] for row in csv.DictReader(file)]
    # The logger's mean training return, after the last rollout, is over the episodes the infos recorded.
    returns = [float(r) for env_rows in rows for r, _ in env_rows]
    assert float(logged[-1]) == pytest.approx(np.mean(returns), abs=1e-4)


def test_native_is_refused_for_an_id_without_a_native_vector_env(tmp_path, capsys):
    out = tmp_path / "runs"
    assert main(["train", "HighSpeedTraverse-v0", "--vec-env", "native", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and re.search(r"rtg: error: .*HighSpeedTraverse-v0 has none", err), err
    assert not out.exists()
    with pytest.raises(ValueError, match="HighSpeedTraverse-v0 has none"):
        train("HighSpeedTraverse-v0", vec_env="native", out=out, progress=False)
    with pytest.raises(ValueError, match="HighSpeedTraverse-v0 has none"):
        make_vec_env("HighSpeedTraverse-v0", 2, 0, {}, "native")
    assert not out.exists()


def test_native_takes_no_start_method(tmp_path, capsys):
    out = tmp_path / "runs"
    argv = ["train", "SRRReconfig-v0", "--vec-env", "native", "--start-method", "spawn", "--out", str(out)]
    assert main(argv) == 2
    assert "start_method applies to vec_env 'subproc' only" in capsys.readouterr().err
    assert not out.exists()
