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
    ],
)
def test_bad_input_is_one_line_and_exit_2(capsys, argv, message):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and "Traceback" not in err


def test_console_script_runs_as_a_process():
    proc = subprocess.run([sys.executable, "-m", "agents.cli", "evaluate", "Nope-v0"], capture_output=True, text=True)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
