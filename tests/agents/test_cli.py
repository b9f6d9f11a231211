"""The ``rtg`` command line: help, JSON output, and one-line errors on bad input."""

import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

from rough_terrain_gym.agents.cli import build_parser, main


def test_every_subcommand_has_help(capsys):
    parser = build_parser()
    commands = parser._subparsers._group_actions[0].choices
    for name in commands:
        with pytest.raises(SystemExit) as exit_info:
            main([name, "--help"])
        assert exit_info.value.code == 0
    assert {"check", "evaluate", "bench", "reproduce"} <= set(commands)


def _help(capsys, *argv) -> str:
    with pytest.raises(SystemExit) as exit_info:
        main([*argv, "--help"])
    assert exit_info.value.code == 0
    return capsys.readouterr().out


def test_help_is_plain_text_and_names_one_main_job(capsys):
    """No reST literals (the module docstring's double backticks) in any help, and one command,
    compare, is the main job; reproduce says what it reproduces."""
    commands = build_parser()._subparsers._group_actions[0].choices
    for argv in [(), *((name,) for name in commands)]:
        text = _help(capsys, *argv)
        assert "`" not in text, (argv, text)
        if argv:  # each subcommand's help opens with what it does, as rtg --help lists it
            assert text.split("\n\n")[1].strip()[0].isupper(), (argv, text)
    top = " ".join(_help(capsys).split())
    assert top.count("main job") == 2  # the description's pointer and compare's line
    assert "compare the main job:" in top and "'rtg compare', the main job" in top
    assert "reproduce reproduce the thesis's section 2.7 results" in top


def test_evaluate_help_lists_the_policies_of_each_env(capsys):
    from rough_terrain_gym.agents.evaluation import POLICIES_BY_ENV

    text = _help(capsys, "evaluate")
    for env_id, names in POLICIES_BY_ENV.items():
        assert f"  {env_id}: {', '.join(names)}\n" in text
    assert "ppo:PATH" in text and "ppo is the env's shipped PPO agent" in text


def test_evaluate_json_is_one_object_with_the_documented_keys(capsys):
    assert (
        main(
            [
                "evaluate",
                "SRRReconfig-v0",
                "--policy",
                "fixed",
                "--policy",
                "cg",
                "--episodes",
                "2",
                "--seed",
                "0",
                "--json",
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    report = json.loads(out)
    assert out.count("\n") == 1
    assert report["env"] == "SRRReconfig-v0" and report["episodes"] == 2 and report["seed"] == 0
    for name in ("fixed", "cg"):
        entry = report["policies"][name]
        assert isinstance(entry["mean_return"], float)
        assert {"mean_stability_deg", "min_stability_deg", "tipovers"} <= set(entry["metrics"])


def test_bench_json_keys(capsys):
    assert main(["bench", "reconfig", "--poses", "16", "--vector-sizes", "2", "--vector-steps", "20", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert {"cg_single_us", "cg_batched_us_per_pose", "env_steps_per_s"} <= set(result)
    assert all(result[k] > 0 for k in ("cg_single_us", "cg_batched_us_per_pose", "env_steps_per_s"))
    (row,) = result["vector_env"]["rows"]
    assert row["num_envs"] == 2 and row["srr_env_steps_per_s"] > 0 and row["ratio_to_cartpole"] > 0
    profile = result["vector_env"]["profile"]
    parts = profile["physics_us_per_env_step"] + profile["starts_us_per_env_step"] + profile["rest_us_per_env_step"]
    assert parts == pytest.approx(profile["us_per_env_step"], abs=0.05)


def test_bench_train_times_ppo_and_the_env_alone_and_restores_torch_threads():
    import torch

    from rough_terrain_gym.agents.bench import bench_train

    threads = torch.get_num_threads()
    result = bench_train(("Pendulum-v1", "HighSpeedTraverse-v0"), n_envs=2, n_steps=16, rollouts=1)
    assert torch.get_num_threads() == threads
    assert result["timed_steps"] == 32
    for row in result["envs"].values():
        assert row["ppo_steps_per_s"] > 0 and row["env_steps_per_s"] > 0
        # From the unrounded rates, so within rounding of the ratio of the rounded ones.
        assert row["env_share"] == pytest.approx(row["ppo_steps_per_s"] / row["env_steps_per_s"], abs=1e-3)


def test_bench_refined_dfs_times_both_planners_on_the_suites_difficulty_half_profiles():
    from rough_terrain_gym.agents.bench import bench_refined_dfs

    result = bench_refined_dfs(repeats=1)
    assert [r["episode"] for r in result["episodes"]] == [f"rough-0.5-{k}" for k in range(5)]
    for row in result["episodes"]:
        assert row["refined_time_s"] <= row["dfs_time_s"] and row["best_known_s"] <= row["refined_time_s"] + 1e-9
    assert result["worst_refined_over_best"] <= 1.03 and result["plan_time_ratio"] > 0


PLAN_MODES = {
    "nine-dof": [],
    "point-mass": ["--model", "point-mass"],
    "island-scan": ["--island-scan"],
    "suspension-states": ["--suspension-states", "2", "--plot", "{tmp}/states.png"],
}
"""Every mode of ``rtg plan``: each checks every option, whether it uses it or not."""

BAD_PLAN_OPTIONS = [
    (["--segments", "0"], "--segments"),
    (["--segments", "-1"], "--segments"),
    (["--segments", "1000000000"], "--segments"),
    (["--segments", "many"], "--segments"),
    (["--torques", "1"], "--torques"),
    (["--torques", "1000000000"], "--torques"),
    (["--suspension-states", "-1"], "--suspension-states"),
    (["--suspension-states", "1000000"], "--suspension-states"),
    (["--scan-step", "0"], "--scan-step"),
    (["--scan-step", "-1"], "--scan-step"),
    (["--scan-step", "nan"], "--scan-step"),
    (["--scan-step", "1e-9"], "--scan-step"),  # 2.1e10 speeds
    (["--scan-from", "nan"], "--scan-from"),
    (["--scan-from", "-1"], "--scan-from"),
    (["--scan-from", "30"], "--scan-from"),  # above --scan-to's 25
    (["--scan-to", "inf"], "--scan-to"),
    (["--scan-from", "0", "--scan-to", "1e9", "--scan-step", "1"], "--scan-step"),
    (["--vehicle-set", "nope"], "--vehicle-set"),
    (["--vehicle-set", "{tmp}/bad.yml"], "--vehicle-set"),  # not YAML
    (["--vehicle-set", "{tmp}/f.txt"], "--vehicle-set"),  # YAML, but not a mapping
    (["--plot", "{tmp}/f.txt/plan.png"], "--plot"),  # under a file
    (["--plot", "{tmp}/adir"], "--plot"),  # a directory
    (["--plot", "{tmp}/plan.xyz"], "--plot"),  # not a format we write
    (["--plot", ""], "--plot"),
    (["--model", "magic"], "--model"),
]

BAD_INPUT = [
    (["evaluate", "Nope-v0"], "unknown environment id"),
    (["evaluate", "SRRReconfig-v0", "--policy", "magic"], "unknown policy"),
    (["evaluate", "SRRReconfig-v0", "--episodes", "0"], "--episodes"),
    (["evaluate", "SRRReconfig-v0", "--episodes", "-1"], "--episodes"),
    (["evaluate", "SRRReconfig-v0", "--env-kwargs", "{bad"], "not valid JSON"),
    (
        ["evaluate", "SRRReconfig-v0", "--episodes", "1", "--env-kwargs", '{"terrain": "moon"}'],
        "unknown SRR terrain",
    ),
    (["train", "Nope-v0"], "unknown environment id"),
    (["evaluate", "SRRReconfig-v0", "--policy", "ppo:"], "needs a path"),
    (["evaluate", "SRRReconfig-v0", "--policy", "ppo:/nonexistent/model.zip"], "does not exist"),
    (["plan", "/nonexistent/profile.csv"], "does not exist"),
    (["plan", "{tmp}/behind.csv"], "must lie beyond the start"),  # the goal at x < 0
    (["train", "SRRReconfig-v0", "--config", "/nonexistent.yml"], "does not exist"),
    (["train", "SRRReconfig-v0", "--resume", "/nonexistent"], "does not exist"),
    # seeds: ints in [0, 2**32 - 1], for every command but train
    (["evaluate", "SRRReconfig-v0", "--seed", "-1"], "--seed"),
    (["evaluate", "SRRReconfig-v0", "--seed", str(2**32)], "--seed"),
    (["evaluate", "SRRReconfig-v0", "--seed", "zero"], "--seed"),  # argparse's error, as one line
    (["compare", "--seed", "-1"], "--seed"),
    (["compare", "--seed", str(2**32)], "--seed"),
    # counts
    (["evaluate", "SRRReconfig-v0", "--plot-traces", "-1"], "--plot-traces"),
    (["evaluate", "SRRReconfig-v0", "--plot-traces", "1000"], "--plot-traces"),  # too tall a figure
    (["reproduce", "--episodes", "0"], "--episodes"),
    (["reproduce", "--episodes", "-1"], "--episodes"),
    (["reproduce", "--difficulty", "1.5"], "--difficulty"),
    (["reproduce", "--difficulty", "nan"], "--difficulty"),
    (["compare", "--episodes", "0"], "--episodes"),
    (["compare", "--robustness-episodes", "0"], "--robustness-episodes"),
    (["compare", "--robustness-episodes", "-1"], "--robustness-episodes"),
    (["bench", "reconfig", "--poses", "0"], "--poses"),
    (["bench", "reconfig", "--vector-sizes", "4,x"], "--vector-sizes"),
    (["bench", "reconfig", "--vector-sizes", "0"], "--vector-sizes"),
    (["bench", "reconfig", "--vector-steps", "0"], "--vector-steps"),
    (["bench", "reconfig", "--poses", "-1"], "--poses"),
    (["bench", "reconfig", "--poses", str(10**9)], "--poses"),
    (["bench", "traverse", "--poses", "0"], "--poses"),  # checked though this target does not use it
    (["bench", "nothing"], "invalid choice"),
    # output locations, checked before any work
    (["evaluate", "SRRReconfig-v0", "--policy", "fixed", "--plot-dir", "{tmp}/f.txt"], "--plot-dir"),
    (["evaluate", "SRRReconfig-v0", "--policy", "fixed", "--plot-dir", "{tmp}/f.txt/plots"], "--plot-dir"),
    (["evaluate", "SRRReconfig-v0", "--policy", "fixed", "--plot-dir", ""], "--plot-dir"),
    (["compare", "--episodes", "1", "--plot-dir", "{tmp}/f.txt"], "--plot-dir"),
    (["compare", "--episodes", "1", "--plot-dir", "{tmp}/f.txt/plots"], "--plot-dir"),
    (["reproduce", "--episodes", "1", "--plot-dir", "{tmp}/f.txt"], "--plot-dir"),
    (["reproduce", "--episodes", "1", "--plot-dir", "{tmp}/f.txt/plots"], "--plot-dir"),
    (["evaluate", "SRRReconfig-v0", "--policy", "fixed", "--video", "{tmp}/f.txt"], "--video"),
    (["evaluate", "SRRReconfig-v0", "--policy", "fixed", "--video", "{tmp}/f.txt/videos"], "--video"),
    (["evaluate", "SRRReconfig-v0", "--policy", "fixed", "--video", ""], "--video"),
    (["evaluate", "SRRReconfig-v0", "--video", "{tmp}/v", "--video-episodes", "0"], "--video-episodes"),
    (
        ["evaluate", "SRRReconfig-v0", "--video", "{tmp}/v", "--env-kwargs", '{"render_mode": "human"}'],
        "--video records rgb_array frames",
    ),
    # plan: every option in every mode, and modes that do not go together
    *[
        (["plan", "two_ramps", *PLAN_MODES[mode], *option], flag)
        for mode in PLAN_MODES
        for option, flag in BAD_PLAN_OPTIONS
    ],
    (["plan", "two_ramps", "--island-scan", "--model", "point-mass"], "--island-scan"),
    (["plan", "two_ramps", "--island-scan", *PLAN_MODES["suspension-states"]], "--suspension-states"),
    (["plan", "two_ramps", "--compare-constrained"], "--compare-constrained"),
    (["plan", "two_ramps", "--suspension-states", "2"], "--suspension-states needs --plot"),
    (["plan", "two_ramps", "--bogus"], "unrecognized arguments"),
    ([], "required"),
]


@pytest.fixture
def no_work(monkeypatch):
    """Make every piece of real work fail the test: a bad input must be refused before any."""

    def forbidden(*args, **kwargs):
        raise AssertionError("work started before the input was checked")

    import rough_terrain_gym.agents.bench
    import rough_terrain_gym.agents.compare
    import rough_terrain_gym.agents.evaluation
    import rough_terrain_gym.agents.reproduce
    import rough_terrain_gym.planners.dfs
    import rough_terrain_gym.planners.point_mass

    for module, name in (
        (rough_terrain_gym.agents.evaluation, "run_episode"),
        (rough_terrain_gym.agents.compare, "evaluate"),
        (rough_terrain_gym.agents.reproduce, "trace"),
        (rough_terrain_gym.agents.bench, "measured_poses"),
        (rough_terrain_gym.agents.bench, "bench_traverse"),
        (rough_terrain_gym.agents.bench, "bench_plan"),
        (rough_terrain_gym.planners.dfs, "take_off_outcome"),
        (rough_terrain_gym.planners.dfs, "plan_both"),
        (rough_terrain_gym.planners.point_mass, "time_optimal_profile"),
    ):
        monkeypatch.setattr(module, name, forbidden)
    monkeypatch.setattr(rough_terrain_gym.planners.dfs.DepthFirstPlanner, "plan", forbidden)


@pytest.fixture
def bad_paths(tmp_path):
    """``{tmp}`` in an argv: a folder holding a file f.txt (its YAML is a string, not a mapping),
    a folder adir, malformed YAML bad.yml, and a profile whose goal lies behind the start."""
    (tmp_path / "f.txt").write_text("hello\n")
    (tmp_path / "adir").mkdir()
    (tmp_path / "bad.yml").write_text("mu: [1\n")
    (tmp_path / "behind.csv").write_text("x,y\n-10,0\n-5,0\n-1,0\n")
    return tmp_path


def _argv(argv, tmp):
    return [a.replace("{tmp}", str(tmp)) for a in argv]


def _case_id(case):
    argv, _message = case
    return " ".join(argv).replace("{tmp}", "T") or "(nothing)"


@pytest.mark.parametrize("argv, message", BAD_INPUT, ids=[_case_id(c) for c in BAD_INPUT])
def test_bad_input_is_one_line_and_exit_2(capsys, no_work, bad_paths, argv, message):
    assert main(_argv(argv, bad_paths)) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    _assert_one_error_line(captured.err, message)
    # nothing was written where a plot was refused
    assert not (bad_paths / "f.txt").is_dir() and (bad_paths / "f.txt").read_text() == "hello\n"


@pytest.mark.parametrize("mode", sorted(PLAN_MODES))
def test_plan_plot_reports_the_file_it_wrote(capsys, tmp_path, mode):
    """A name without an extension gets .png, as matplotlib does, and the report names that file;
    a missing folder is made."""
    argv = ["plan", "two_ramps", "--segments", "3", "--torques", "2", "--scan-from", "8", "--scan-to", "8"]
    argv += [a for a in PLAN_MODES[mode] if a not in ("--plot", "{tmp}/states.png")]
    if mode == "suspension-states":
        argv[argv.index("--suspension-states") + 1] = "1"
    plot = tmp_path / "new" / "folder" / "plan"
    assert main([*argv, "--plot", str(plot), "--json"]) in (0, 1)  # 1: a trajectory failed
    out = capsys.readouterr().out
    assert out.count("\n") == 1
    written = json.loads(out)["plot"]
    assert written == str(plot) + ".png" and Path(written).stat().st_size > 1000
    assert not plot.exists()
    assert main([*argv, "--plot", str(tmp_path / "plan.svg")]) in (0, 1)  # other formats keep their name
    text = capsys.readouterr().out
    assert str(tmp_path / "plan.svg") in text and (tmp_path / "plan.svg").is_file()


def test_plot_path_is_what_matplotlib_writes():
    from rough_terrain_gym.agents.plots import plot_path

    assert plot_path("a/plan") == "a/plan.png"
    assert plot_path("plan.") == "plan.png"
    assert plot_path("plan.pdf") == "plan.pdf"
    assert plot_path(Path("p.png")) == "p.png"


def test_compare_refuses_a_bad_plot_dir_before_any_episode(capsys, monkeypatch, tmp_path):
    import rough_terrain_gym.agents.compare
    import rough_terrain_gym.agents.evaluation

    def forbidden(*args, **kwargs):
        raise AssertionError("an episode ran before --plot-dir was checked")

    monkeypatch.setattr(rough_terrain_gym.agents.compare, "evaluate", forbidden)
    monkeypatch.setattr(rough_terrain_gym.agents.evaluation, "run_episode", forbidden)
    (tmp_path / "f.txt").write_text("")
    bad = tmp_path / "f.txt" / "plots"
    start = time.perf_counter()
    assert main(["compare", "--episodes", "1", "--plot-dir", str(bad)]) == 2
    assert time.perf_counter() - start < 5.0
    _assert_one_error_line(capsys.readouterr().err, "--plot-dir")
    # called as a library, the functions refuse it before their work too
    with pytest.raises(NotADirectoryError):
        rough_terrain_gym.agents.compare.compare(1, plot_dir=str(bad))
    import rough_terrain_gym.agents.reproduce

    monkeypatch.setattr(rough_terrain_gym.agents.reproduce, "trace", forbidden)
    with pytest.raises(NotADirectoryError):
        rough_terrain_gym.agents.reproduce.reproduce_srr(1, plot_dir=str(bad))


def test_a_missing_plot_dir_is_created_with_its_parents(capsys, tmp_path):
    plots = tmp_path / "a" / "b"
    argv = ["evaluate", "SRRReconfig-v0", "--policy", "fixed", "--episodes", "1", "--plot-traces", "1"]
    assert main([*argv, "--plot-dir", str(plots), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["plots"] and all(Path(p).parent == plots and Path(p).is_file() for p in report["plots"])
    assert sorted(p.name for p in plots.iterdir()) == sorted(Path(p).name for p in report["plots"])  # no probe left


@pytest.mark.skipif(hasattr(os, "geteuid") and os.geteuid() == 0, reason="root writes in read-only folders")
def test_a_read_only_plot_dir_is_refused(capsys, no_work, tmp_path):
    folder = tmp_path / "ro"
    folder.mkdir()
    folder.chmod(0o500)
    try:
        assert main(["evaluate", "SRRReconfig-v0", "--policy", "fixed", "--plot-dir", str(folder)]) == 2
        assert main(["plan", "two_ramps", "--plot", str(folder / "plan.png")]) == 2
    finally:
        folder.chmod(0o700)
    err = capsys.readouterr().err
    assert err.count("\n") == 2 and err.count("rtg: error: --plot") == 2


def test_a_folder_that_refuses_the_probe_file_is_refused(capsys, no_work, monkeypatch, tmp_path):
    """What a read-only folder does to a non-root user (and a read-only mount to root): the
    probe file cannot be created. Simulated, so that it runs as root too."""
    import rough_terrain_gym.agents.cli

    def refuse(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(rough_terrain_gym.agents.cli.tempfile, "mkstemp", refuse)
    assert main(["compare", "--episodes", "1", "--plot-dir", str(tmp_path)]) == 2
    _assert_one_error_line(capsys.readouterr().err, "--plot-dir: cannot write in")
    assert main(["plan", "two_ramps", "--plot", str(tmp_path / "plan.png")]) == 2
    _assert_one_error_line(capsys.readouterr().err, "--plot: cannot write in")


def test_plots_without_matplotlib_are_refused_up_front(capsys, no_work, monkeypatch, tmp_path):
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # import matplotlib raises ImportError
    assert main(["reproduce", "--episodes", "1", "--plot-dir", str(tmp_path / "plots")]) == 2
    _assert_one_error_line(capsys.readouterr().err, "needs matplotlib")
    assert not (tmp_path / "plots").exists()


def _assert_one_error_line(err, message):
    """One line ending in the error: a progress bar may draw first, but it erases itself with carriage returns."""
    assert "Traceback" not in err
    assert err.count("\n") == 1 and err.endswith("\n"), f"stderr is not one line: {err!r}"
    line = err.rsplit("\r", 1)[-1]
    assert line.startswith("rtg: error: ") and message in line, f"stderr: {err!r}"


MALFORMED_PROFILES = {
    "non-numeric cell": ("x,y\n0,0\n1,abc\n2,0\n3,0\n", "non-numeric"),
    "decreasing x": ("x,y\n0,0\n2,0\n1,0\n3,0\n", "must increase strictly"),
}


@pytest.mark.parametrize("command", ["plan", "evaluate"])
@pytest.mark.parametrize("problem", sorted(MALFORMED_PROFILES))
def test_malformed_terrain_csv_is_one_line_and_exit_2(capsys, tmp_path, command, problem):
    text, message = MALFORMED_PROFILES[problem]
    path = tmp_path / "profile.csv"
    path.write_text(text)
    if command == "plan":
        argv = ["plan", str(path)]
    else:  # the same file reaches the env through --env-kwargs: make_profile must refuse it there too
        argv = ["evaluate", "HighSpeedTraverse-v0", "--episodes", "1", "--policy", "zero"]
        argv += ["--env-kwargs", json.dumps({"terrain": str(path)})]
    assert main(argv) == 2
    _assert_one_error_line(capsys.readouterr().err, message)


def test_console_script_runs_as_a_process():
    proc = subprocess.run(
        [sys.executable, "-m", "rough_terrain_gym.agents.cli", "evaluate", "Nope-v0"], capture_output=True, text=True
    )
    assert proc.returncode == 2 and "Traceback" not in proc.stderr


def test_train_with_an_unknown_env_exits_2_as_a_process():
    # The console script's path: sys.exit(main()) must carry the 2 out, and nothing may print a traceback.
    proc = subprocess.run(
        [sys.executable, "-m", "rough_terrain_gym.agents.cli", "train", "Nope-v0"], capture_output=True, text=True
    )
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    _assert_one_error_line(proc.stderr, "unknown environment id")


def test_a_closed_stdout_is_no_traceback():
    """``rtg plan ... --json | head -c 10``: the reader leaves after a few bytes of a big report."""
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "rough_terrain_gym.agents.cli",
            "plan",
            "single_hill",
            "--model",
            "point-mass",
            "--json",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    assert proc.stdout.read(10).startswith(b"{")  # more than a pipe holds follows
    proc.stdout.close()
    err = proc.stderr.read().decode()
    proc.stderr.close()
    assert proc.wait(timeout=60) == 141 and "Traceback" not in err and "Exception ignored" not in err


def test_plan_labels_its_wall_time_and_keeps_its_json_keys(capsys):
    argv = ["plan", "two_ramps", "--segments", "3", "--torques", "2"]
    assert main(argv) in (0, 1)  # 1: a trajectory failed
    first = capsys.readouterr().out.splitlines()[0]
    assert re.fullmatch(r"two_ramps: n = 3 segments, m = 2 torque levels \(planned in \d+\.\d\d s\)", first), first
    assert main([*argv, "--json"]) in (0, 1)
    payload = json.loads(capsys.readouterr().out)
    keys = {"terrain", "segments", "torques", "no_slip", "wall_time_s", "segment_sims", "physics_steps", "max", "min"}
    assert set(payload) == keys


FLAT_TRAVERSE = ["evaluate", "HighSpeedTraverse-v0", "--env-kwargs", '{"terrain": "flat"}']
"""Short episodes: full throttle crosses the flat profile in 156 steps (8 s of video)."""


def test_evaluate_records_the_first_episode_of_each_policy(capsys, tmp_path):
    pytest.importorskip("moviepy")
    pytest.importorskip("pygame")
    videos = tmp_path / "new" / "videos"
    argv = [*FLAT_TRAVERSE, "--policy", "full_throttle", "--policy", "ppo", "--episodes", "2"]
    assert main([*argv, "--video", str(videos), "--json"]) == 0
    out = capsys.readouterr().out
    assert out.count("\n") == 1  # pygame's greeting and moviepy stay off stdout
    report = json.loads(out)
    assert report["videos"] == {
        name: [str(videos / name / f"{name}-episode-0.mp4")] for name in ("full_throttle", "ppo")
    }  # --video-episodes 1: the first of the two episodes
    for (path,) in report["videos"].values():
        assert Path(path).read_bytes()[4:8] == b"ftyp"  # an mp4
    assert sorted(p.name for p in videos.iterdir()) == ["full_throttle", "ppo"]  # no probe file left
    # the scores are those of a run without videos; two episodes of one policy, and a rerun replaces them
    assert main([*argv[:-4], "--policy", "full_throttle", "--episodes", "2", "--json"]) == 0
    plain = json.loads(capsys.readouterr().out)
    assert plain["policies"]["full_throttle"] == report["policies"]["full_throttle"]
    argv = [*FLAT_TRAVERSE, "--policy", "full_throttle", "--episodes", "2", "--video", str(videos)]
    assert main([*argv, "--video-episodes", "2"]) == 0
    captured = capsys.readouterr()
    assert "videos: " in captured.out and "Overwriting" not in captured.err
    assert sorted(p.name for p in (videos / "full_throttle").iterdir()) == [
        "full_throttle-episode-0.mp4",
        "full_throttle-episode-1.mp4",
    ]


def test_video_folder_names_are_one_path_component_each():
    from rough_terrain_gym.agents.evaluation import video_folder_names

    names = video_folder_names(["cg", "ppo:runs/A/model.zip", "ppo:runs:A/model.zip", "ppo:../x"])
    assert names == {
        "cg": "cg",
        "ppo:runs/A/model.zip": "ppo_runs_A_model.zip",
        "ppo:runs:A/model.zip": "ppo_runs_A_model.zip-2",
        "ppo:../x": "ppo_.._x",
    }


@pytest.mark.parametrize("module", ["moviepy", "pygame"])
def test_video_without_moviepy_or_pygame_is_refused_up_front(capsys, no_work, monkeypatch, tmp_path, module):
    if module == "pygame":
        pytest.importorskip("moviepy")  # moviepy is asked for first
    monkeypatch.setitem(sys.modules, module, None)  # import MODULE raises ImportError
    argv = [*FLAT_TRAVERSE, "--policy", "full_throttle", "--video", str(tmp_path / "videos")]
    assert main(argv) == 2
    err = capsys.readouterr().err
    _assert_one_error_line(err, f"--video needs {module}")
    assert ("rough-terrain-gym[video]" if module == "moviepy" else "rough-terrain-gym[render]") in err
    assert not (tmp_path / "videos").exists()
    # called as a library, evaluate refuses before any episode too
    from rough_terrain_gym.agents.evaluation import evaluate

    with pytest.raises(ImportError, match=f"video_dir needs {module}"):
        evaluate("HighSpeedTraverse-v0", ["full_throttle"], 1, video_dir=tmp_path / "videos")
