"""The ``rtg`` command line: help, JSON output, and one-line errors on bad input."""

import json
import subprocess
import sys

import pytest

from agents.cli import build_parser, main


def test_every_subcommand_has_help(capsys):
    parser = build_parser()
    commands = parser._subparsers._group_actions[0].choices
    for name in commands:
        with pytest.raises(SystemExit) as exit_info:
            main([name, "--help"])
        assert exit_info.value.code == 0
    assert {"check", "evaluate", "bench", "reproduce"} <= set(commands)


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
    assert main(["bench", "reconfig", "--poses", "16", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert {"cg_single_us", "cg_batched_us_per_pose", "env_steps_per_s"} <= set(result)
    assert all(result[k] > 0 for k in ("cg_single_us", "cg_batched_us_per_pose", "env_steps_per_s"))


@pytest.mark.parametrize(
    "argv, message",
    [
        (["evaluate", "Nope-v0"], "unknown environment id"),
        (["evaluate", "SRRReconfig-v0", "--policy", "magic"], "unknown policy"),
        (["evaluate", "SRRReconfig-v0", "--episodes", "0"], "--episodes"),
        (["evaluate", "SRRReconfig-v0", "--env-kwargs", "{bad"], "not valid JSON"),
        (
            ["evaluate", "SRRReconfig-v0", "--episodes", "1", "--env-kwargs", '{"terrain": "moon"}'],
            "unknown SRR terrain",
        ),
        (["train", "Nope-v0"], "unknown environment id"),
        (["evaluate", "SRRReconfig-v0", "--policy", "ppo:"], "needs a path"),
        (["evaluate", "SRRReconfig-v0", "--policy", "ppo:/nonexistent/model.zip"], "does not exist"),
        (["plan", "/nonexistent/profile.csv"], "does not exist"),
        (["train", "SRRReconfig-v0", "--config", "/nonexistent.yml"], "does not exist"),
        (["train", "SRRReconfig-v0", "--resume", "/nonexistent"], "does not exist"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(capsys, argv, message):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and "Traceback" not in err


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
    proc = subprocess.run([sys.executable, "-m", "agents.cli", "evaluate", "Nope-v0"], capture_output=True, text=True)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr


def test_train_with_an_unknown_env_exits_2_as_a_process():
    # The console script's path: sys.exit(main()) must carry the 2 out, and nothing may print a traceback.
    proc = subprocess.run([sys.executable, "-m", "agents.cli", "train", "Nope-v0"], capture_output=True, text=True)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    _assert_one_error_line(proc.stderr, "unknown environment id")
