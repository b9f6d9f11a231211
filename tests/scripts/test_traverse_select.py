"""scripts/traverse-select.py: a checkpoint chosen on traverse-val-v0, then scored on the test suite."""

import json

import pytest

from rough_terrain_gym.agents.suites import load_suite


@pytest.fixture(scope="module")
def select_script(load_script):
    return load_script("traverse-select")


@pytest.fixture(scope="module")
def validation():
    return load_suite("traverse-val-v0")


def _record(ep, success, time_s):
    return {"id": ep.id, "feature": ep.feature, "difficulty": ep.difficulty, "success": success, "time_s": time_s}


def _like_dfs(suite, slower=1.05, miss=()):
    """Records crossing every profile DFS crosses (but those in ``miss``), ``slower`` x its time."""
    return [
        _record(ep, ep.dfs.feasible and ep.id not in miss, ep.dfs.time_s * slower if ep.dfs.feasible else None)
        for ep in suite.episodes
    ]


def test_the_validation_targets_are_read_the_test_suites_way(select_script, validation):
    scores = select_script.validation_scores(_like_dfs(validation), validation, 0.95, 1.10)
    groups = ["ledges 0.3", "rough 0.1", "rough 0.3", "rough 0.5", "rough 0.7"]
    assert list(scores["success_by_group"]) == groups
    assert scores["time_ratio"] == pytest.approx(1.05)
    assert scores["targets_met"] == len(groups) + 1 and scores["rank"] == pytest.approx([6, 1.0, -1.05])
    # One rough 0.3 profile missed (DFS crosses all 8: 7 of 8 is under 95 %), and slower than 1.10.
    missed = next(ep.id for ep in validation.episodes if ep.id.startswith("rough-0.3"))
    scores = select_script.validation_scores(_like_dfs(validation, 1.2, {missed}), validation, 0.95, 1.10)
    assert scores["success_by_group"]["rough 0.3"] == 7 / 8
    assert scores["targets_met"] == len(groups) - 1
    assert scores["rank"][1] == pytest.approx((4 + 7 / 8) / 5) and scores["rank"][2] == pytest.approx(-1.2)
    # Crossing more than DFS counts no more than matching it.
    crossed_all = [_record(ep, True, 10.0) for ep in validation.episodes]
    assert select_script.validation_scores(crossed_all, validation, 0.95, 10.0)["rank"][1] == 1.0


def test_the_best_rank_is_chosen_and_a_tie_goes_to_the_later_step(select_script):
    points = [
        {"step": 100, "validation": {"rank": [3, 0.9, -1.2]}},
        {"step": 200, "validation": {"rank": [4, 0.5, -1.5]}},
        {"step": 300, "validation": {"rank": [4, 0.5, -1.5]}},
        {"step": 400, "validation": {"rank": [4, 0.5, -1.6]}},
    ]
    assert select_script.choose(points)["step"] == 300


def _sweep_folder(tmp_path):
    test = load_suite("traverse-test-v0")
    dfs = [_record(ep, ep.dfs.feasible, ep.dfs.time_s) for ep in test.episodes]
    last = [_record(ep, False, None) for ep in test.episodes]
    run_dir = tmp_path / "runs" / "run"
    (run_dir / "checkpoints").mkdir(parents=True)
    for step in (100, 200):
        (run_dir / "checkpoints" / f"step_{step:09d}.zip").write_bytes(b"")
    (run_dir / "model.json").write_text(json.dumps({"num_timesteps": 300}))
    (run_dir / "best.zip").write_bytes(b"")
    records = [
        {"job": "dfs", "status": "done", "params": {"kind": "reference", "algo": "dfs"}},
        {"job": "run", "status": "done", "params": {"kind": "train", "algo": "ppo", "variant": "v", "seed": 3}},
    ]
    records[0]["suites"] = {"traverse-test-v0": {"episodes": dfs}}
    records[1].update(run_dir="runs/run", suites={"traverse-test-v0": {"episodes": last}})
    (tmp_path / "results.jsonl").write_text("".join(json.dumps(r) + "\n" for r in records))
    return test


def test_only_the_checkpoint_chosen_on_validation_is_run_on_the_test_suite(
    select_script, validation, tmp_path, monkeypatch
):
    test = _sweep_folder(tmp_path)
    calls = []

    def run_suite(suite, stem):
        calls.append((suite.name, stem))
        if suite.name == "traverse-val-v0":  # step 200 matches DFS; the others miss every profile
            return _like_dfs(validation) if stem == "step_000000200" else _like_dfs(validation, miss=validation_ids)
        return _like_dfs(test, 1.0)

    validation_ids = {ep.id for ep in validation.episodes}
    monkeypatch.setattr(select_script, "load_agent", lambda bundle: bundle.stem)
    monkeypatch.setattr(select_script, "run_suite", run_suite)
    result = select_script.select([str(tmp_path)])
    assert calls == [
        ("traverse-val-v0", "step_000000100"),
        ("traverse-val-v0", "step_000000200"),
        ("traverse-val-v0", "model"),
        ("traverse-test-v0", "step_000000200"),
        ("traverse-test-v0", "best"),  # the EvalCallback's choice, for comparison
    ]
    seed = result["variants"]["v"]["per_seed"][3]
    assert seed["chosen_step"] == 200 and [p["step"] for p in seed["validation"]] == [100, 200, 300]
    assert seed["met"]["every library profile DFS crosses"] and seed["time_ratio"] == pytest.approx(1.0)
    # Beside it, the last model's test scores from the sweep: it crosses nothing.
    assert result["variants"]["v"]["last_model"]["per_seed"][3]["success"] == 0.0
    assert not result["variants"]["v"]["last_model"]["targets_seeds_met"]["every library profile DFS crosses"]
    assert result["variants"]["v"]["eval_callback_best"]["per_seed"][3]["success"] == seed["success"]
    assert "chosen on traverse-val-v0 at seed 3: 200" in select_script.markdown(result)
