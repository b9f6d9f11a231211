"""scripts/traverse-targets.py: issue 14's traverse targets, scored on made-up suite episodes."""

import pytest


@pytest.fixture(scope="module")
def targets(load_script):
    return load_script("traverse-targets")


def _episode(id_, feature, difficulty, success, time_s):
    return {"id": id_, "feature": feature, "difficulty": difficulty, "success": success, "time_s": time_s}


def _dfs():
    episodes = [_episode(f"rough-0.5-{k}", "rough", 0.5, k < 5, 10.0 if k < 5 else None) for k in range(6)]
    episodes += [_episode("single_hill-0", "single_hill", None, True, 8.0)]
    episodes += [_episode("incline-30-0", "incline", None, False, None)]
    return {e["id"]: e for e in episodes}


def test_success_at_a_difficulty_is_measured_against_dfs_there(targets):
    dfs = _dfs()
    by_group = targets.seed_scores(list(dfs.values()), dfs)["success_by_group"]
    assert by_group == {"library": 0.5, "rough 0.5": pytest.approx(5 / 6)}
    # 5 of 6 where DFS crosses 5 of 6 meets 95 % of DFS's; 4 of 6 does not.
    for crossed, expected in ((5, True), (4, False)):
        run = [_episode(f"rough-0.5-{k}", "rough", 0.5, k < crossed, 10.0 if k < crossed else None) for k in range(6)]
        run += [
            _episode("single_hill-0", "single_hill", None, True, 8.0),
            _episode("incline-30-0", "incline", None, False, None),
        ]
        met = targets._met(targets.seed_scores(run, dfs), by_group)
        assert met["success rough 0.5 >= 95% of DFS's (0.833)"] is expected


def test_the_library_and_time_targets(targets):
    dfs = _dfs()
    run = [_episode(f"rough-0.5-{k}", "rough", 0.5, k in (0, 5), 12.0 if k in (0, 5) else None) for k in range(6)]
    run += [
        _episode("single_hill-0", "single_hill", None, True, 8.4),
        _episode("incline-30-0", "incline", None, False, None),
    ]
    scores = targets.seed_scores(run, dfs)
    # Paired over profiles both crossed only: rough-0.5-5 (DFS failed) and the incline drop out.
    assert scores["time_ratio"] == pytest.approx((12.0 + 8.4) / (10.0 + 8.0))
    assert scores["single_hill_time_ratio"] == pytest.approx(8.4 / 8.0)
    assert scores["library_crossed"] == {"single_hill-0": True}  # the incline DFS fails is not asked for
    met = targets._met(scores, scores["success_by_group"] | {"rough 0.5": 5 / 6})
    assert met["every library profile DFS crosses"] and met["single_hill time <= 1.1 x DFS"]
    assert not met["time <= 1.1 x DFS"]
    run[-2]["success"] = False
    assert not targets._met(targets.seed_scores(run, dfs), {"library": 0.5})["every library profile DFS crosses"]


def test_by_profile_counts_the_runs_crossing_each_profile_dfs_crosses(targets):
    dfs = _dfs()

    def run(crossed_hill, crossed_rough):
        episodes = [_episode(f"rough-0.5-{k}", "rough", 0.5, k < crossed_rough, None) for k in range(6)]
        episodes += [_episode("single_hill-0", "single_hill", None, crossed_hill, None)]
        episodes += [_episode("incline-30-0", "incline", None, False, None)]
        for e in episodes:
            e["failure"] = None if e["success"] else "pitch"
        return episodes

    rows = targets.by_profile([run(True, 5), run(False, 3), run(False, 4)], dfs)
    # The incline and rough-0.5-5, which DFS fails, are not asked for; the least crossed first,
    # ties in the suite's order.
    assert [r["id"] for r in rows] == [
        "rough-0.5-4",
        "single_hill-0",
        "rough-0.5-3",
        "rough-0.5-0",
        "rough-0.5-1",
        "rough-0.5-2",
    ]
    assert rows[1] == {"id": "single_hill-0", "crossed": 1, "runs": 3, "failures": {"pitch": 2}}
    assert [r["crossed"] for r in rows] == [1, 1, 2, 3, 3, 3] and rows[-1]["failures"] == {}


def test_the_markdown_names_other_algorithms_as_they_are(targets):
    dfs = _dfs()
    scores = targets.seed_scores(list(dfs.values()), dfs)
    scores["met"] = targets._met(scores, scores["success_by_group"])
    result = {"suite": "traverse-test-v0", "dfs": {"success": 0.75, "success_by_group": scores["success_by_group"]}}
    result["variants"] = {
        "default": {"algo": "ppo", **targets.summarize({0: scores}, scores["success_by_group"])},
        "td3 (default)": {"algo": "td3", **targets.summarize({0: scores}, scores["success_by_group"])},
    }
    text = targets.markdown(result)
    assert "| ppo (default) | 1 |" in text and "| td3 (default) | 1 |" in text and "ppo (td3" not in text


def test_together_counts_the_runs_crossing_every_named_profile_against_independence(targets):
    def run(a, b):
        return [_episode("a", "rough", 0.3, a, None), _episode("b", "rough", 0.3, b, None)]

    # Two runs cross a, two cross b, none both: independence would have 4 x 1/2 x 1/2 = 1.
    result = targets.together([run(True, False), run(True, False), run(False, True), run(False, True)], ["a", "b"])
    assert result == {"ids": ["a", "b"], "runs": 4, "crossed_all": 0, "expected_if_independent": 1.0}
    assert targets.together([run(True, True), run(False, True)], ["a", "b"])["crossed_all"] == 1
    for ids in (["a"], ["a", "c"]):
        with pytest.raises(ValueError, match="--together needs two or more"):
            targets.together([run(True, True)], ids)
