"""Best-known solutions of the traverse suites: they replay, they beat or equal DFS, and only
improvements are recorded."""

import json

import pytest

from rough_terrain_gym.agents.best_known import (
    decode_actions,
    encode_actions,
    improve,
    load_best_known,
    replay,
    replay_best,
)
from rough_terrain_gym.agents.cli import main
from rough_terrain_gym.agents.suites import load_suite

SUITE = "traverse-test-v0"


def test_every_shipped_best_known_time_replays_bit_for_bit():
    suite = load_suite(SUITE)
    records = load_best_known(SUITE)["episodes"]
    assert records, "no best-known times shipped"
    for episode_id, record in records.items():
        result = replay_best(SUITE, episode_id)
        assert result["success"], episode_id
        # The time exactly (whole control steps); the return to 1e-9: the lowest library
        # versions round the last digits of a sum their own way.
        assert result["time_s"] == record["time_s"], episode_id
        assert result["return"] == pytest.approx(record["return"], rel=1e-9), episode_id
    assert set(records) <= {ep.id for ep in suite.episodes}


def test_best_known_covers_every_dfs_feasible_episode_at_or_below_the_dfs_time():
    suite = load_suite(SUITE)
    records = load_best_known(SUITE)["episodes"]
    for ep in suite.episodes:
        if ep.dfs.feasible:
            assert ep.id in records, ep.id
            assert records[ep.id]["time_s"] <= ep.dfs.time_s + 1e-9, ep.id
            assert records[ep.id]["dfs_time_s"] == ep.dfs.time_s


def test_only_faster_safe_traversals_are_recorded(tmp_path):
    path = tmp_path / "best.json"
    first = improve(SUITE, ["dfs"], episodes=["two_ramps-0"], path=path)
    assert first["improved"] == ["two_ramps-0"]
    dfs_time = load_best_known(SUITE, path)["episodes"]["two_ramps-0"]["time_s"]
    faster = improve(SUITE, ["full_throttle"], episodes=["two_ramps-0"], path=path)
    record = load_best_known(SUITE, path)["episodes"]["two_ramps-0"]
    assert faster["improved"] == ["two_ramps-0"] and record["time_s"] < dfs_time
    assert record["found_by"] == "full_throttle"
    again = improve(SUITE, ["dfs", "zero"], episodes=["two_ramps-0"], path=path)
    assert again["improved"] == [] and load_best_known(SUITE, path)["episodes"]["two_ramps-0"] == record
    suite = load_suite(SUITE)
    assert replay(suite, "two_ramps-0", decode_actions(record["actions"]))["time_s"] == record["time_s"]


def test_a_record_that_does_not_replay_is_caught(tmp_path):
    path = tmp_path / "best.json"
    improve(SUITE, ["full_throttle"], episodes=["two_ramps-0"], path=path)
    data = json.loads(path.read_text())
    record = data["episodes"]["two_ramps-0"]
    actions = decode_actions(record["actions"])
    actions[40] = [-1.0]  # one step of full brake
    assert replay(load_suite(SUITE), "two_ramps-0", actions)["time_s"] != record["time_s"]


def test_actions_encode_as_runs_and_back():
    actions = [[1.0]] * 5 + [[-0.25]] * 2 + [[1.0]]
    runs = encode_actions(actions)
    assert runs == [[[1.0], 5], [[-0.25], 2], [[1.0], 1]]
    assert decode_actions(runs) == actions


def test_a_best_known_file_of_another_suite_is_refused(tmp_path):
    path = tmp_path / "best.json"
    path.write_text(json.dumps({"suite": SUITE, "suite_sha256": "0" * 64, "episodes": {}}))
    with pytest.raises(ValueError, match="not for suite"):
        load_best_known(SUITE, path)


def test_rtg_suite_improve_refuses_bad_input_in_one_line(capsys):
    assert main(["suite", "improve", "nope-v0"]) == 2
    assert "unknown suite" in capsys.readouterr().err
    assert main(["suite", "improve", "srr-test-v0"]) == 2
    assert "traverse suites" in capsys.readouterr().err
    assert main(["suite", "improve", SUITE, "--policy", "cg"]) == 2
    assert "unknown policy" in capsys.readouterr().err
    assert main(["suite", "improve", SUITE, "--episode", "nope"]) == 2
    assert "no episodes" in capsys.readouterr().err
