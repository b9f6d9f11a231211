"""The Gymnasium contract of every registered id: step types and bounds, determinism, and the reward's terms.

These run through ``gymnasium.make``, so the registered ``TimeLimit`` (and Gymnasium's passive
checker) is part of what is tested: that is what a training library sees.
"""

import contextlib
import itertools
import math

import gymnasium as gym
import numpy as np
import pytest

from rough_terrain_gym import envs

ROLLOUT_SEEDS = range(20)
"""Even seeds act with ``action_space.sample()``, odd seeds with the box's corners."""
CORNER_HOLDS = (1, 3, 10, 40)
"""Steps each corner is held: 1 switches every step (the harshest jerk), 40 saturates for seconds."""
DETERMINISM_STEPS = 500
DIRTY_STEPS = 37
"""Steps taken before the re-seeding reset: a prime, so it lines up with no episode or window length."""
COMPARE_STEPS = 20

# The first variant of each id (the defaults), plus the traverse on held-out random profiles: its
# default is one fixed hill, so without it 20 seeds would only vary the start noise.
ROLLOUT_CASES = [(env_id, envs.VARIANTS[env_id][0]) for env_id in envs.ENV_IDS] + [
    ("HighSpeedTraverse-v0", {"terrain": "rough", "terrain_split": "test"})
]
ALL_VARIANTS = [(env_id, kwargs) for env_id in envs.ENV_IDS for kwargs in envs.VARIANTS[env_id]]


def _case_id(case):
    env_id, kwargs = case
    return f"{env_id}-{kwargs}" if kwargs else env_id


def _make(env_id, kwargs):
    """A registered env that is closed when the ``with`` block ends, even on a failed assertion."""
    return contextlib.closing(gym.make(env_id, **kwargs))


def _corners(space):
    """The box's corners: all high, all low, then every mixed-sign one (none for a 1-D box)."""
    high, low = space.high.astype(np.float32), space.low.astype(np.float32)
    mixed = [
        np.where(np.array(signs) > 0, high, low).astype(np.float32)
        for signs in itertools.product((1, -1), repeat=space.shape[0])
        if len(set(signs)) > 1
    ]
    return [high, low, *mixed]


def _episode_actions(env, seed):
    """An endless stream of actions for the episode of ``seed``: random for even seeds, corners for odd ones."""
    if seed % 2 == 0:
        env.action_space.seed(seed)  # reproducible: a failure names its seed and replays
        while True:
            yield env.action_space.sample()
    corners = _corners(env.action_space)
    hold = CORNER_HOLDS[(seed // 2) % len(CORNER_HOLDS)]
    for k in itertools.count():
        yield corners[(k // hold) % len(corners)].copy()


def _check_observation(env, obs, where):
    assert isinstance(obs, np.ndarray), f"{where}: observation is a {type(obs).__name__}"
    assert obs.dtype == np.float32, f"{where}: observation dtype {obs.dtype}"
    assert obs.shape == env.observation_space.shape, f"{where}: observation shape {obs.shape}"
    assert np.all(np.isfinite(obs)), f"{where}: non-finite observation entries {np.flatnonzero(~np.isfinite(obs))}"
    if not env.observation_space.contains(obs):
        space = env.observation_space
        outside = np.flatnonzero((obs < space.low) | (obs > space.high))
        raise AssertionError(f"{where}: observation outside the space at {outside}: {obs[outside]}")


@pytest.mark.parametrize("case", ROLLOUT_CASES, ids=_case_id)
def test_every_step_of_full_episodes_keeps_the_step_contract(case):
    env_id, kwargs = case
    with _make(env_id, kwargs) as env:
        max_steps = env.spec.max_episode_steps
        assert max_steps and max_steps > 0, "the registry must bound every episode"
        for seed in ROLLOUT_SEEDS:
            obs, info = env.reset(seed=seed)
            _check_observation(env, obs, f"seed {seed}, reset")
            assert isinstance(info, dict)
            actions = _episode_actions(env, seed)
            for t in range(1, max_steps + 1):
                where = f"seed {seed}, step {t}"
                obs, reward, terminated, truncated, info = env.step(next(actions))
                _check_observation(env, obs, where)
                # Exactly float and bool, not numpy scalars: loggers and JSON writers choke on those.
                assert type(reward) is float, f"{where}: reward is a {type(reward).__name__}"
                assert math.isfinite(reward), f"{where}: reward {reward}"
                assert type(terminated) is bool, f"{where}: terminated is a {type(terminated).__name__}"
                assert type(truncated) is bool, f"{where}: truncated is a {type(truncated).__name__}"
                # The envs never truncate themselves: only the registered time limit does, on its last
                # step (where Gymnasium's TimeLimit also reports truncated beside a real ending)...
                assert truncated == (t == max_steps), f"{where}: truncated={truncated}"
                if truncated and not terminated:
                    # ...and a failure must terminate, never hide behind a truncation.
                    assert info.get("failure") is None, f"{where}: truncated with failure {info.get('failure')!r}"
                if terminated or truncated:
                    break
            else:
                raise AssertionError(f"seed {seed}: {max_steps} steps without terminated or truncated")


def _rollout(env, seed, actions):
    """Every step's (obs, reward, terminated, truncated, failure) over ``actions``, resetting unseeded at an end."""
    obs, _ = env.reset(seed=seed)
    out = [(obs, None, False, False, None)]
    for a in actions:
        obs, reward, terminated, truncated, info = env.step(a)
        out.append((obs, reward, terminated, truncated, info.get("failure")))
        if terminated or truncated:
            obs, _ = env.reset()  # unseeded: the continuation must come from the env's own generator
            out.append((obs, None, False, False, None))
    return out


@pytest.mark.parametrize("case", ROLLOUT_CASES, ids=_case_id)
def test_two_instances_with_one_seed_and_one_action_sequence_agree_bit_for_bit(case):
    env_id, kwargs = case
    with _make(env_id, kwargs) as env_a, _make(env_id, kwargs) as env_b:
        rng = np.random.default_rng(1234)
        shape = env_a.action_space.shape
        actions = rng.uniform(-1.0, 1.0, size=(DETERMINISM_STEPS, *shape)).astype(np.float32)
        run_a = _rollout(env_a, 7, actions)
        run_b = _rollout(env_b, 7, actions)
    assert len(run_a) == len(run_b)
    ends = 0
    for i, (a, b) in enumerate(zip(run_a, run_b)):
        assert np.array_equal(a[0], b[0]), f"record {i}: observations differ at {np.flatnonzero(a[0] != b[0])}"
        assert a[1] == b[1], f"record {i}: rewards {a[1]!r} != {b[1]!r}"
        assert a[2:] == b[2:], f"record {i}: (terminated, truncated, failure) {a[2:]} != {b[2:]}"
        ends += a[2] or a[3]
    # Without an episode end the unseeded resets above would go untested.
    assert ends >= 1


@pytest.mark.parametrize("case", ROLLOUT_CASES, ids=_case_id)
def test_different_seeds_start_from_different_observations(case):
    env_id, kwargs = case
    with _make(env_id, kwargs) as env:
        starts = {env.reset(seed=seed)[0].tobytes() for seed in range(10)}
    # Every start is noisy (joint or suspension noise), so ten seeds must give ten starts.
    assert len(starts) == 10


@pytest.mark.parametrize("case", ALL_VARIANTS, ids=_case_id)
def test_reseeding_a_used_env_matches_a_fresh_env_bit_for_bit(case):
    env_id, kwargs = case
    rng = np.random.default_rng(99)
    with _make(env_id, kwargs) as used, _make(env_id, kwargs) as fresh:
        shape = used.action_space.shape
        # Dirty the used env: another seed and saturated actions leave as much state behind as they can
        # (a reused physics space, caches, stall history, the terrain) for the reset to forget.
        used.reset(seed=12345)
        for a in np.sign(rng.uniform(-1.0, 1.0, size=(DIRTY_STEPS, *shape))).astype(np.float32):
            _, _, terminated, truncated, _ = used.step(a)
            if terminated or truncated:
                used.reset()
        obs_used, info_used = used.reset(seed=5)
        obs_fresh, info_fresh = fresh.reset(seed=5)
        assert np.array_equal(obs_used, obs_fresh), f"reset differs at {np.flatnonzero(obs_used != obs_fresh)}"
        assert info_used.get("terrain") == info_fresh.get("terrain")
        for t, a in enumerate(rng.uniform(-1.0, 1.0, size=(COMPARE_STEPS, *shape)).astype(np.float32), start=1):
            obs_u, r_u, te_u, tr_u, info_u = used.step(a)
            obs_f, r_f, te_f, tr_f, info_f = fresh.step(a)
            assert np.array_equal(obs_u, obs_f), f"step {t}: observations differ at {np.flatnonzero(obs_u != obs_f)}"
            assert r_u == r_f, f"step {t}: rewards {r_u!r} != {r_f!r}"
            assert (te_u, tr_u, info_u.get("failure")) == (te_f, tr_f, info_f.get("failure")), f"step {t}"
            if te_u or tr_u:
                break


@pytest.mark.parametrize("case", ALL_VARIANTS, ids=_case_id)
def test_reward_is_the_sum_of_its_named_terms_on_every_step(case):
    env_id, kwargs = case
    with _make(env_id, kwargs) as env:
        _, info = env.reset(seed=0)
        names = sorted(k for k in info if k.startswith("reward_"))
        # Fewer than three terms would not be a breakdown worth logging; the docs name five or six.
        assert len(names) >= 3, f"reward terms in the reset info: {names}"
        steps = 0
        for seed in range(4):
            env.reset(seed=seed)
            actions = _episode_actions(env, seed)
            while True:
                _, reward, terminated, truncated, info = env.step(next(actions))
                steps += 1
                where = f"seed {seed}, step {steps}"
                step_names = sorted(k for k in info if k.startswith("reward_"))
                # The same keys on every step, so that a logger's columns never shift.
                assert step_names == names, f"{where}: reward terms {step_names} != {names}"
                terms = [info[k] for k in names]
                assert all(type(v) is float and math.isfinite(v) for v in terms), f"{where}: terms {terms}"
                assert reward == pytest.approx(sum(terms), abs=1e-9, rel=1e-12), f"{where}: {dict(zip(names, terms))}"
                if terminated or truncated:
                    break
        assert steps > 0
