"""The frozen evaluation suites: hash-checked loading, held-out terrains, exact replay, a
generator that reproduces each file byte for byte, recorded DFS feasibility, ``rtg evaluate --suite``."""

import hashlib
import json
import math

import gymnasium as gym
import pytest

from rough_terrain_gym import envs
from rough_terrain_gym.agents import suites
from rough_terrain_gym.agents.cli import main
from rough_terrain_gym.agents.suites import SUITES, load_suite, run_suite, suite_names

SRR_KEYS = {"mean_joint_change_deg", "mean_stability_deg", "episode_min_stability_deg", "tipover"}
TRAVERSE_KEYS = {"time_s", "dfs_feasible", "dfs_time_s", "time_ratio_to_dfs"}
COMMON_KEYS = {"id", "feature", "difficulty", "return", "length", "failure", "success"}


def _held_out_seed(env_id, terrain):
    """The terrain's random seed, read here independently of the suites module, or None for a
    deterministic profile."""
    if env_id == "SRRReconfig-v0":
        if isinstance(terrain, str):
            name, seed = terrain.split(":")
            assert name == "reversals" and seed.isdigit(), terrain
            return int(seed)
        assert isinstance(terrain, dict) and set(terrain) == {"seed", "difficulty"}, terrain
        return terrain["seed"]
    assert isinstance(terrain, str) and terrain != "rough", terrain
    name, *params = terrain.split(":")
    return int(params[0]) if name in ("rough", "features", "ledges") else None


@pytest.mark.parametrize("name", sorted(SUITES))
def test_every_shipped_suite_loads_with_its_hash_and_only_held_out_terrains(name):
    from rough_terrain_gym.envs.srr.terrain import TEST_SEEDS as SRR_TEST
    from rough_terrain_gym.envs.traverse.terrain import TEST_SEEDS as TRAVERSE_TEST

    suite = load_suite(name)
    assert suite.name == name and suite.version == 0
    assert suite.sha256 == SUITES[name] == hashlib.sha256(suites.suite_path(name).read_bytes()).hexdigest()
    assert suite.env in envs.ENV_IDS and suite.env in gym.registry
    assert not {"terrain", "terrain_split", "difficulty"} & set(suite.env_kwargs)
    ids = [ep.id for ep in suite.episodes]
    assert len(ids) == len(set(ids))
    test_seeds = SRR_TEST if suite.env == "SRRReconfig-v0" else TRAVERSE_TEST
    drawn = [_held_out_seed(suite.env, ep.terrain) for ep in suite.episodes]
    assert all(seed in test_seeds for seed in drawn if seed is not None)
    assert sum(seed is not None for seed in drawn) >= 20
    random = [json.dumps(ep.terrain) for ep, seed in zip(suite.episodes, drawn) if seed is not None]
    assert len(set(random)) == len(random)  # no random terrain twice
    env = suite.make_env()  # the env kwargs build the env, and every episode's terrain resets it
    try:
        for ep in suite.episodes:
            env.reset(seed=ep.seed, options=ep.reset_options())
    finally:
        env.close()


def test_suite_names_by_env():
    assert suite_names() == sorted(SUITES)
    assert sorted(SUITES) == ["srr-reversals-test-v0", "srr-test-v0", "traverse-test-v0", "traverse-val-v0"]
    assert suite_names("HighSpeedTraverse-v0") == ["traverse-test-v0", "traverse-val-v0"]
    assert suite_names("rough_terrain_gym:SRRReconfig-v0") == ["srr-reversals-test-v0", "srr-test-v0"]
    with pytest.raises(ValueError, match="unknown environment id"):
        suite_names("Nope-v0")


def test_the_validation_suite_shares_no_profile_with_the_test_suite():
    """Choosing a checkpoint on ``traverse-val-v0`` must not see a scored profile: no terrain of
    ``traverse-test-v0``'s, no library profile, and every random profile a held-out one."""
    val, test = load_suite("traverse-val-v0"), load_suite("traverse-test-v0")
    val_seeds = [_held_out_seed(val.env, ep.terrain) for ep in val.episodes]
    test_seeds = {_held_out_seed(test.env, ep.terrain) for ep in test.episodes} - {None}
    assert None not in val_seeds and not set(val_seeds) & test_seeds
    assert {ep.feature for ep in val.episodes} == {"rough", "ledges"}
    by_group = {}
    for ep in val.episodes:
        by_group.setdefault((ep.feature, ep.difficulty), []).append(ep.dfs.feasible)
    assert {group: len(v) for group, v in by_group.items()} == {
        ("rough", 0.1): 8,
        ("rough", 0.3): 8,
        ("rough", 0.5): 8,
        ("rough", 0.7): 8,
        ("ledges", 0.3): 12,
    }
    # Each group holds profiles DFS crosses, so success there tells checkpoints apart.
    assert all(any(v) for v in by_group.values())


def test_an_unknown_suite_is_refused_with_the_known_names():
    with pytest.raises(ValueError, match=r"unknown evaluation suite 'nope'.*srr-test-v0.*traverse-test-v0"):
        load_suite("nope")


def _one_byte_changed(data: bytes) -> bytes:
    at = data.index(b".", data.index(b'"return": ')) + 2  # a decimal of a recorded return
    digit = data[at : at + 1]
    assert digit.isdigit()
    return data[:at] + (b"1" if digit != b"1" else b"2") + data[at + 1 :]


@pytest.mark.parametrize("name", sorted(SUITES))
def test_a_tampered_copy_is_refused_naming_both_hashes(name, tmp_path, monkeypatch):
    tampered = _one_byte_changed(suites.suite_path(name).read_bytes())
    found = hashlib.sha256(tampered).hexdigest()
    copy = tmp_path / f"{name}.json"
    copy.write_bytes(tampered)
    message = rf"suite '{name}' does not match its SHA-256: expected {SUITES[name]}, found {found}"
    with pytest.raises(ValueError, match=message):
        load_suite(name, path=copy)
    # the packaged file is held to the hash the same way
    monkeypatch.setattr(suites, "_read_suite_bytes", lambda _name: tampered)
    with pytest.raises(ValueError, match=message):
        load_suite(name)


def _with_episode(monkeypatch, name, change):
    """Suite ``name`` with ``change(first episode)`` applied and its hash made to match: what
    validation alone refuses."""
    raw = json.loads(suites.suite_path(name).read_bytes())
    change(raw["episodes"][0])
    data = suites.suite_bytes(raw)
    monkeypatch.setattr(suites, "_read_suite_bytes", lambda _name: data)
    monkeypatch.setitem(SUITES, name, hashlib.sha256(data).hexdigest())


@pytest.mark.parametrize(
    "name, change, message",
    [
        ("traverse-test-v0", lambda ep: ep.update(terrain="rough:17:0.1"), "not a held-out TEST seed"),
        ("traverse-test-v0", lambda ep: ep.update(terrain="rough"), "library spec"),
        ("traverse-test-v0", lambda ep: ep.update(difficulty=0.9), "is not its terrain's"),
        ("traverse-test-v0", lambda ep: ep["dfs"].update(feasible=False), "a feasible episode has a time"),
        ("traverse-test-v0", lambda ep: ep.update(extra=1), "unknown keys \\['extra'\\]"),
        ("traverse-val-v0", lambda ep: ep.update(terrain="ledges:17:0.1"), "not a held-out TEST seed"),
        ("traverse-val-v0", lambda ep: ep.update(terrain="features:1500000"), "'features:SEED:DIFFICULTY'"),
        ("srr-test-v0", lambda ep: ep["terrain"].update(seed=5), "not a held-out TEST seed"),
        ("srr-test-v0", lambda ep: ep.update(terrain="random"), "SRR suite terrain"),
        ("srr-test-v0", lambda ep: ep.update(seed=-1), "seed must lie in"),
        ("srr-test-v0", lambda ep: ep.update(id=1), "id must be a string"),
    ],
)
def test_a_malformed_suite_is_refused_even_with_a_matching_hash(monkeypatch, name, change, message):
    _with_episode(monkeypatch, name, change)
    with pytest.raises(ValueError, match=message):
        load_suite(name)


def test_repeated_episode_ids_are_refused(monkeypatch):
    raw = json.loads(suites.suite_path("srr-test-v0").read_bytes())
    raw["episodes"][1]["id"] = raw["episodes"][0]["id"]
    data = suites.suite_bytes(raw)
    monkeypatch.setattr(suites, "_read_suite_bytes", lambda _name: data)
    monkeypatch.setitem(SUITES, "srr-test-v0", hashlib.sha256(data).hexdigest())
    with pytest.raises(ValueError, match="repeats episode ids"):
        load_suite("srr-test-v0")


@pytest.mark.parametrize("name", sorted(SUITES))
def test_the_fingerprint_policy_replays_every_recorded_episode_exactly(name):
    suite = load_suite(name)
    first = run_suite(suite, suite.fingerprint_policy)
    assert [r["id"] for r in first] == [ep.id for ep in suite.episodes]
    for ep, record in zip(suite.episodes, first):
        assert record["return"] == pytest.approx(ep.fingerprint_return, rel=1e-9, abs=0.0), ep.id
        assert record["length"] == ep.fingerprint_length, ep.id
        keys = COMMON_KEYS | (SRR_KEYS if suite.env == "SRRReconfig-v0" else TRAVERSE_KEYS)
        assert set(record) == keys
        assert record["difficulty"] == ep.difficulty and record["feature"] == ep.feature
    assert run_suite(name, suite.fingerprint_policy) == first  # bit-identical, by name too


def test_a_policy_object_scores_as_its_name_does():
    from rough_terrain_gym.planners.traverse_policies import FullThrottlePolicy

    suite = load_suite("traverse-test-v0")
    assert run_suite(suite, FullThrottlePolicy()) == run_suite(suite, "full_throttle")
    with pytest.raises(ValueError, match="unknown policy 'cg'"):
        run_suite(suite, "cg")  # an SRR policy on a traverse suite


@pytest.mark.parametrize("name", sorted(SUITES))
def test_the_generator_reproduces_the_shipped_file(name):
    """Byte for byte with the library versions that wrote it; elsewhere (numpy, scipy and numba
    round their last digits their own way) every number to 1e-9 and everything else exactly."""
    generated = suites.suite_bytes(suites.generate_suite(name))
    shipped = suites.suite_path(name).read_bytes()
    if generated != shipped:
        assert_same_json(json.loads(generated), json.loads(shipped))


def assert_same_json(a, b, where="suite"):
    """Equal, floats to a relative 1e-9."""
    if isinstance(a, float) or isinstance(b, float):
        assert isinstance(a, (int, float)) and isinstance(b, (int, float)), where
        assert a == pytest.approx(b, rel=1e-9, abs=1e-12), where
    elif isinstance(a, dict):
        assert isinstance(b, dict) and set(a) == set(b), where
        for key in a:
            assert_same_json(a[key], b[key], f"{where}.{key}")
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), where
        for k, (x, y) in enumerate(zip(a, b)):
            assert_same_json(x, y, f"{where}[{k}]")
    else:
        assert a == b, where


def test_dfs_feasibility_is_recorded_and_the_dfs_policy_matches_it():
    suite = load_suite("traverse-test-v0")
    by_id = {ep.id: ep for ep in suite.episodes}
    assert not by_id["incline-30-0"].dfs.feasible  # too steep to climb from a standing start
    assert by_id["incline-10-0"].dfs.feasible and by_id["single_hill-0"].dfs.feasible
    for difficulty in (0.1, 0.3):
        rough = [ep for ep in suite.episodes if ep.feature == "rough" and ep.difficulty == difficulty]
        assert len(rough) == 6 and sum(ep.dfs.feasible for ep in rough) >= 5
    assert 0 < sum(ep.dfs.feasible for ep in suite.episodes) < len(suite.episodes)
    # the planner's own verdict and its exact replay through the env agree
    assert all(ep.dfs.plan_ok == ep.dfs.feasible for ep in suite.episodes)

    records = run_suite(suite, "dfs")
    for ep, record in zip(suite.episodes, records):
        assert record["success"] == ep.dfs.feasible == record["dfs_feasible"], ep.id
        assert record["return"] == pytest.approx(ep.dfs.episode_return, rel=1e-9, abs=0.0), ep.id
        if ep.dfs.feasible:
            assert math.isclose(record["time_ratio_to_dfs"], 1.0, rel_tol=0.0, abs_tol=1e-9), ep.id
        else:
            assert record["time_ratio_to_dfs"] is None and record["failure"] == ep.dfs.failure, ep.id
    summary = suites.summarize_records(suite.env, records)
    assert summary["success_rate_on_dfs_feasible"] == 1.0
    assert summary["mean_time_ratio_to_dfs"] == pytest.approx(1.0, abs=1e-9)
    assert summary["time_ratio_episodes"] == summary["dfs_feasible"]


@pytest.mark.parametrize("env_arg", [[], ["rough_terrain_gym:HighSpeedTraverse-v0"]])
def test_evaluate_suite_json_has_one_record_per_episode(capsys, env_arg):
    argv = ["evaluate", *env_arg, "--suite", "traverse-test-v0", "--policy", "full_throttle", "--json"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert out.count("\n") == 1
    report = json.loads(out)
    assert set(report) == {"suite", "sha256", "env", "policies"}
    assert report["suite"] == "traverse-test-v0" and report["env"] == "HighSpeedTraverse-v0"
    assert report["sha256"] == SUITES["traverse-test-v0"]
    entry = report["policies"]["full_throttle"]
    suite = load_suite("traverse-test-v0")
    assert [r["id"] for r in entry["episodes"]] == [ep.id for ep in suite.episodes]
    # To 1e-9: the lowest library versions round the last digits of a sum differently.
    assert [r["return"] for r in entry["episodes"]] == pytest.approx(
        [ep.fingerprint_return for ep in suite.episodes], rel=1e-9
    )
    summary = entry["summary"]
    assert summary["episodes"] == len(suite.episodes)
    assert summary["success_rate"] == sum(r["success"] for r in entry["episodes"]) / len(suite.episodes)


def test_evaluate_suite_prints_a_table_per_policy(capsys):
    assert main(["evaluate", "--suite", "srr-test-v0", "--policy", "fixed", "--policy", "cg"]) == 0
    out = capsys.readouterr().out
    assert "| policy | mean stability (deg) |" in out
    assert "\n| fixed | " in out and "\n| cg | " in out
    assert "fixed by feature:" in out and "cg by feature:" in out


@pytest.fixture
def no_episodes(monkeypatch):
    import rough_terrain_gym.agents.evaluation

    def forbidden(*args, **kwargs):
        raise AssertionError("an episode ran before the input was checked")

    monkeypatch.setattr(rough_terrain_gym.agents.evaluation, "run_episode", forbidden)


@pytest.mark.parametrize(
    "argv, message",
    [
        (["evaluate", "--suite", "nope"], "unknown evaluation suite 'nope'"),
        (["evaluate", "SRRReconfig-v0", "--suite", "traverse-test-v0"], "is a suite of HighSpeedTraverse-v0"),
        (["evaluate", "Nope-v0", "--suite", "traverse-test-v0"], "unknown environment id"),
        (["evaluate", "--suite", "traverse-test-v0", "--policy", "cg"], "unknown policy 'cg'"),
        (["evaluate", "--suite", "srr-test-v0", "--episodes", "3"], "drop --episodes"),
        (["evaluate", "--suite", "srr-test-v0", "--seed", "0"], "drop --seed"),
        (["evaluate", "--suite", "srr-test-v0", "--env-kwargs", "{}"], "drop --env-kwargs"),
        (["evaluate", "--suite", "srr-test-v0", "--plot-dir", "plots"], "drop --plot-dir"),
        (["evaluate"], "needs an ENV_ID or --suite NAME"),
    ],
)
def test_bad_suite_input_is_one_line_and_exit_2(capsys, no_episodes, argv, message):
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("rtg: error: ") and message in lines[0], captured.err


def test_a_tampered_suite_is_refused_by_the_cli(capsys, no_episodes, monkeypatch):
    tampered = _one_byte_changed(suites.suite_path("srr-test-v0").read_bytes())
    monkeypatch.setattr(suites, "_read_suite_bytes", lambda _name: tampered)
    assert main(["evaluate", "--suite", "srr-test-v0"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "does not match its SHA-256" in err
