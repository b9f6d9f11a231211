"""SAC and TD3 beside PPO: their configs, their bundles (checked against stable-baselines3's own
loader), resume, behaviour cloning into their actors, and the names that evaluate them."""

import copy
import zipfile

import gymnasium as gym
import numpy as np
import pytest
import torch
import yaml

from rough_terrain_gym import envs
from rough_terrain_gym.agents import imitation, training
from rough_terrain_gym.agents.algorithms import ALGOS, OFF_POLICY, policy_class
from rough_terrain_gym.agents.artifacts import ModelFileError
from rough_terrain_gym.agents.cli import main
from rough_terrain_gym.agents.evaluation import check_policy_name, learned_prefix, make_policy

TRAVERSE = "HighSpeedTraverse-v0"
SRR = "SRRReconfig-v0"


def _config(tmp_path, algo, env_id=TRAVERSE, **entry):
    """The packaged config of ``algo`` with ``entry`` over ``env_id``'s entry, quick to train."""
    data = yaml.safe_load(training.default_config_path(algo).read_text())
    quick = {"learning_starts": 100, "batch_size": 32} if algo in OFF_POLICY else {}
    data[env_id] = {**data[env_id], **quick, **entry}
    data["rtg"][env_id] = {**(data["rtg"].get(env_id) or {}), "eval_freq": 10**6, "checkpoint_freq": 200}
    path = tmp_path / f"{algo}.yml"
    path.write_text(yaml.safe_dump(data))
    return path


# ---------------------------------------------------------------------- configs
@pytest.mark.parametrize("algo", ALGOS)
@pytest.mark.parametrize("env_id", envs.ENV_IDS)
def test_every_packaged_config_loads_as_its_own_algorithm(algo, env_id):
    config = training.load_config(env_id, algo=algo)
    assert config.algo == algo
    model_class = config.model_kwargs()
    assert "policy_kwargs" in model_class


def test_a_config_of_one_algorithm_is_refused_as_another(tmp_path):
    with pytest.raises(ValueError, match="trains sac .*not td3"):
        training.load_config(TRAVERSE, training.default_config_path("sac"), algo="td3")
    with pytest.raises(ValueError, match="algo must be one of"):
        training.load_config(TRAVERSE, algo="a2c")


@pytest.mark.parametrize(
    "algo, entry, message",
    [
        ("sac", {"n_steps": 256}, "unknown hyperparameter 'n_steps' for sac"),
        ("ppo", {"buffer_size": 100}, "unknown hyperparameter 'buffer_size' for ppo"),
        ("ppo", {"noise_type": "normal"}, "unknown hyperparameter 'noise_type' for ppo"),
        ("sac", {"ent_coef": "auto_x"}, "ent_coef must be"),
        ("sac", {"ent_coef": "fixed"}, "ent_coef must be"),
        ("sac", {"ent_coef": "auto_inf"}, "ent_coef must be"),
        ("sac", {"ent_coef": "auto_0"}, "ent_coef must be"),
        ("sac", {"ent_coef": -0.1}, "ent_coef must be"),
        ("sac", {"train_freq": [4, "epoch"]}, "train_freq must be"),
        ("sac", {"train_freq": 0}, "train_freq must be"),
        ("sac", {"gradient_steps": 0}, "gradient_steps must be"),
        ("sac", {"tau": 0.0}, "tau must be in"),
        ("sac", {"tau": 2.0}, "tau must be in"),
        ("sac", {"learning_starts": -1}, "learning_starts must be"),
        ("sac", {"buffer_size": 10**8}, "buffer_size must be from"),
        ("sac", {"target_entropy": "low"}, "target_entropy must be"),
        ("sac", {"use_sde_at_warmup": "yes"}, "use_sde_at_warmup must be true or false"),
        ("td3", {"noise_type": "ornstein"}, "noise_type must be one of"),
        ("td3", {"noise_std": -1.0}, "noise_std must be a number >= 0"),
        ("td3", {"policy_delay": 0}, "policy_delay must be"),
        ("td3", {"ent_coef": "auto"}, "unknown hyperparameter 'ent_coef' for td3"),
        ("td3", {"policy_kwargs": {"log_std_init": -3.0}}, "unknown policy_kwargs entry 'log_std_init' for td3"),
        ("sac", {"policy_kwargs": {"net_arch": {"pi": [64], "vf": [64]}}}, "may have pi and qf, not 'vf'"),
        ("sac", {"policy_kwargs": {"n_critics": 9}}, "n_critics must be from 1 to 8"),
    ],
)
def test_bad_hyperparameters_are_refused_by_name(tmp_path, algo, entry, message):
    with pytest.raises(ValueError, match=message):
        training.load_config(TRAVERSE, _config(tmp_path, algo, **entry))


def test_whole_numbers_written_as_yaml_floats_reach_stable_baselines3_as_integers(tmp_path):
    config = training.load_config(TRAVERSE, _config(tmp_path, "sac", buffer_size=2e4, learning_starts=1e2))
    kwargs = config.model_kwargs()
    assert kwargs["buffer_size"] == 20_000 and isinstance(kwargs["buffer_size"], int)
    assert isinstance(kwargs["learning_starts"], int)


def test_a_replay_buffer_too_big_for_memory_is_refused_before_any_folder(tmp_path):
    config = _config(tmp_path, "sac", buffer_size=10**7, policy_kwargs={"net_arch": [8]})
    out = tmp_path / "runs"
    with pytest.raises(ValueError, match="replay buffer of .* floats"):
        training.train(TRAVERSE, 100, config_path=config, out=out, n_envs=1, progress=False)
    assert not out.exists()


@pytest.mark.parametrize("algo", OFF_POLICY)
@pytest.mark.parametrize(
    "net_arch", [[64, 64], {"pi": [32], "qf": [48, 16]}, [7]], ids=["shared", "separate", "one-layer"]
)
def test_the_parameter_bound_is_what_stable_baselines3_builds(algo, net_arch):
    """Counted without building, checked against the policy stable-baselines3 builds (actor,
    critics and their targets)."""
    env = gym.make(f"rough_terrain_gym:{SRR}")
    entry = {"policy_kwargs": {"net_arch": net_arch, "n_critics": 3}}
    built = policy_class(algo)(env.observation_space, env.action_space, lambda _: 0.0, **entry["policy_kwargs"])
    count = sum(t.numel() for t in built.state_dict().values())
    assert training.policy_parameter_count(env.observation_space, env.action_space, entry, algo) == count


# ---------------------------------------------------------------------- bundles
@pytest.fixture(scope="module", params=OFF_POLICY)
def off_policy_run(request, tmp_path_factory):
    algo = request.param
    folder = tmp_path_factory.mktemp(algo)
    result = training.train(TRAVERSE, 400, 3, config_path=_config(folder, algo), out=folder / "runs", progress=False)
    return algo, result


def test_a_run_saves_what_stable_baselines3_loads_and_acts_the_same(off_policy_run):
    """rtg's weights-only loader and stable-baselines3's own ``load`` give the same actions."""
    from stable_baselines3 import SAC, TD3

    algo, result = off_policy_run
    assert result.num_timesteps == 400 and result.run_dir.name.split("__")[1] == algo
    agent = training.load_agent(result.run_dir, algo=algo)
    assert agent.algo == algo and isinstance(agent.policy, policy_class(algo))
    theirs = {"sac": SAC, "td3": TD3}[algo].load(result.model, device="cpu")
    env = gym.make(f"rough_terrain_gym:{TRAVERSE}", **agent.sidecar["env_kwargs"])
    obs, _ = env.reset(seed=5)
    for _ in range(20):
        ours, _ = agent.predict(obs)
        want, _ = theirs.predict(agent.normalize(obs), deterministic=True)
        np.testing.assert_allclose(ours, want, atol=1e-6)
        obs, *_ = env.step(ours)
    with zipfile.ZipFile(result.model) as archive:
        members = set(archive.namelist())
    assert {"policy.pth", "actor.optimizer.pth", "critic.optimizer.pth"} <= members
    assert ("ent_coef_optimizer.pth" in members) == (algo == "sac")


def test_a_bundle_is_refused_under_another_algorithms_name(off_policy_run):
    algo, result = off_policy_run
    other = "td3" if algo == "sac" else "sac"
    with pytest.raises(ValueError, match=f"is a {algo} model, not {other}"):
        training.load_agent(result.run_dir, algo=other)
    env = gym.make(f"rough_terrain_gym:{TRAVERSE}")
    with pytest.raises(ValueError, match=f"is a {algo} model, not ppo"):
        make_policy(f"ppo:{result.run_dir}", env)
    assert make_policy(f"{algo}:{result.run_dir}", env).algo == algo


def test_learned_policy_names_take_each_algorithms_prefix():
    for algo in ALGOS:
        check_policy_name(f"{algo}:runs/x/model.zip", TRAVERSE)
        assert learned_prefix(f"{algo}:x") == algo
        with pytest.raises(ValueError, match=f"{algo}: needs a path"):
            check_policy_name(f"{algo}:", TRAVERSE)
    assert learned_prefix("dfs") is None and learned_prefix("a2c:x") is None
    with pytest.raises(ValueError, match="unknown policy 'a2c:x'"):
        check_policy_name("a2c:x", TRAVERSE)


def test_resume_restores_weights_optimizers_and_the_entropy_coefficient(tmp_path):
    from stable_baselines3 import SAC

    result = training.train(TRAVERSE, 400, 0, config_path=_config(tmp_path, "sac"), out=tmp_path, progress=False)
    saved = SAC.load(result.model, device="cpu")
    with np.load(result.run_dir / training.REPLAY_FILE) as data:
        replay = {key: data[key] for key in data.files}
    seen = {}

    def capture(model):
        seen["log_ent_coef"] = model.log_ent_coef.detach().clone()
        seen["actor"] = {k: v.clone() for k, v in model.actor.state_dict().items()}
        seen["critic_opt"] = copy.deepcopy(model.critic.optimizer.state_dict())  # Adam updates in place
        seen["learning_starts"] = model.learning_starts
        seen["same_tensor"] = model.ent_coef_optimizer.param_groups[0]["params"][0] is model.log_ent_coef
        seen["buffer"] = {name: getattr(model.replay_buffer, name)[:400].copy() for name in training.REPLAY_ARRAYS}
        seen["pos"] = model.replay_buffer.pos

    resumed = training.train(TRAVERSE, 600, resume=result.run_dir, progress=False, learn_hook=capture)
    assert resumed.num_timesteps == 600
    assert float(seen["log_ent_coef"]) == pytest.approx(float(saved.log_ent_coef.detach()), abs=0)
    assert float(saved.log_ent_coef.detach()) != 0.0  # it learned: a reset to log(1) would show
    assert seen["same_tensor"]
    for key, value in saved.actor.state_dict().items():
        torch.testing.assert_close(seen["actor"][key], value, rtol=0, atol=0)
    want = saved.critic.optimizer.state_dict()["state"]
    for index, state in seen["critic_opt"]["state"].items():
        torch.testing.assert_close(state["exp_avg"], want[index]["exp_avg"], rtol=0, atol=0)
    # The replay buffer was saved with the model: the resumed run learns on from all 400 transitions.
    assert seen["learning_starts"] == 100 and seen["pos"] == 400
    with np.load(result.run_dir / training.REPLAY_FILE) as saved_replay:
        assert int(saved_replay["num_timesteps"]) == 600  # the resumed session's own save
    assert int(replay["num_timesteps"]) == 400 and int(replay["pos"]) == 400
    for name, values in seen["buffer"].items():
        np.testing.assert_array_equal(values, replay[name])
    assert np.any(seen["buffer"]["observations"] != 0)


def test_a_resume_from_an_earlier_checkpoint_refills_the_buffer_and_says_so(tmp_path, capsys):
    """The replay file is the latest save's: a checkpoint of another step resumes with an empty
    buffer, learning_starts counted from there, and a warning."""
    result = training.train(TRAVERSE, 400, 0, config_path=_config(tmp_path, "sac"), out=tmp_path, progress=False)
    seen = {}
    checkpoint = result.run_dir / "checkpoints" / "step_000000200.zip"
    training.train(
        TRAVERSE, 450, resume=checkpoint, progress=False, learn_hook=lambda m: seen.update(pos=m.replay_buffer.pos)
    )
    assert seen["pos"] == 0 and "empty replay buffer" in capsys.readouterr().err


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda a: a.update(rewards=np.full_like(a["rewards"], np.nan)), "rewards is not finite"),
        (lambda a: a.update(actions=a["actions"][:, :, :0]), "actions is"),
        (lambda a: a.update(pos=np.int64(10**9)), "outside the buffer"),
        (lambda a: a.pop("timeouts"), "not an rtg replay buffer"),
    ],
    ids=["nan", "shape", "position", "missing"],
)
def test_a_tampered_replay_buffer_is_refused_on_resume(tmp_path, change, message):
    result = training.train(TRAVERSE, 150, 0, config_path=_config(tmp_path, "sac"), out=tmp_path, progress=False)
    path = result.run_dir / training.REPLAY_FILE
    with np.load(path) as data:
        arrays = {key: data[key] for key in data.files}
    change(arrays)
    np.savez(path, **arrays)
    with pytest.raises(ModelFileError, match=message):
        training.train(TRAVERSE, 200, resume=result.run_dir, progress=False)


@pytest.mark.parametrize(
    "member, value, message",
    [
        ("pytorch_variables.pth", {"log_ent_coef": torch.tensor([float("nan")])}, "log_ent_coef is not finite"),
        ("pytorch_variables.pth", {"log_ent_coef": torch.zeros(3)}, r"log_ent_coef is \(3,\)"),
        ("pytorch_variables.pth", {"other": torch.zeros(1)}, "does not hold this policy's parameters"),
        ("ent_coef_optimizer.pth", {"state": {}, "param_groups": []}, "param_groups do not match"),
    ],
)
def test_a_tampered_entropy_member_is_refused_on_resume(tmp_path, member, value, message):
    import io
    import json

    from rough_terrain_gym.agents.artifacts import bundle_paths, sha256_of

    result = training.train(TRAVERSE, 150, 0, config_path=_config(tmp_path, "sac"), out=tmp_path, progress=False)
    buffer, rebuilt = io.BytesIO(), io.BytesIO()
    torch.save(value, buffer)
    with zipfile.ZipFile(result.model) as src, zipfile.ZipFile(rebuilt, "w") as dst:
        for item in src.infolist():
            dst.writestr(item, buffer.getvalue() if item.filename == member else src.read(item.filename))
    result.model.write_bytes(rebuilt.getvalue())
    sidecar_path = bundle_paths(result.run_dir / "model")[2]
    sidecar = json.loads(sidecar_path.read_text())
    sidecar["model_sha256"] = sha256_of(result.model)  # a hostile file comes with a sidecar that vouches for it
    sidecar_path.write_text(json.dumps(sidecar))
    with pytest.raises(ModelFileError, match=message):
        training.train(TRAVERSE, 400, resume=result.model, progress=False)


# ---------------------------------------------------------------------- cloning
@pytest.mark.parametrize("algo", OFF_POLICY)
def test_cloning_fits_the_actor_in_the_action_spaces_units(tmp_path, algo):
    """Labels in the env's action units (here the SRR joint moves, in [-1, 1]) are fitted by
    the squashed actor; TD3's target actor starts as the clone."""
    config = training.load_config(SRR, algo=algo)
    venv = training._wrap_normalize(
        training.make_vec_env(SRR, 1, 0, {}, env_wrapper=config.env_wrapper), config, training=True
    )
    model = training.build_model(config, venv, 0)
    rng = np.random.default_rng(0)
    observations = rng.normal(size=(4000, 31)).astype(np.float32)
    labels = np.tanh(observations[:, :5] * 0.8).astype(np.float32)
    options = imitation.settings({"reference": "cg", "samples": 4000, "epochs": 30})
    losses = imitation.clone(model, observations, labels, options, 0)
    assert losses[-1] < 0.02 * losses[0]
    got, _ = model.predict(venv.normalize_obs(observations[:500]), deterministic=True)
    assert np.mean((got - labels[:500]) ** 2) < 5e-3
    if algo == "td3":
        for key, value in model.policy.actor.state_dict().items():
            torch.testing.assert_close(model.policy.actor_target.state_dict()[key], value)


def test_rtg_train_takes_the_algorithm_and_names_the_run_by_it(tmp_path, capsys):
    import json

    argv = ["train", TRAVERSE, "--algo", "td3", "--timesteps", "300", "--out", str(tmp_path / "runs")]
    assert main([*argv, "--config", str(_config(tmp_path, "td3")), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    (run_dir,) = (tmp_path / "runs").iterdir()
    assert run_dir.name.startswith(f"{TRAVERSE}__td3__0__") and report["num_timesteps"] == 300
    assert main([*argv, "--config", str(training.default_config_path("sac"))]) == 2
    assert "trains sac" in capsys.readouterr().err
