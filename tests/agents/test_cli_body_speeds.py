"""``rtg plan --body-speeds`` (thesis Fig 29) and the suspension states of ``--suspension-states`` (Fig 28)."""

import json

import pytest

from rough_terrain_gym.agents.cli import MAX_BODY_SPEEDS, main, suspension_offsets
from rough_terrain_gym.envs.traverse.vehicle import VehicleParams


@pytest.fixture
def no_planning(monkeypatch):
    """A bad input must be refused before any search starts."""
    import rough_terrain_gym.planners.dfs as dfs

    def forbidden(*args, **kwargs):
        raise AssertionError("planning started before the input was checked")

    monkeypatch.setattr(dfs.DepthFirstPlanner, "plan", forbidden)
    monkeypatch.setattr(dfs, "plan_both", forbidden)
    monkeypatch.setattr(dfs, "take_off_outcome", forbidden)


BAD = [
    (["--body-speeds", "0,fast,8"], "'fast' is not a number"),
    (["--body-speeds", "0,,8"], "'' is not a number"),
    (["--body-speeds", "-1"], "-1 m/s is outside"),
    (["--body-speeds", "4,-0.5"], "-0.5 m/s is outside"),
    (["--body-speeds", "nan"], "'nan' is not a finite speed"),
    (["--body-speeds", "0,inf"], "'inf' is not a finite speed"),
    (["--body-speeds", "1e9"], "1e9 m/s is outside"),
    (["--body-speeds", ",".join(["1"] * (MAX_BODY_SPEEDS + 1))], f"at most {MAX_BODY_SPEEDS} speeds"),
]


@pytest.mark.parametrize("option, message", BAD, ids=[m for _o, m in BAD])
def test_bad_body_speeds_are_refused_in_one_line_naming_the_value(capsys, tmp_path, no_planning, option, message):
    assert main(["plan", "two_ramps", *option, "--plot", str(tmp_path / "p.png")]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and "Traceback" not in captured.err
    line = captured.err.rsplit("\r", 1)[-1]
    assert line.count("\n") == 1 and line.startswith("rtg: error: --body-speeds") and message in line, line
    assert not (tmp_path / "p.png").exists()


@pytest.mark.parametrize(
    "other, message",
    [
        (["--suspension-states", "2"], "--suspension-states and --body-speeds"),
        (["--island-scan"], "--body-speeds and --island-scan"),
        (["--model", "point-mass"], "--body-speeds and --model point-mass"),
        ([], "--body-speeds needs --plot"),
    ],
)
def test_body_speeds_is_a_mode_of_its_own_and_needs_a_plot(capsys, tmp_path, no_planning, other, message):
    plot = [] if not other else ["--plot", str(tmp_path / "p.png")]
    assert main(["plan", "two_ramps", "--body-speeds", "0,4", *other, *plot]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def test_body_speeds_plans_one_maximum_trajectory_from_each_speed(capsys, tmp_path):
    plot = tmp_path / "speeds.png"
    argv = ["plan", "flat:30", "--body-speeds", "0,6", "--segments", "10", "--torques", "4", "--plot", str(plot)]
    assert main([*argv, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["plot"] == str(plot) and plot.stat().st_size > 1000
    runs = out["runs"]
    assert [r["start_speed_m_s"] for r in runs] == [0.0, 6.0]
    assert [r["v"][0] for r in runs] == pytest.approx([0.0, 6.0], abs=1e-9)
    # Full torque on level ground: 2 tau / r = 2400 N on 607.2 kg, so v^2 grows by 2 a x; less the
    # bearings' and the wheels' share, each end speed is at most sqrt(v0^2 + 2 a x).
    p = VehicleParams.load("passenger")
    a = 2 * p.max_torque / p.wheel_radius / p.total_mass
    for r, v0 in zip(runs, (0.0, 6.0)):
        bound = (v0**2 + 2 * a * 30.0) ** 0.5
        assert r["ok"] and 0.85 * bound < r["v"][-1] <= bound


def test_suspension_states_span_the_travel_from_hanging_wheels_to_the_mount():
    p = VehicleParams.load("passenger")
    sag = 0.5 * p.body_mass * p.gravity / p.suspension_k_y  # 0.140 m for the Table 1 car
    offsets = suspension_offsets(p, 5)
    assert offsets[0] == pytest.approx(-sag) and offsets[-1] == pytest.approx(p.suspension_length - sag)
    assert 0.0 in offsets and offsets == sorted(offsets) and len(offsets) == 5
    assert suspension_offsets(p, 1) == [0.0] and suspension_offsets(p, 0) == []
    for n in range(2, 12):
        assert len(suspension_offsets(p, n)) == n and 0.0 in suspension_offsets(p, n)


@pytest.mark.parametrize(
    "other, message",
    [
        (["--island-scan"], "with --island-scan"),
        (["--model", "point-mass"], "with --model point-mass"),
        (["--between", "3"], "with --between"),
    ],
)
def test_no_slip_is_refused_where_no_planned_trajectory_takes_it(capsys, no_planning, other, message):
    assert main(["plan", "slip_hill", "--no-slip", *other]) == 2
    err = capsys.readouterr().err
    assert "--no-slip" in err and message in err and err.count("\n") == 1


def test_no_slip_plans_fail_on_the_hill_that_needs_slip(capsys):
    """Fig 39's claim, through the CLI: forbidding slip loses ``slip_hill`` both ways; allowing it crosses."""
    coarse = ["--segments", "200", "--torques", "40", "--json"]
    assert main(["plan", "slip_hill", "--no-slip", *coarse]) == 1
    constrained = json.loads(capsys.readouterr().out)
    assert constrained["no_slip"] is True
    assert constrained["max"]["ok"] is False and constrained["min"]["ok"] is False
    assert main(["plan", "slip_hill", *coarse]) == 0
    assert json.loads(capsys.readouterr().out)["no_slip"] is False
