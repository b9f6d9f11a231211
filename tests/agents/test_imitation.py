"""Behaviour cloning from CG and DFS as ``rtg train``'s pre-training step: the settings are
checked, the labels are the reference's actions in the policy's coordinates, and the cloned
policy acts as the reference does on states it was not fitted on."""

import dataclasses
import hashlib
import json
import re

import gymnasium as gym
import numpy as np
import pytest
import torch
import yaml
from stable_baselines3.common.logger import Logger

from rough_terrain_gym.agents import imitation, training
from rough_terrain_gym.agents.cli import main
from rough_terrain_gym.envs.srr.wrappers import JOINT_DELTA_WRAPPER, DeltaMap
from rough_terrain_gym.envs.traverse.env import OBS_GOAL_DISTANCE
from rough_terrain_gym.planners.policies import CGReconfigPolicy
from rough_terrain_gym.planners.traverse_policies import DFSReplayPolicy

ENV_ID = "rough_terrain_gym:SRRReconfig-v0"
TRAVERSE_ID = "rough_terrain_gym:HighSpeedTraverse-v0"
TRAVERSE_KWARGS = {"terrain": "rough", "difficulty": 0.3}


def goal_x(env: gym.Env) -> float:
    return env.unwrapped.profile.goal_x


@pytest.mark.parametrize(
    ("value", "message"),
    [
        ({"reference": "dfs", "samples": 10}, "reference must be one of ['cg']"),
        ({"reference": "cg", "samples": 10, "replan_every": 5}, "replan_every is for reference 'dfs' only"),
        ({"reference": "cg", "samples": 10, "dagger": 1}, "dagger is for reference 'dfs' only"),
        ({"reference": "cg", "samples": 10, "balance": 0.5}, "balance is for reference 'dfs' only"),
        ({"reference": "cg"}, "samples must be a whole number"),
        ({"reference": "cg", "samples": True}, "samples must be a whole number"),
        ({"reference": "cg", "samples": 10, "noise": -1}, "noise must be a number from 0"),
        ({"reference": "cg", "samples": 10, "loss": "l2"}, "loss must be one of ['mse', 'l1'], got 'l2'"),
        ({"reference": "cg", "samples": 10, "freeze_normalization": 1}, "freeze_normalization must be true or false"),
        ({"reference": "cg", "samples": 10, "critic_warmup": -5}, "critic_warmup must be a whole number from 0"),
        ({"reference": "cg", "samples": 10, "loss": ["l1"]}, "loss must be one of ['mse', 'l1'], got ['l1']"),
        ({"reference": "cg", "samples": 10, "epoch": 3}, "unknown key 'epoch'"),
        ({"reference": "cg", "samples": 10, "anchor_steps": -1}, "anchor_steps must be a whole number from 0"),
        ({"reference": "cg", "samples": 10, "anchor_steps": 2.5}, "anchor_steps must be a whole number"),
        ({"reference": "cg", "samples": 10, "anchor_learning_rate": 0}, "anchor_learning_rate must be a number"),
        ({"reference": "cg", "samples": 10, "anchor_until": -5}, "anchor_until must be a whole number from 0"),
        ({"reference": "cg", "samples": 10, "anchor_until": 500}, "set anchor_steps too, got anchor_until 500"),
        (
            {"reference": "cg", "samples": 10, "anchor_steps": 4, "anchor_until": 100, "critic_warmup": 100},
            "anchor_until must be past critic_warmup (100)",
        ),
        ({"reference": "cg", "samples": 10, "reference_weights": {}}, "reference_weights must be a non-empty mapping"),
        ({"reference": "cg", "samples": 10, "reference_weights": [8.0]}, "reference_weights must be a non-empty"),
        (
            {"reference": "cg", "samples": 10, "reference_weights": {"wheel_radius": 0.2}},
            "reference_weights: unknown key 'wheel_radius'; choose from ['stability_weights'",
        ),
        (
            {"reference": "cg", "samples": 10, "reference_weights": {"shoulder_weight": -1.0}},
            "rover parameter 'shoulder_weight' must be a non-negative number, got -1.0",
        ),
        (
            {"reference": "cg", "samples": 10, "reference_weights": {"arm_weight": True}},
            "rover parameter 'arm_weight' must be a non-negative number, got True",
        ),
        (
            {"reference": "cg", "samples": 10, "reference_weights": {"shoulder_weight": float("nan")}},
            "rover parameter 'shoulder_weight' must be a non-negative number, got nan",
        ),
        (
            {"reference": "cg", "samples": 10, "reference_weights": {"stability_weights": [1, 1, 1]}},
            "'stability_weights' must be 4 finite numbers",
        ),
        (
            {"reference": "cg", "samples": 10, "reference_weights": {"stability_weights": "1111"}},
            "'stability_weights' must be 4 numbers, got '1111'",
        ),
        (
            {"reference": "cg", "samples": 10, "reference_weights": {"stability_weights": [1, 1, 0, 1]}},
            "'stability_weights' must be positive",
        ),
        ({"reference": "cg", "samples": 1e7}, "samples must be a whole number from 1 to 5e+06"),
        ({"reference": "cg", "samples": 2.5}, "samples must be a whole number"),
        ([1], "must be a mapping"),
    ],
)
def test_bad_settings_are_refused_by_name(value, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        imitation.check_pretrain("SRRReconfig-v0", value)


def test_yamls_float_form_of_a_whole_number_and_the_package_prefix_are_taken():
    imitation.check_pretrain("rough_terrain_gym:SRRReconfig-v0", {"reference": "cg", "samples": 2e5})


@pytest.mark.parametrize(
    ("value", "message"),
    [
        ({"reference": "cg", "samples": 10}, "reference must be one of ['dfs']"),
        ({"reference": "dfs", "samples": 10, "replan_every": -1}, "replan_every must be a whole number from 0"),
        ({"reference": "dfs", "samples": 10, "replan_every": 2.5}, "replan_every must be a whole number"),
        ({"reference": "dfs", "samples": 10, "dagger": 21}, "dagger must be a whole number from 0 to 20"),
        ({"reference": "dfs", "samples": 10, "balance": 1.5}, "balance must be a number from 0 to 1, got 1.5"),
        ({"reference": "dfs", "samples": 10, "balance": "all"}, "balance must be a number from 0 to 1"),
        ({"reference": "dfs", "samples": 10, "env_kwargs": {"lookahead_m": 30}}, "may not set 'lookahead_m'"),
        ({"reference": "dfs", "samples": 10, "env_kwargs": {"per_wheel_torque": True}}, "may not set 'per_wheel"),
        ({"reference": "dfs", "samples": 10, "env_kwargs": {"bogus": 1}}, "'bogus' is not an argument"),
        ({"reference": "dfs", "samples": 10, "env_kwargs": [1]}, "env_kwargs must be a mapping"),
        (
            {"reference": "dfs", "samples": 10, "reference_weights": {"arm_weight": 2.0}},
            "reference_weights is for reference 'cg' only, not 'dfs'",
        ),
    ],
)
def test_bad_traverse_settings_are_refused_by_name(value, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        imitation.check_pretrain("HighSpeedTraverse-v0", value)
    imitation.check_pretrain("HighSpeedTraverse-v0", {"reference": "dfs", "samples": 10, "replan_every": 0})


def test_without_noise_the_dfs_labels_are_the_plans_replay_episode_for_episode():
    """No noise and no replanning: the collection drives each env exactly as the evaluated
    ``dfs`` policy does, so its labels are that policy's actions and its episodes the plan's."""
    options = imitation.settings({"reference": "dfs", "samples": 400, "envs": 2, "noise": 0.0})
    obs, labels = imitation.collect("HighSpeedTraverse-v0", TRAVERSE_KWARGS, options, 3, None)
    assert obs.shape == (400, gym.make(TRAVERSE_ID).observation_space.shape[0]) and labels.shape == (400, 1)
    env = gym.make(TRAVERSE_ID, **TRAVERSE_KWARGS)
    observation, _ = env.reset(seed=3 + imitation.COLLECT_SEED_OFFSET)
    plan = DFSReplayPolicy.plan_for(env)
    replayed = []
    for _ in range(200):  # env 0's steps are every other sample
        action, _ = plan.predict(observation)
        replayed.append((observation, action))
        observation, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            break
    n = len(replayed)
    np.testing.assert_array_equal(obs[0 : 2 * n : 2], np.array([o for o, _ in replayed]))
    np.testing.assert_array_equal(labels[0 : 2 * n : 2], np.array([a for _, a in replayed]))


def test_dagger_labels_the_states_its_driver_reaches_with_the_plans_actions():
    """With a driver, the car goes where the driver takes it (here half throttle, without
    noise) and each label is the episode's plan's action in the state reached."""
    options = imitation.settings({"reference": "dfs", "samples": 60, "envs": 1, "noise": 0.0})
    half = np.full(1, 0.5, np.float32)
    obs, labels = imitation._collect_planned("HighSpeedTraverse-v0", TRAVERSE_KWARGS, options, 4, lambda o: half)
    env = gym.make(TRAVERSE_ID, **TRAVERSE_KWARGS)
    observation, _ = env.reset(seed=4 + imitation.COLLECT_SEED_OFFSET)
    plan = DFSReplayPolicy.plan_for(env)
    for k in range(60):
        np.testing.assert_array_equal(obs[k], observation)
        np.testing.assert_array_equal(labels[k], plan.predict(observation)[0])
        observation, *_ = env.step(half)
    assert (labels != half).all()  # the plan drives at full throttle here


def test_a_run_with_dagger_records_its_rounds_and_collects_on_its_own_env_kwargs(tmp_path, monkeypatch):
    seen = []
    collect_planned = imitation._collect_planned

    def spy(env_id, env_kwargs, *args, **kwargs):
        seen.append(env_kwargs)
        return collect_planned(env_id, env_kwargs, *args, **kwargs)

    monkeypatch.setattr(imitation, "_collect_planned", spy)
    config = tmp_path / "ppo.yml"
    data = yaml.safe_load(training.default_config_path().read_text())
    pretrain = {"reference": "dfs", "samples": 300, "envs": 4, "epochs": 2, "dagger": 2, "replan_every": 50}
    pretrain["env_kwargs"] = {"terrain": "features", "difficulty": [0.0, 0.5]}
    data["rtg"]["HighSpeedTraverse-v0"]["pretrain"] = pretrain
    data["rtg"]["HighSpeedTraverse-v0"]["env_kwargs"] = TRAVERSE_KWARGS
    config.write_text(yaml.safe_dump(data))
    argv = ["train", "HighSpeedTraverse-v0", "--timesteps", "512", "--n-envs", "2", "--out", str(tmp_path / "runs")]
    assert main([*argv, "--config", str(config)]) == 0
    (run_dir,) = (tmp_path / "runs").iterdir()
    record = json.loads((run_dir / "run.json").read_text())["pretrain"]
    assert record["reference"] == "dfs" and record["samples"] == 900 and record["dagger"] == 2
    assert seen == [{**TRAVERSE_KWARGS, **pretrain["env_kwargs"]}] * 3


def test_a_plan_from_here_continues_a_noisy_episode_and_at_the_start_is_the_episodes_plan():
    env = gym.make(TRAVERSE_ID, **TRAVERSE_KWARGS)
    observation, _ = env.reset(seed=5)
    np.testing.assert_array_equal(DFSReplayPolicy.plan_from_here(env).torques, DFSReplayPolicy.plan_for(env).torques)
    rng = np.random.default_rng(0)
    plan = DFSReplayPolicy.plan_for(env)
    for _ in range(40):  # pushed off the plan by noise on its torque
        action, _ = plan.predict(observation)
        observation, *_ = env.step(np.clip(action + 0.5 * rng.standard_normal(1), -1, 1).astype(np.float32))
    x = float(goal_x(env) - observation[OBS_GOAL_DISTANCE])
    replan = DFSReplayPolicy.plan_from_here(env)
    assert replan.boundaries[0] == pytest.approx(x, abs=1e-5)
    assert np.diff(replan.boundaries).max() == pytest.approx(goal_x(env) / 600, rel=0.01)
    terminated = truncated = False
    while not (terminated or truncated):
        action, _ = replan.predict(observation)
        observation, _, terminated, truncated, info = env.step(action)
    assert info["success"], info


def test_plan_from_here_refuses_an_env_that_was_never_reset():
    with pytest.raises(ValueError, match="needs an env that has been reset"):
        DFSReplayPolicy.plan_from_here(gym.make(TRAVERSE_ID))


def test_the_dfs_clone_acts_as_dfs_on_fresh_states():
    config = training.load_config("HighSpeedTraverse-v0")
    options = imitation.settings({"reference": "dfs", "samples": 4000, "envs": 8, "epochs": 20, "replan_every": 25})
    obs, labels = imitation.collect("HighSpeedTraverse-v0", TRAVERSE_KWARGS, options, 0, None)
    assert np.abs(labels).max() <= 1.0 and np.isfinite(obs).all()
    venv = training._wrap_normalize(
        training.make_vec_env("HighSpeedTraverse-v0", 2, 0, TRAVERSE_KWARGS), config, training=True
    )
    model = training.build_model(config, venv, 0)
    losses = imitation.clone(model, obs, labels, options, 0)
    assert losses[-1] < 0.5 * losses[0]
    fresh, want = imitation.collect("HighSpeedTraverse-v0", TRAVERSE_KWARGS, {**options, "samples": 1000}, 99, None)
    got, _ = model.predict(venv.normalize_obs(fresh), deterministic=True)
    assert np.mean((got - want) ** 2) < 0.5 * np.mean((want - want.mean(axis=0)) ** 2)


def test_balance_weighs_each_torque_bin_alike_at_1_and_every_state_alike_at_0():
    labels = np.array([[1.0]] * 90 + [[0.95]] * 6 + [[-0.5]] * 3 + [[-1.0]], dtype=np.float32)
    np.testing.assert_array_equal(imitation.label_weights(labels, 0.0), np.ones(100))
    weights = imitation.label_weights(labels, 1.0)
    assert weights.mean() == pytest.approx(1.0)
    # 1.0 and 0.95 share the top bin; -0.5 and -1.0 are bins of their own: three bins, a third each.
    per_bin = [weights[:96].sum(), weights[96:99].sum(), weights[99:].sum()]
    np.testing.assert_allclose(per_bin, [100 / 3] * 3)
    half = imitation.label_weights(labels, 0.5)
    assert half[99] / half[0] == pytest.approx(np.sqrt(96))
    # A bin of under 1 % of the states counts as 1 %: 1 state in 1,000 weighs as 10 would.
    rare = imitation.label_weights(np.array([[1.0]] * 999 + [[-1.0]]), 1.0)
    assert rare[-1] / rare[0] == pytest.approx(999 / 10)
    # Per wheel, the bin is the mean of the two torques.
    two = imitation.label_weights(np.array([[1.0, -1.0], [0.0, 0.0], [1.0, 1.0]]), 1.0)
    assert two[0] == two[1] and two[2] == pytest.approx(2 * two[0])


def fits_of_one_state(braking_share: float, seed: int, settings: list[dict]) -> tuple[list[float], float]:
    """One observation taught full braking in ``braking_share`` of 2,000 states and full torque
    in the rest, fitted with each of ``settings``: the clone's mean action there for each, and
    the share of braking drawn."""
    config = training.load_config("HighSpeedTraverse-v0")
    venv = training._wrap_normalize(
        training.make_vec_env("HighSpeedTraverse-v0", 1, 0, TRAVERSE_KWARGS), config, training=True
    )
    rng = np.random.default_rng(seed)
    obs = np.tile(rng.normal(size=venv.observation_space.shape).astype(np.float32), (2000, 1))
    labels = np.where(rng.random((2000, 1)) < braking_share, -1.0, 1.0).astype(np.float32)
    fits = []
    for setting in settings:
        model = training.build_model(config, venv, 0)
        options = imitation.settings({"reference": "dfs", "samples": 2000, "epochs": 30, **setting})
        imitation.clone(model, obs, labels, options, 0)
        got, _ = model.predict(venv.normalize_obs(obs[:200]), deterministic=True)
        fits.append(float(np.mean(got)))
    return fits, float((labels < 0).mean())


def test_with_balance_a_rare_torque_in_the_same_state_pulls_the_fit_to_the_bins_mean():
    # Full torque 95 times in 100 and full braking 5 times: the plain fit is their mean, 0.9;
    # at balance 1 the two torques weigh alike and the fit is near 0.
    (plain, balanced), share = fits_of_one_state(0.05, 0, [{"balance": 0.0}, {"balance": 1.0}])
    assert plain == pytest.approx(1 - 2 * share, abs=0.1)
    assert abs(balanced) < 0.2, balanced


def test_with_l1_a_state_taught_two_torques_is_fitted_to_the_likelier_not_their_mean():
    # Full torque 70 times in 100 and full braking 30 times: squared error fits their mean,
    # 0.4, a torque neither drives; absolute error their median, 1.
    (squared, absolute), share = fits_of_one_state(0.3, 1, [{"loss": "mse"}, {"loss": "l1"}])
    assert squared == pytest.approx(1 - 2 * share, abs=0.1)
    assert absolute > 0.95, absolute


def test_moves_invert_targets_within_a_rate_step():
    env = gym.make(ENV_ID)
    obs, _ = env.reset(seed=2)
    delta_map = DeltaMap.from_env(env)
    moves = np.random.default_rng(0).uniform(-1.0, 1.0, (50, 5)).astype(np.float32)
    moves[:, 3] = np.minimum(moves[:, 3], 0.0)  # the arm shoulder starts 12 deg under its upper limit
    back = delta_map.moves(obs, delta_map.targets(obs, moves))
    np.testing.assert_allclose(back, moves, atol=1e-5)


def test_the_labels_are_cgs_moves_and_the_clone_acts_as_cg_on_fresh_states():
    config = training.load_config("SRRReconfig-v0")
    assert config.env_wrapper == JOINT_DELTA_WRAPPER
    options = imitation.settings({"reference": "cg", "samples": 6000, "envs": 32, "epochs": 15})
    obs, labels = imitation.collect("SRRReconfig-v0", {}, options, 0, JOINT_DELTA_WRAPPER)
    assert obs.shape == (6000, 31) and labels.shape == (6000, 5) and np.abs(labels).max() <= 1.0
    env = gym.make(ENV_ID)
    cg, delta_map = CGReconfigPolicy.from_env(env), DeltaMap.from_env(env)
    np.testing.assert_allclose(labels[:32], delta_map.moves(obs[:32], cg.predict(obs[:32])[0]), atol=1e-6)

    venv = training._wrap_normalize(
        training.make_vec_env("SRRReconfig-v0", 2, 0, {}, env_wrapper=JOINT_DELTA_WRAPPER), config, training=True
    )
    model = training.build_model(config, venv, 0)
    losses = imitation.clone(model, obs, labels, options, 0)
    assert losses[-1] < 0.2 * losses[0]
    # Fresh states (other seeds): the clone's moves explain most of CG's variance.
    fresh, want = imitation.collect("SRRReconfig-v0", {}, {**options, "samples": 2000}, 99, JOINT_DELTA_WRAPPER)
    got, _ = model.predict(venv.normalize_obs(fresh), deterministic=True)
    residual = np.mean((got - want) ** 2) / np.mean((want - want.mean(axis=0)) ** 2)
    assert residual < 0.3, residual


TEACHER_WEIGHTS = {"shoulder_weight": 8.0, "arm_weight": 1.5}


def test_with_reference_weights_the_labels_are_the_reweighted_cgs_moves_and_the_env_keeps_its_own():
    options = imitation.settings({"reference": "cg", "samples": 640, "envs": 32, "reference_weights": TEACHER_WEIGHTS})
    obs, labels = imitation.collect("SRRReconfig-v0", {}, options, 0, JOINT_DELTA_WRAPPER)
    env = gym.make(ENV_ID)
    base = env.unwrapped
    delta_map = DeltaMap.from_env(env)
    teacher = CGReconfigPolicy.from_env(env, dataclasses.replace(base.params, **TEACHER_WEIGHTS))
    np.testing.assert_allclose(labels[:32], delta_map.moves(obs[:32], teacher.predict(obs[:32])[0]), atol=1e-6)
    cg_moves = delta_map.moves(obs, CGReconfigPolicy.from_env(env).predict(obs)[0])
    assert np.abs(labels - cg_moves).max() > 0.05, "the weights must change what the teacher does"
    assert base.params.shoulder_weight == 10.0 and base.params.arm_weight == 1.0


def test_a_teacher_that_prices_shoulder_clearance_lower_holds_more_margin_than_cg():
    # Eq 12 trades each joint's distance from its nominal pose against the stability angles:
    # with the shoulders' price lowered the optimum leans further into the slope, so the
    # minimum stability angle, which the price does not enter, rises on every terrain.
    from rough_terrain_gym.agents.evaluation import run_episode

    env = gym.make(ENV_ID, reconfigure="both")
    cg = CGReconfigPolicy.from_env(env)
    teacher = imitation.reference_policy({"reference": "cg", "reference_weights": {"shoulder_weight": 5.0}}, env)
    for seed in (1000, 1001, 1002):
        ours, theirs = run_episode(env, teacher, seed), run_episode(env, cg, seed)
        assert np.mean(ours.min_stability_deg) > np.mean(theirs.min_stability_deg) + 0.1


def test_reference_weights_key_their_own_collection_and_leave_the_others_keys_as_they_were():
    options = imitation.settings({"reference": "cg", "samples": 5})
    plain = imitation.collection_key(ENV_ID, {}, options, 0, None)
    weighted = imitation.collection_key(ENV_ID, {}, {**options, "reference_weights": TEACHER_WEIGHTS}, 0, None)
    other = imitation.collection_key(ENV_ID, {}, {**options, "reference_weights": {"arm_weight": 2.0}}, 0, None)
    assert len({plain, weighted, other}) == 3
    # The payload of a collection without weights names none, as it did before the option.
    from importlib.metadata import version

    payload = {
        "env_id": ENV_ID,
        "env_kwargs": {},
        "options": {key: options.get(key) for key in imitation.COLLECTION_KEYS},
        "seed": 0,
        "env_wrapper": None,
        "version": version("rough-terrain-gym"),
    }
    assert plain == hashlib.sha256(json.dumps(payload, sort_keys=True, default=repr).encode()).hexdigest()


def test_a_run_with_pretraining_records_it(tmp_path):
    config = tmp_path / "ppo.yml"
    data = yaml.safe_load(training.default_config_path().read_text())
    data["rtg"]["SRRReconfig-v0"]["pretrain"].update(samples=512, envs=16, epochs=2)
    config.write_text(yaml.safe_dump(data))
    argv = ["train", "SRRReconfig-v0", "--timesteps", "512", "--n-envs", "2", "--out", str(tmp_path / "runs")]
    assert main([*argv, "--config", str(config)]) == 0
    (run_dir,) = (tmp_path / "runs").iterdir()
    record = json.loads((run_dir / "run.json").read_text())
    assert record["pretrain"]["reference"] == "cg" and record["pretrain"]["samples"] == 512
    assert record["status"] == "finished"
    assert record["pretrain"]["reference_weights"] == {"shoulder_weight": 8.0, "arm_weight": 1.5}, "the shipped teacher"


def test_a_run_cut_short_while_cloning_clones_when_resumed(tmp_path, monkeypatch):
    """The cut session saves its step-0 model all the same: the resumed run must not go on
    from those uncloned weights as if they were the recipe's."""
    config = tmp_path / "ppo.yml"
    data = yaml.safe_load(training.default_config_path().read_text())
    data["rtg"]["SRRReconfig-v0"]["pretrain"] = {"reference": "cg", "samples": 256, "envs": 8, "epochs": 1}
    config.write_text(yaml.safe_dump(data))
    real, calls = imitation.pretrain, []

    def cut(*args):
        calls.append(args)
        raise KeyboardInterrupt

    monkeypatch.setattr(imitation, "pretrain", cut)
    argv = ["train", "SRRReconfig-v0", "--timesteps", "256", "--n-envs", "2", "--out", str(tmp_path / "runs")]
    assert main([*argv, "--config", str(config)]) == 130
    (run_dir,) = (tmp_path / "runs").iterdir()
    record = json.loads((run_dir / "run.json").read_text())
    assert calls and record["status"] == "interrupted" and "pretrain" not in record
    assert (run_dir / "model.zip").exists()

    monkeypatch.setattr(imitation, "pretrain", lambda *args: calls.append(args) or real(*args))
    calls.clear()
    assert main(["train", "SRRReconfig-v0", "--resume", str(run_dir)]) == 0
    record = json.loads((run_dir / "run.json").read_text())
    assert len(calls) == 1 and record["pretrain"]["samples"] == 256 and record["status"] == "finished"


def test_a_run_past_step_0_without_its_cloning_is_refused(tmp_path):
    (tmp_path / "run.json").write_text(json.dumps({"sessions": [], "num_timesteps": 512}))
    config = training.load_config("SRRReconfig-v0")
    with pytest.raises(ValueError, match="at step 512 but its run.json records no pretraining"):
        training._pretrain_once(None, config, 0, tmp_path, 512)


def test_inside_shared_collections_a_collection_alike_is_loaded_and_any_other_collected(tmp_path, monkeypatch):
    collected = []

    def fresh(env_id, env_kwargs, options, seed, env_wrapper):
        collected.append((seed, options["noise"]))
        rng = np.random.default_rng([seed, len(collected)])
        return rng.normal(size=(5, 3)).astype(np.float32), rng.normal(size=(5, 1)).astype(np.float32)

    monkeypatch.setattr(imitation, "_collect_fresh", fresh)
    options = imitation.settings({"reference": "dfs", "samples": 5})
    args = (TRAVERSE_ID, TRAVERSE_KWARGS)
    with imitation.shared_collections(tmp_path / "shared"):
        first = imitation.collect(*args, options, 0, None)
        # Settings of the fit alone, as another variant of a sweep has: the same collection.
        refit = imitation.settings({**options, "epochs": 3, "balance": 0.5, "loss": "l1"})
        again = imitation.collect(*args, refit, 0, None)
        assert len(collected) == 1
        np.testing.assert_array_equal(first[0], again[0])
        np.testing.assert_array_equal(first[1], again[1])
        imitation.collect(*args, options, 1, None)
        imitation.collect(*args, {**options, "noise": 0.1}, 0, None)
        imitation.collect(TRAVERSE_ID, {**TRAVERSE_KWARGS, "lookahead_m": 20}, options, 0, None)
        assert len(collected) == 4
    assert sorted(p.suffix for p in (tmp_path / "shared").iterdir()) == [".npz"] * 4  # no partial file left
    imitation.collect(*args, options, 0, None)
    assert len(collected) == 5, "outside the context every collect collects"


# ---------------------------------------------------------------------- the clone as an anchor


def _srr_model_and_cg_data(samples: int = 2000):
    config = training.load_config("SRRReconfig-v0")
    options = imitation.settings({"reference": "cg", "samples": samples, "envs": 16})
    obs, labels = imitation.collect("SRRReconfig-v0", {}, options, 0, JOINT_DELTA_WRAPPER)
    venv = training._wrap_normalize(
        training.make_vec_env("SRRReconfig-v0", 2, 0, {}, env_wrapper=JOINT_DELTA_WRAPPER), config, training=True
    )
    venv.obs_rms.mean, venv.obs_rms.var = obs.mean(axis=0), obs.var(axis=0)
    return training.build_model(config, venv, 0), obs, labels


def _clone_error(model, obs, labels) -> float:
    got, _ = model.predict(model.get_vec_normalize_env().normalize_obs(obs), deterministic=True)
    return float(np.mean((got - labels) ** 2))


def test_the_anchor_fits_the_reference_before_a_rollout_past_the_warm_up_at_a_falling_rate():
    model, obs, labels = _srr_model_and_cg_data()
    options = {"reference": "cg", "anchor_steps": 40, "anchor_learning_rate": 1e-3, "critic_warmup": 1000}
    anchor = imitation.clone_anchor(model, obs, labels, options, 0, total=10_000)
    model.set_logger(Logger(folder=None, output_formats=[]))
    anchor.init_callback(model)
    anchor.on_training_start({}, {})
    weights = [p.detach().clone() for p in model.policy.parameters()]
    for held in (0, 1000, 10_000):  # at the start, within the warm-up, at the end: nothing
        model.num_timesteps = held
        anchor.on_rollout_start()
        assert all(torch.equal(a, b.detach()) for a, b in zip(weights, model.policy.parameters()))
    before = _clone_error(model, obs, labels)
    model.num_timesteps = 2500
    anchor.on_rollout_start()
    assert anchor.optimizer.param_groups[0]["lr"] == pytest.approx(1e-3 * 0.75)
    assert _clone_error(model, obs, labels) < 0.7 * before
    # It moves the actor alone: the critic and PPO's exploration are the learner's.
    changed = {n for (n, p), w in zip(model.policy.named_parameters(), weights) if not torch.equal(p.detach(), w)}
    assert changed and all(n.startswith(("mlp_extractor.policy_net", "action_net")) for n in changed), changed


def test_an_anchor_until_a_step_falls_to_zero_there_and_leaves_the_rest_of_the_run_alone():
    model, obs, labels = _srr_model_and_cg_data(500)
    options = {"reference": "cg", "anchor_steps": 5, "anchor_learning_rate": 1e-3, "anchor_until": 4000}
    anchor = imitation.clone_anchor(model, obs, labels, options, 0, total=10_000)
    model.set_logger(Logger(folder=None, output_formats=[]))
    anchor.init_callback(model)
    anchor.on_training_start({}, {})
    model.num_timesteps = 1000
    anchor.on_rollout_start()
    assert anchor.optimizer.param_groups[0]["lr"] == pytest.approx(1e-3 * 0.75)  # of the 4,000 steps, not 10,000
    weights = [p.detach().clone() for p in model.policy.parameters()]
    for after in (4000, 6000):
        model.num_timesteps = after
        anchor.on_rollout_start()
        assert all(torch.equal(a, b.detach()) for a, b in zip(weights, model.policy.parameters()))


def test_a_run_with_an_anchor_logs_its_loss_and_a_resumed_one_collects_its_data_again(tmp_path, monkeypatch):
    config = tmp_path / "ppo.yml"
    data = yaml.safe_load(training.default_config_path().read_text())
    pretrain = {"reference": "cg", "samples": 256, "envs": 8, "epochs": 1, "anchor_steps": 5}
    data["rtg"]["SRRReconfig-v0"]["pretrain"] = pretrain
    config.write_text(yaml.safe_dump(data))
    collections = []
    real = imitation.collect
    monkeypatch.setattr(imitation, "collect", lambda *args: collections.append(args[3]) or real(*args))
    argv = ["train", "SRRReconfig-v0", "--n-envs", "2", "--out", str(tmp_path / "runs"), "--config", str(config)]
    assert main([*argv, "--timesteps", "1536"]) == 0
    assert collections == [0]  # the clone's collection is the anchor's: collected once
    (run_dir,) = (tmp_path / "runs").iterdir()
    progress = (run_dir / "progress.csv").read_text().splitlines()
    column = progress[0].split(",").index("train/anchor_loss")
    assert any(line.split(",")[column] for line in progress[1:])
    assert main(["train", "SRRReconfig-v0", "--resume", str(run_dir), "--timesteps", "2560"]) == 0
    assert collections == [0, 0]
