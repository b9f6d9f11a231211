"""The oracle: a receding-horizon search on the env's own copies, replayable bit for bit."""

import gymnasium as gym
import numpy as np
import pytest

from rough_terrain_gym import envs  # noqa: F401  (registers the ids)
from rough_terrain_gym.agents.evaluation import make_policy, run_episode
from rough_terrain_gym.planners.oracle import ReplayActions, SRROracle, SRRSequenceOracle, TraverseOracle

QUICK = {"samples": 8, "iterations": 2, "elites": 3, "horizon_blocks": 4}
"""A small search: enough for the properties, seconds per episode."""


def replay(env_id, actions, seed, **kwargs):
    env = gym.make(env_id, **kwargs)
    result = run_episode(env, ReplayActions(actions), seed)
    env.close()
    return result


def test_a_traverse_oracle_trajectory_replays_bit_for_bit_and_leaves_the_env_alone():
    env = gym.make("HighSpeedTraverse-v0", terrain="two_ramps")
    env.reset(seed=3)
    before = env.unwrapped.sim.get_state()
    found = TraverseOracle(seed=1, **QUICK).solve(env)
    assert np.array_equal(env.unwrapped.sim.get_state(), before)  # planned on copies only
    assert found.success and found.rollouts > 0
    again = replay("HighSpeedTraverse-v0", found.actions, 3, terrain="two_ramps")
    assert again.success and again.duration_s == found.time_s and again.episode_return == found.episode_return
    assert again.length == len(found.actions)
    same = TraverseOracle(seed=1, **QUICK).solve(env)
    assert same.actions == found.actions  # deterministic for a seed


def test_where_full_throttle_is_safe_the_oracle_finds_full_throttle():
    env = gym.make("HighSpeedTraverse-v0", terrain="flat:60")
    env.reset(seed=0)
    throttle = run_episode(gym.make("HighSpeedTraverse-v0", terrain="flat:60"), make_policy("full_throttle", env), 0)
    assert throttle.success
    env.reset(seed=0)
    found = TraverseOracle(seed=0, **QUICK).solve(env)
    assert found.success and found.time_s == throttle.duration_s
    assert all(a == [1.0] for a in found.actions)


def test_after_a_failure_the_oracle_rewinds_finds_a_way_and_still_replays_bit_for_bit():
    """A 3 m ledge that full throttle and the DFS plan both fail: a short horizon drives into it;
    rewinding and searching again with a longer horizon finds a way down, and what it ends with
    replays exactly, rewinds and all."""
    xs = np.concatenate([np.arange(0.0, 30.0, 0.5), [30.5, 31.0], np.arange(31.5, 80.0, 0.5)])
    spec = {"x": xs.tolist(), "y": np.where(xs <= 30.0, 3.0, 0.0).tolist()}
    env = gym.make("HighSpeedTraverse-v0", terrain=spec)
    for reference in ("full_throttle", "dfs"):
        assert not run_episode(env, make_policy(reference, env), 0).success
    env.reset(seed=0)
    settings = {"samples": 8, "iterations": 2, "elites": 3, "horizon_blocks": 2}
    once = TraverseOracle(seed=0, retries=0, **settings).solve(env)
    patient = TraverseOracle(seed=0, retries=2, rewind_blocks=4, **settings).solve(env)
    assert not once.success and patient.success
    again = replay("HighSpeedTraverse-v0", patient.actions, 0, terrain=spec)
    assert again.success and again.duration_s == patient.time_s and again.episode_return == patient.episode_return


def test_with_cg_as_a_candidate_the_srr_search_confirms_cg_is_the_per_step_optimum():
    env = gym.make("SRRReconfig-v0", terrain="random:1000017:0.7")
    cg = run_episode(env, make_policy("cg", env), 0)
    env.reset(seed=0)
    guided = SRROracle(samples=8, iterations=2, elites=3).solve(env, max_steps=cg.length, guide=make_policy("cg", env))
    env.reset(seed=0)
    blind = SRROracle(samples=8, iterations=2, elites=3).solve(env, max_steps=cg.length)
    # Sampling finds nothing worth more than a rounding step over CG's choice, and alone it
    # does worse: CG's is the per-step optimum.
    assert cg.episode_return <= guided.episode_return <= cg.episode_return * 1.001
    assert blind.episode_return < cg.episode_return
    again = replay("SRRReconfig-v0", guided.actions, 0, terrain="random:1000017:0.7")
    assert again.episode_return == guided.episode_return


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"samples": 1}, "samples"),
        ({"elites": 50}, "elites"),
        ({"block_steps": 0}, "block_steps"),
        ({"seed": -1}, "seed"),
    ],
)
def test_bad_settings_are_refused_naming_them(kwargs, name):
    with pytest.raises(ValueError, match=name):
        TraverseOracle(**kwargs)


def test_the_sequence_search_replays_and_with_cg_as_a_candidate_does_not_fall_below_it():
    """On a short stretch of a default terrain (where CG is the per-step optimum) the sequence
    search, with CG's own rollout among its candidates, returns at least what CG does less a
    rounding step, and its actions replay to the return it reports."""
    env = gym.make("SRRReconfig-v0", terrain="random:1000017:0.7")
    steps = 12
    env.reset(seed=0)
    cg_policy = make_policy("cg", env)
    cg_return = 0.0
    for _ in range(steps):
        obs, reward, terminated, _t, _i = env.step(cg_policy.predict(env.unwrapped.observation())[0])
        cg_return += reward
    env.reset(seed=0)
    oracle = SRRSequenceOracle(samples=6, iterations=2, elites=2, horizon=3)
    plan = oracle.solve(env, max_steps=steps, guide=make_policy("cg", env))
    assert plan.steps == steps and plan.success and plan.rollouts == steps * (2 + 2 * 6)
    assert plan.episode_return >= cg_return - 1e-3 * abs(cg_return)
    env.reset(seed=0)
    again = sum(env.step(np.asarray(a, dtype=np.float32))[1] for a in plan.actions)
    assert again == pytest.approx(plan.episode_return, rel=1e-12)


@pytest.mark.parametrize("kwargs, name", [({"horizon": 0}, "horizon"), ({"elites": 9, "samples": 8}, "elites")])
def test_bad_sequence_search_settings_are_refused_naming_them(kwargs, name):
    with pytest.raises(ValueError, match=name):
        SRRSequenceOracle(**kwargs)
