"""The base install: each optional dependency hidden, as on a machine without its extra."""

import json
import sys

import gymnasium as gym
import pytest
import yaml

from rough_terrain_gym.agents.cli import main


def test_train_without_tensorboard_logs_progress_csv_only_and_finishes(tmp_path, monkeypatch, capsys):
    """stable-baselines3 2.9 says tensorboard is missing with an AssertionError from inside its
    logger, which left run.json at "running"; rtg asks first and says which extra brings it."""
    monkeypatch.setitem(sys.modules, "tensorboard", None)  # import tensorboard raises ImportError
    monkeypatch.setitem(sys.modules, "torch.utils.tensorboard", None)
    config = tmp_path / "ppo.yml"
    hyper = {"n_envs": 1, "n_steps": 32, "batch_size": 32, "n_epochs": 1, "n_timesteps": 64}
    rtg = {"checkpoint_freq": 64, "eval_freq": 64, "eval_episodes": 1}
    config.write_text(yaml.safe_dump({"SRRReconfig-v0": hyper, "rtg": {"SRRReconfig-v0": rtg}}))
    code = main(["train", "SRRReconfig-v0", "--config", str(config), "--out", str(tmp_path / "runs"), "--json"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert "rough-terrain-gym[train]" in captured.err and "Traceback" not in captured.err
    run = next((tmp_path / "runs").iterdir())
    assert json.loads((run / "run.json").read_text())["status"] == "finished"
    assert (run / "progress.csv").is_file() and not (run / "tb").exists()


@pytest.mark.parametrize("env_id", ["rough_terrain_gym:SRRReconfig-v0", "rough_terrain_gym:HighSpeedTraverse-v0"])
def test_render_without_pygame_names_the_extra_and_the_env_still_runs(monkeypatch, env_id):
    monkeypatch.setitem(sys.modules, "pygame", None)
    env = gym.make(env_id, render_mode="rgb_array")
    env.reset(seed=0)
    with pytest.raises(ImportError, match=r"rough-terrain-gym\[render\]"):
        env.render()
    env.step(env.action_space.sample())  # stepping needs no pygame


@pytest.mark.parametrize("env_id", ["rough_terrain_gym:SRRReconfig-v0", "rough_terrain_gym:HighSpeedTraverse-v0"])
def test_check_env_without_pygame_passes_as_the_readme_says(monkeypatch, env_id):
    from gymnasium.utils.env_checker import check_env

    monkeypatch.setitem(sys.modules, "pygame", None)
    check_env(gym.make(env_id).unwrapped, skip_render_check=True)
