"""One import name that nothing shadows, and ids that resolve in every process.

Each case runs in a fresh interpreter started as a user would start one (``python -c``), so
that nothing the test process imported can help the ids resolve.
"""

import json
import os
import subprocess
import sys
import textwrap

import pytest

IDS = ("rough_terrain_gym:SRRReconfig-v0", "rough_terrain_gym:HighSpeedTraverse-v0")


def run_python(code: str, cwd, timeout: float = 240.0, pythonpath=None) -> subprocess.CompletedProcess:
    env = {**os.environ, "SDL_VIDEODRIVER": "dummy", "MPLBACKEND": "Agg"}
    if pythonpath is not None:
        env["PYTHONPATH"] = str(pythonpath)
    proc = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)], cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc


def test_the_only_top_level_name_installed_is_rough_terrain_gym():
    """PyPI has distributions named envs, agents, configs and planners: installing one beside
    ours must overwrite nothing, uninstalling one remove nothing of ours."""
    from importlib.metadata import packages_distributions
    from pathlib import Path

    import rough_terrain_gym

    ours = sorted(name for name, dists in packages_distributions().items() if "rough-terrain-gym" in dists)
    assert ours == ["rough_terrain_gym"]
    installed_beside = Path(rough_terrain_gym.__file__).resolve().parent.parent
    for generic in ("envs", "agents", "configs", "planners"):
        assert not (installed_beside / generic).exists() and not (installed_beside / f"{generic}.py").exists()


def test_a_users_own_envs_agents_configs_and_planners_shadow_nothing(tmp_path):
    """The most common folder names in RL code, first on sys.path and in the working directory,
    each a package that would break ours if it were imported in its place."""
    for name in ("envs", "agents", "configs", "planners"):
        (tmp_path / name).mkdir()
        (tmp_path / name / "__init__.py").write_text("raise ImportError('the user\\'s own, not ours')\n")
    (tmp_path / "configs" / "srr_rover.yml").write_text("gravity: not a number\n")
    (tmp_path / "configs" / "vehicle_passenger.yml").write_text("gravity: not a number\n")
    code = f"""
        import json
        import gymnasium as gym
        import numpy as np
        out = {{}}
        for env_id in {IDS!r}:
            env = gym.make(env_id, render_mode="rgb_array")
            env.reset(seed=0)
            obs, reward, *_ = env.step(env.action_space.sample())
            frame = env.render()
            out[env_id] = [bool(np.isfinite(obs).all()), list(frame.shape)]
            env.close()
        import rough_terrain_gym.envs, rough_terrain_gym.configs
        from rough_terrain_gym.envs.srr.rover import RoverParams
        from rough_terrain_gym.envs.traverse.vehicle import VehicleParams
        out["yaml"] = [RoverParams.from_yaml().gravity, VehicleParams.load("passenger").gravity]
        out["files"] = [rough_terrain_gym.envs.__file__, rough_terrain_gym.configs.__file__]
        print(json.dumps(out))
    """
    result = json.loads(run_python(code, cwd=tmp_path, pythonpath=tmp_path).stdout)
    for env_id in IDS:
        finite, shape = result[env_id]
        assert finite and shape[2] == 3
    assert result["yaml"] == [9.81, 9.81]
    assert not any(path.startswith(str(tmp_path)) for path in result["files"])


def test_rtg_check_reports_where_the_package_came_from(tmp_path):
    code = """
        from rough_terrain_gym.agents.checks import import_locations
        import json
        print(json.dumps(import_locations()))
    """
    where = json.loads(run_python(code, cwd=tmp_path).stdout)
    assert where["elsewhere"] == []
    assert set(where["parts"]) == {"envs", "agents", "planners", "configs"}


def test_rtg_check_fails_in_one_line_when_a_part_resolves_elsewhere(tmp_path, monkeypatch, capsys):
    import importlib

    from rough_terrain_gym.agents.cli import main

    other = tmp_path / "elsewhere" / "planners"
    other.mkdir(parents=True)
    real_import = importlib.import_module

    class Impostor:
        __file__ = str(other / "__init__.py")

    def fake(name, *args):
        return Impostor if name == "rough_terrain_gym.planners" else real_import(name, *args)

    monkeypatch.setattr(importlib, "import_module", fake)
    assert main(["check"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "planners" in err and "shadows" in err


@pytest.mark.parametrize("start_method", ["forkserver", "spawn"])
def test_ids_resolve_in_worker_processes_that_imported_nothing(tmp_path, start_method):
    """stable-baselines3's SubprocVecEnv (the parent never makes an env), Gymnasium's
    AsyncVectorEnv and make_vec, and a CleanRL-style gym.make, from a bare ``python -c``."""
    code = f"""
        import sys
        import gymnasium as gym
        import numpy as np
        from stable_baselines3.common.env_util import make_vec_env
        from stable_baselines3.common.vec_env import SubprocVecEnv

        method, ids = {start_method!r}, {IDS!r}
        for env_id in ids:
            vec = make_vec_env(env_id, n_envs=2, vec_env_cls=SubprocVecEnv, vec_env_kwargs={{"start_method": method}})
            vec.reset()
            vec.step(np.stack([vec.action_space.sample() for _ in range(2)]))
            vec.close()
        assert "rough_terrain_gym" not in sys.modules  # only the workers imported it
        for env_id in ids:
            vec = gym.vector.AsyncVectorEnv([lambda: gym.make(env_id)] * 2, context=method)
            vec.reset(seed=[0, 1])
            vec.step(vec.action_space.sample())
            vec.close()
            vec = gym.make_vec(env_id, num_envs=2, vectorization_mode="async", vector_kwargs={{"context": method}})
            vec.reset(seed=0)
            vec.close()
            gym.make(env_id).reset(seed=0)  # CleanRL: gym.make(args.env_id), nothing imported first
        print("ok")
    """
    assert run_python(code, cwd=tmp_path).stdout.strip() == "ok"


def test_rllib_env_runners_resolve_the_ids(tmp_path):
    """Ray RLlib builds its envs in env-runner actors from the id string alone (it pins
    gymnasium 1.2.2). Runs where ray[rllib] is installed (pip install "ray[rllib]" ".[dev]")."""
    pytest.importorskip("ray.rllib")
    code = f"""
        import ray
        from ray.rllib.algorithms.ppo import PPOConfig

        ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
        for env_id in {IDS!r}:
            config = (
                PPOConfig()
                .environment(env_id)
                .env_runners(num_env_runners=1, rollout_fragment_length=64)
                .training(train_batch_size_per_learner=128, minibatch_size=64, num_epochs=1)
            )
            algo = config.build_algo()
            result = algo.train()
            assert result["env_runners"]["num_env_steps_sampled_lifetime"] >= 128
            algo.stop()
        ray.shutdown()
        print("ok")
    """
    assert run_python(code, cwd=tmp_path, timeout=600).stdout.strip().endswith("ok")


def test_every_package_folder_is_listed_for_the_install():
    """pyproject.toml lists the packages by name (the folders are mapped under one import name),
    so a new package folder missing from the list installs nowhere but an editable checkout."""
    from pathlib import Path

    import tomllib

    root = Path(__file__).resolve().parents[1]
    setuptools = tomllib.loads((root / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(setuptools["packages"])
    found = set()
    for name, folder in setuptools["package-dir"].items():
        base = root / folder
        for init in base.rglob("__init__.py"):
            if "__pycache__" not in init.parts:
                parts = init.parent.relative_to(base).parts
                found.add(".".join((name, *parts)))
    assert found <= listed, f"package folders missing from pyproject.toml's packages: {sorted(found - listed)}"
