"""scripts/traverse-diagnose.py: the DFS plan's own torques and crossings, seen through it."""

import re

import pytest


@pytest.fixture(scope="module")
def diagnose(load_script):
    return load_script("traverse-diagnose")


def test_dfs_driving_its_own_plan_applies_the_plans_torque_and_crosses(diagnose, capsys):
    diagnose.torques("dfs", "single_hill-0")
    lines = capsys.readouterr().out.splitlines()
    assert lines[-1] == "single_hill-0: success"
    pairs = [re.search(r"policy\s+(\S+)\s+DFS\s+(\S+)", line).groups() for line in lines[:-1]]
    assert len(pairs) > 20 and all(policy == dfs for policy, dfs in pairs)


def test_rough_training_profiles_count_both_policies(diagnose, capsys):
    diagnose.rough_train("full_throttle", 0.1, 2)
    out = capsys.readouterr().out
    match = re.fullmatch(r"rough 0.1 training profiles: full_throttle (\d) of 2, dfs (\d) of 2\n", out)
    assert match and int(match[2]) >= int(match[1])
