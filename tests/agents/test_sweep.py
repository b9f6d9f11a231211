"""``rtg sweep`` on a local Ray: results, resuming, retries after a killed worker."""

import json
import os
import signal
import sys
import threading
import time
from pathlib import Path

import pytest
import yaml

from rough_terrain_gym.agents import sweep as sweep_module
from rough_terrain_gym.agents.cli import main
from rough_terrain_gym.agents.sweep import SweepError, expand, load_sweep, read_results, run_sweep

ray = pytest.importorskip("ray", reason="rtg sweep needs the 'ray' extra")

TINY = {
    "n_envs": 2,
    "n_steps": 64,
    "batch_size": 64,
    "n_epochs": 1,
    "learning_rate": "lin_3e-4",
    "rtg": {"eval_freq": 100000, "pretrain": None},
}
"""A PPO small enough to train a few hundred steps in seconds (the SRR recipe's cloning of
200,000 states left out; a learning rate, where the recipe keeps the clone at 0)."""


@pytest.fixture(scope="module")
def local_ray():
    """One local Ray for the module's sweeps (run_sweep uses a Ray this process started)."""
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, configure_logging=False)
    yield ray
    ray.shutdown()


def write_sweep(folder: Path, seeds=(0, 1), timesteps=256, variant=TINY, references=(), name="tiny") -> Path:
    path = folder / f"{name}.yml"
    spec = {
        "name": name,
        "seeds": list(seeds),
        "variants": {"tiny": variant},
        "envs": {"SRRReconfig-v0": {"timesteps": timesteps, "suites": ["srr-test-v0"], "references": list(references)}},
    }
    path.write_text(yaml.safe_dump(spec))
    return path


def test_a_tiny_sweep_records_each_job_once_skips_them_on_a_rerun_and_reruns_a_deleted_one(local_ray, tmp_path):
    path = write_sweep(tmp_path)
    out = tmp_path / "out"
    lines = []
    summary = run_sweep(path, out, say=lines.append)
    assert (summary.done, summary.failed, summary.ran, summary.skipped) == (2, 0, 2, 0)
    records = read_results(out)
    assert [r["job"] for r in sorted(records, key=lambda r: r["job"])] == [
        "SRRReconfig-v0/ppo/tiny/seed-0",
        "SRRReconfig-v0/ppo/tiny/seed-1",
    ]
    for record in records:
        assert {"job", "key", "params", "run_dir", "suites", "versions", "wall_time_s", "status", "sweep"} <= set(
            record
        )
        assert record["status"] == "done" and record["sweep"] == "tiny"
        assert record["params"]["seed"] in (0, 1) and record["params"]["timesteps"] == 256
        run_dir = out / record["run_dir"]
        assert (run_dir / "model.zip").is_file() and (run_dir / "run.json").is_file()  # rtg train's own folder
        episodes = record["suites"]["srr-test-v0"]["episodes"]
        assert len(episodes) > 10 and {"return", "mean_stability_deg", "episode_min_stability_deg", "tipover"} <= set(
            episodes[0]
        )
        assert record["versions"]["ray"] == ray.__version__
    assert (
        sum(line.startswith("start ") for line in lines) == 2 and sum(line.startswith("done ") for line in lines) == 2
    )

    again = run_sweep(path, out)
    assert (again.ran, again.skipped, again.done) == (0, 2, 2)
    assert read_results(out) == records  # nothing rewritten

    # Drop seed 1's line: exactly that job runs again.
    kept = [r for r in records if r["params"]["seed"] == 0]
    (out / "results.jsonl").write_text("".join(json.dumps(r) + "\n" for r in kept))
    third = run_sweep(path, out)
    assert (third.ran, third.skipped, third.done) == (1, 1, 2)
    jobs = [r["job"] for r in read_results(out)]
    assert sorted(jobs) == sorted(set(jobs)) and len(jobs) == 2


def test_a_failed_job_is_recorded_with_its_reason_and_runs_again(local_ray, tmp_path):
    path = write_sweep(tmp_path, seeds=(0,))
    out = tmp_path / "out"
    blocker = out / "runs" / "SRRReconfig-v0/ppo/tiny/seed-0"
    blocker.parent.mkdir(parents=True)
    blocker.write_text("a file where the job's folder goes")
    first = run_sweep(path, out)
    assert (first.done, first.failed) == (0, 1)
    (record,) = read_results(out)
    assert record["status"] == "failed" and "FileExistsError" in record["error"]
    blocker.unlink()
    second = run_sweep(path, out)
    assert (second.ran, second.done, second.failed) == (1, 1, 0)
    assert [r["status"] for r in read_results(out)] == ["failed", "done"]  # the history stays


def test_jobs_start_as_the_cpus_free_up_and_the_start_lines_say_so(local_ray, tmp_path):
    lines = []
    run_sweep(write_sweep(tmp_path, seeds=range(6)), tmp_path / "out", say=lines.append, runner=sweep_module.noop_job)
    in_flight, most = 0, 0
    for line in lines:
        in_flight += 1 if line.startswith("start ") else -1
        most = max(most, in_flight)
    assert len(lines) == 12 and most == 2  # the fixture's Ray has 2 CPUs, a job takes 1
    one = []
    run_sweep(
        write_sweep(tmp_path, seeds=range(6, 9)),
        tmp_path / "out",
        say=one.append,
        max_parallel=1,
        runner=sweep_module.noop_job,
    )
    assert [line.split()[0] for line in one] == ["start", "done"] * 3


def test_a_changed_job_is_a_new_job(local_ray, tmp_path):
    out = tmp_path / "out"
    first = run_sweep(write_sweep(tmp_path, seeds=(0, 1)), out, runner=sweep_module.noop_job)
    assert first.ran == 2
    changed = run_sweep(write_sweep(tmp_path, seeds=(0, 1), timesteps=512), out, runner=sweep_module.noop_job)
    assert (changed.ran, changed.skipped) == (2, 0)
    same = run_sweep(write_sweep(tmp_path, seeds=(0, 1), timesteps=512), out, runner=sweep_module.noop_job)
    assert (same.ran, same.skipped) == (0, 2)


def test_a_killed_worker_is_retried_resumes_from_its_checkpoint_and_is_recorded_once(local_ray, tmp_path):
    variant = {**TINY, "rtg": {**TINY["rtg"], "checkpoint_freq": 256}}
    path = write_sweep(tmp_path, seeds=(3,), timesteps=6000, variant=variant)
    out = tmp_path / "out"
    folder = out / "runs" / "SRRReconfig-v0/ppo/tiny/seed-3"
    killed = {}

    def kill_once_a_checkpoint_exists():
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            # Two checkpoints: the first is whole (the kill may land while the second is written).
            checkpoints = list(folder.glob("*/checkpoints/*.zip"))
            pid_file = folder / "worker.pid"
            if len(checkpoints) >= 2 and pid_file.exists():
                pid = int(pid_file.read_text())
                os.kill(pid, signal.SIGKILL)
                killed["pid"] = pid
                return
            time.sleep(0.05)

    killer = threading.Thread(target=kill_once_a_checkpoint_exists)
    killer.start()
    summary = run_sweep(path, out)
    killer.join()
    assert "pid" in killed, "the job finished before it could be killed"
    assert summary.done == 1 and summary.failed == 0
    records = read_results(out)
    assert len(records) == 1 and records[0]["attempts"] == 2
    attempts = (folder / "attempts.log").read_text().splitlines()
    assert len(attempts) == 2 and attempts[0].endswith(f"pid {killed['pid']}")
    run_json = json.loads((out / records[0]["run_dir"] / "run.json").read_text())
    assert len(run_json["sessions"]) == 2, run_json  # the retry resumed the run the dead attempt left
    assert run_json["sessions"][-1]["status"] == "finished"


def test_sweep_files_are_checked_naming_the_bad_key(tmp_path):
    cases = [
        ({"envs": {"Nope-v0": {"suites": ["srr-test-v0"]}}}, "Nope-v0"),
        ({"envs": {"SRRReconfig-v0": {"suites": ["traverse-test-v0"]}}}, "traverse-test-v0"),
        ({"envs": {"SRRReconfig-v0": {"suites": []}}}, "suites"),
        ({"seeds": [0, 0], "envs": {"SRRReconfig-v0": {"suites": ["srr-test-v0"]}}}, "seeds"),
        ({"algos": ["a2c"], "envs": {"SRRReconfig-v0": {"suites": ["srr-test-v0"]}}}, "algos"),
        ({"bogus": 1, "envs": {}}, "bogus"),
        ({"envs": {"SRRReconfig-v0": {"suites": ["srr-test-v0"], "references": ["dfs"]}}}, "references"),
        ({"envs": {"SRRReconfig-v0": {"suites": ["srr-test-v0"], "timesteps": -5}}}, "timesteps"),
        ({"cpus_per_job": 0, "envs": {"SRRReconfig-v0": {"suites": ["srr-test-v0"]}}}, "cpus_per_job"),
    ]
    for spec, needle in cases:
        path = tmp_path / "bad.yml"
        path.write_text(yaml.safe_dump(spec))
        with pytest.raises(SweepError, match=needle):
            load_sweep(path)


def test_the_readmes_baselines_sweeps_give_five_seeds_per_env_and_recipe_and_every_reference():
    """The README's "PPO against the references" is rtg report over the baselines and traverse
    sweeps (and SAC's): between them, five seeds of each env's recipe, and their references."""
    from importlib.resources import files

    folder = Path(str(files("rough_terrain_gym.configs").joinpath("sweeps")))
    jobs = [j for name in ("baselines.yml", "traverse.yml") for j in expand(load_sweep(folder / name))]
    trained = [j for j in jobs if j.kind == "train"]
    for env in ("SRRReconfig-v0", "HighSpeedTraverse-v0"):
        for variant in {j.variant for j in trained if j.env == env}:
            assert len({j.seed for j in trained if (j.env, j.variant) == (env, variant)}) >= 5
    assert {j.algo for j in jobs if j.kind == "reference"} >= {"cg", "fixed", "dfs", "zero"}
    assert len({j.id for j in jobs}) == len(jobs) and len({j.key for j in jobs}) == len(jobs)


def _packaged_sweeps() -> list[Path]:
    from importlib.resources import files

    return sorted(Path(str(files("rough_terrain_gym.configs").joinpath("sweeps"))).glob("*.yml"))


@pytest.mark.parametrize("path", _packaged_sweeps(), ids=lambda p: p.stem)
def test_every_packaged_sweeps_variants_make_configs_rtg_train_takes(path, tmp_path):
    """A typo in a variant's overrides fails here, not an hour into the sweep."""
    from rough_terrain_gym.agents.training import load_config

    for job in expand(load_sweep(path)):
        if job.kind != "train":
            continue
        folder = tmp_path / job.id
        folder.mkdir(parents=True)
        config = load_config(job.env, sweep_module._config_with(job, folder), job.algo)
        for key, value in job.overrides.items():
            if key != "rtg":
                assert config.entry[key] == value, (job.id, key)


def test_without_ray_sweep_stops_with_one_line_naming_the_extra(tmp_path, monkeypatch, capsys):
    path = write_sweep(tmp_path)
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray raises ImportError
    assert main(["sweep", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "pip install 'rough-terrain-gym[ray]'" in err[0]
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("cpus", [1, 2])
def test_a_job_runs_torch_with_its_own_cpus_as_threads(tmp_path, monkeypatch, cpus):
    """Each job sets torch to ``cpus_per_job`` threads before its work, so that jobs side by side
    on one machine never oversubscribe its cores."""
    import torch

    import rough_terrain_gym.agents.suites as suites
    from rough_terrain_gym.agents.sweep import Job, run_job

    seen = []
    monkeypatch.setattr(suites, "run_suite", lambda name, policy: seen.append(torch.get_num_threads()) or [])
    before = torch.get_num_threads()
    try:
        torch.set_num_threads(3)
        job = Job("reference", "SRRReconfig-v0", "fixed", "-", None, None, {}, ("srr-test-v0",), cpus)
        record = run_job(job, str(tmp_path))
    finally:
        torch.set_num_threads(before)
    assert record["status"] == "done" and seen == [cpus]


def test_a_training_job_shares_its_clones_collections_in_the_sweeps_folder(tmp_path, monkeypatch):
    import rough_terrain_gym.agents.suites as suites
    from rough_terrain_gym.agents import imitation, sweep

    seen = []
    monkeypatch.setattr(sweep, "_train", lambda job, folder: seen.append(imitation._shared_folder) or folder)
    monkeypatch.setattr(suites, "run_suite", lambda name, policy: [])
    job = sweep.Job("train", "SRRReconfig-v0", "ppo", "v", 0, 10, {}, ("srr-test-v0",), 1)
    assert sweep.run_job(job, str(tmp_path))["status"] == "done"
    assert seen == [tmp_path / "collections"] and imitation._shared_folder is None


def test_a_job_whose_training_was_interrupted_is_recorded_failed_not_scored(tmp_path, monkeypatch):
    """SIGTERM or Ctrl-C in a job's training saves the model and returns from rtg train: scored,
    the job would be done, and every rerun would skip it."""
    import rough_terrain_gym.agents.suites as suites
    from rough_terrain_gym.agents import sweep, training

    scored = []
    stopped = training.TrainResult(tmp_path / "run", 123, True, tmp_path / "run" / "model.zip")
    monkeypatch.setattr(training, "train", lambda *args, **kwargs: stopped)
    monkeypatch.setattr(suites, "run_suite", lambda name, policy: scored.append(policy) or [])
    job = sweep.Job("train", "SRRReconfig-v0", "ppo", "v", 0, 10, {}, ("srr-test-v0",), 1)
    record = sweep.run_job(job, str(tmp_path))
    assert record["status"] == "failed" and "interrupted at step 123" in record["error"] and not scored


def test_an_off_policy_job_trains_from_its_algorithms_config_and_scores_as_that_algorithm(tmp_path, monkeypatch):
    """A sac job reads configs/sac.yml (the variant's overrides over it), trains SAC and scores
    the run as ``sac:RUN``: the suite sees the algorithm's own policy name."""
    import rough_terrain_gym.agents.suites as suites
    from rough_terrain_gym.agents.sweep import Job, run_job
    from rough_terrain_gym.agents.training import load_agent

    scored = []
    monkeypatch.setattr(suites, "run_suite", lambda name, policy: scored.append(policy) or [])
    overrides = {"learning_starts": 50, "batch_size": 16, "rtg": {"eval_freq": 10**6, "checkpoint_freq": 10**6}}
    job = Job("train", "SRRReconfig-v0", "sac", "tiny", 0, 120, overrides, ("srr-test-v0",), 1)
    record = run_job(job, str(tmp_path))
    assert record["status"] == "done", record["error"]
    (policy,) = scored
    assert policy.startswith("sac:") and load_agent(policy[4:], algo="sac").algo == "sac"
    assert "__sac__0__" in record["run_dir"]
