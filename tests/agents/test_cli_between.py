"""``rtg plan --between K``: profiles between the maximum and minimum trajectories."""

import json

import pytest

from rough_terrain_gym.agents.cli import main

FLAT = ["plan", "flat:30", "--segments", "30", "--torques", "10"]


@pytest.mark.parametrize("value", ["-1", "201"])
def test_a_bad_count_is_refused_naming_it(capsys, value):
    assert main([*FLAT, "--between", value]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--between" in err and value in err


def test_com_paths_needs_between_and_between_is_its_own_mode(capsys, tmp_path):
    assert main([*FLAT, "--com-paths", str(tmp_path / "c.png")]) == 2
    assert "--com-paths needs --between" in capsys.readouterr().err
    assert main([*FLAT, "--between", "2", "--island-scan"]) == 2
    assert "different kinds of run" in capsys.readouterr().err
    assert not (tmp_path / "c.png").exists()


def test_json_reports_every_profile(capsys):
    assert main([*FLAT, "--between", "2", "--json"]) == 0
    payload = json.loads(capsys.readouterr().out)
    between = payload["between"]
    assert [p["weight"] for p in between["profiles"]] == pytest.approx([1 / 3, 2 / 3])
    for entry in [*between["profiles"], between["max_replay"], between["min_replay"]]:
        assert {"ok", "failure", "failed_x", "time_s", "landings", "rear_landing_flip"} <= set(entry)
    assert between["survivors"] == sum(p["ok"] for p in between["profiles"])
    assert main([*FLAT, "--between", "2"]) == 0
    text = capsys.readouterr().out
    assert "profiles between the maximum and minimum trajectories reach the goal" in text
    assert "w = 0.333" in text and "islands of inadmissibility" in text
