"""scripts/traverse-learning-curves.py: every checkpoint scored, on a made-up sweep folder."""

import json

import pytest


@pytest.fixture(scope="module")
def curves_script(load_script):
    return load_script("traverse-learning-curves")


def _episode(id_, success, time_s):
    return {"id": id_, "feature": "rough", "difficulty": 0.3, "success": success, "time_s": time_s}


def _sweep_folder(tmp_path, variants):
    dfs = [_episode(f"rough-0.3-{k}", True, 10.0) for k in range(2)]
    records = [
        {"job": "dfs", "status": "done", "params": {"kind": "reference", "algo": "dfs"}, "suites": {}},
    ]
    records[0]["suites"]["traverse-test-v0"] = {"episodes": dfs}
    for variant in variants:
        run_dir = tmp_path / "runs" / variant
        (run_dir / "checkpoints").mkdir(parents=True)
        for step in (100, 200):
            (run_dir / "checkpoints" / f"step_{step:09d}.zip").write_bytes(b"")
        (run_dir / "model.json").write_text(json.dumps({"num_timesteps": 300}))
        params = {"kind": "train", "algo": "ppo", "variant": variant, "seed": 0}
        records.append({"job": variant, "status": "done", "params": params, "run_dir": f"runs/{variant}"})
    (tmp_path / "results.jsonl").write_text("".join(json.dumps(r) + "\n" for r in records))


def test_each_checkpoint_and_the_last_model_are_scored_and_a_target_is_met_from_its_first_lasting_step(
    curves_script, tmp_path, monkeypatch
):
    _sweep_folder(tmp_path, ["slow", "other"])
    # The run crosses one of two profiles at step 100, both from step 200 on.
    crossed = {"step_000000100": 1, "step_000000200": 2, "model": 2}
    monkeypatch.setattr(curves_script, "load_agent", lambda bundle: bundle.stem)
    monkeypatch.setattr(
        curves_script,
        "run_suite",
        lambda suite, stem: [_episode(f"rough-0.3-{k}", k < crossed[stem], 10.5) for k in range(2)],
    )
    result = curves_script.curves(str(tmp_path), ["slow"])
    assert list(result["runs"]) == ["slow"]  # --variant: the other variant is not scored
    points = result["runs"]["slow"]["0"]
    assert [p["step"] for p in points] == [100, 200, 300]
    assert [p["success"] for p in points] == [0.5, 1.0, 1.0]
    first = result["first_met"]["slow"]["0"]
    assert first["success rough 0.3 >= 95% of DFS's (1)"] == 200
    assert first["time <= 1.1 x DFS"] == 100
