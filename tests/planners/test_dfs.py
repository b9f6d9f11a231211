"""The depth-first maximum/minimum velocity planner (§3.3.3)."""

import json

import gymnasium as gym
import numpy as np
import pytest

from rough_terrain_gym import envs  # noqa: F401
from rough_terrain_gym.agents.cli import main
from rough_terrain_gym.envs.traverse.terrain import make_profile
from rough_terrain_gym.envs.traverse.vehicle import VehicleParams, VehicleSim
from rough_terrain_gym.planners.dfs import CONTROL_STEPS, FLIGHT_TORQUES, DepthFirstPlanner
from rough_terrain_gym.planners.traverse_policies import DFSReplayPolicy


@pytest.fixture(scope="module")
def car():
    return VehicleParams.load("passenger")


def replayed(env, policy):
    """Run ``policy`` from ``env.reset(seed=0)`` to the end: the body's x and speed at every
    step, and the last info."""
    obs, _ = env.reset(seed=0)
    xs, vs = [], []
    while True:
        obs, _r, terminated, truncated, info = env.step(policy.predict(obs)[0])
        xs.append(info["x"])
        vs.append(info["vx"])
        if terminated or truncated:
            return xs, vs, info


def test_on_flat_ground_max_is_full_torque_and_min_crawls(car):
    flat = make_profile("flat:40")
    top = DepthFirstPlanner(car, flat, segments=40, torques=10).plan("max")
    low = DepthFirstPlanner(car, flat, segments=40, torques=10).plan("min")
    assert top.ok and low.ok
    assert all(t == car.max_torque for t in top.torque)
    assert np.all(np.diff(top.v) > 0)  # accelerating all the way
    assert max(low.v) < 2.0 and top.v[-1] > 8.0  # ten levels: the crawl is coarse


def test_stored_states_replay_exactly(car):
    planner = DepthFirstPlanner(car, make_profile("single_hill"), segments=60, torques=12)
    traj = planner.plan("max")
    assert traj.ok
    sim = VehicleSim(car, planner.terrain, planner.sim.dt)
    sim.set_state(traj.states[0])
    flying = False
    for k, torque in enumerate(traj.torque):
        state = sim.get_state()
        if state[0] < planner.boundaries[k + 1]:
            failure, end, _flew, _steps, flying = planner.cross(state, torque, planner.boundaries[k + 1], flying)
            assert failure is None
            sim.set_state(end)
        np.testing.assert_array_equal(sim.get_state(), traj.states[k + 1])


def test_replay_through_the_env_reproduces_the_trajectory(car):
    env = gym.make("rough_terrain_gym:HighSpeedTraverse-v0", control_hz=1.0 / (CONTROL_STEPS * 0.002))
    env.reset(seed=0)
    planner = DepthFirstPlanner(
        car, env.unwrapped.profile, segments=100, torques=20, initial_state=env.unwrapped.sim.get_state()
    )
    traj = planner.plan("max")
    policy = DFSReplayPolicy(
        planner.boundaries, np.array(traj.torque), planner.terrain.goal_x, car.max_torque, car.bearing_damping
    )
    xs, vs, info = replayed(env, policy)
    assert info["success"]
    # Every stored boundary state is a state the env passed through, bit for bit.
    np.testing.assert_array_equal(np.interp(traj.x[1:], xs, vs), traj.v[1:])


def test_an_unreachable_goal_says_where_and_why(car):
    wall = make_profile("incline:40")
    traj = DepthFirstPlanner(car, wall, segments=30, torques=8, max_segment_sims=3000).plan("max")
    assert not traj.ok and traj.failure in ("rearward", "stall", "pitch")
    assert traj.failed_x is not None and 10.0 <= traj.failed_x <= 30.0  # on the 40 deg face


def test_rtg_plan_json(capsys, tmp_path):
    plot = tmp_path / "plan.png"
    code = main(["plan", "two_ramps", "--segments", "40", "--torques", "8", "--json", "--plot", str(plot)])
    report = json.loads(capsys.readouterr().out)
    assert code == 0 and plot.stat().st_size > 10_000
    assert {"terrain", "segments", "torques", "wall_time_s", "max", "min"} <= set(report)
    for kind in ("max", "min"):
        assert {"x", "v", "torque", "airborne", "ok"} <= set(report[kind])
        assert len(report[kind]["x"]) == len(report[kind]["v"]) == len(report[kind]["torque"]) + 1


def test_rtg_plan_bad_terrain_is_one_line(capsys):
    assert main(["plan", "volcano"]) == 2
    err = capsys.readouterr().err
    assert "unknown terrain" in err and err.count("\n") == 1


def test_two_ramps_have_an_island_of_inadmissibility(car):
    """Figs 31–33: slow, the car jumps the first ramp and lands before the second; fast, it leaps
    the second; in between it lands on the second ramp's face and fails."""
    from rough_terrain_gym.planners.dfs import island_scan

    scan = island_scan(car, make_profile("two_ramps"), np.arange(8.0, 22.0, 1.0))
    assert scan["islands"], scan
    band = scan["islands"][0]
    assert 8.0 < band["from"] <= band["to"] < 21.0
    assert "body_contact" in band["failures"]


def test_single_hill_max_trajectory_leaves_the_ground(car):
    traj = DepthFirstPlanner(car, make_profile("single_hill"), segments=200, torques=20).plan("max")
    assert traj.ok and sum(traj.airborne) > 0


def test_different_suspension_states_give_similar_max_trajectories(car):
    """Fig 28: the same body state, other suspension states: not the same curve, a similar one."""
    hill = make_profile("single_hill")
    base = DepthFirstPlanner(car, hill, segments=120, torques=12, start_speed=8.0)
    curves = []
    for offset in (-0.02, 0.0, 0.02):
        state = base.initial_state.copy()
        state[[7, 13]] += offset  # both wheels 2 cm up or down relative to the body
        state[[10, 16]] += 30.0 * offset  # and moving at 0.6 m/s
        traj = DepthFirstPlanner(car, hill, segments=120, torques=12, initial_state=state).plan("max")
        assert traj.ok
        curves.append(np.interp(np.linspace(5.0, 95.0, 50), traj.x, traj.v))
    spread = np.max(curves, axis=0) - np.min(curves, axis=0)
    assert spread.max() > 1e-3  # they differ
    assert spread.max() < 0.15 * np.max(curves)  # but keep one shape


def test_single_hill_min_trajectory_needs_a_running_start(car):
    """Fig 39: the big hill's face is steeper than full torque holds, so the minimum trajectory
    gathers speed before it, well above its crawl on the flat."""
    traj = DepthFirstPlanner(car, make_profile("single_hill"), segments=200, torques=40).plan("min")
    assert traj.ok
    x, v = np.array(traj.x), np.array(traj.v)
    crawl = v[(x > 2.0) & (x < 10.0)].max()
    run_up = v[(x > 15.0) & (x < 27.0)].max()
    assert run_up > 2.0 * crawl


def test_point_mass_profile_lies_above_the_constrained_nine_dof_one(car):
    """Figs 44–45: kept to no slip and constant contact, the nine-DOF vehicle must go slower than
    the point mass: load transfer and the three masses' interaction cost it speed."""
    from rough_terrain_gym.planners.point_mass import time_optimal_profile

    hill = make_profile("single_hill")
    constrained = DepthFirstPlanner(car, hill, segments=300, torques=40, no_slip=True, no_flight=True).plan("max")
    assert constrained.ok and not any(constrained.airborne)
    point_mass = time_optimal_profile(car, hill)
    xs = np.linspace(2.0, 98.0, 200)
    nine_dof = np.interp(xs, constrained.x, constrained.v)
    pm = np.interp(xs, point_mass.x, point_mass.v)
    assert np.mean(pm >= nine_dof) > 0.8
    assert np.mean(pm - nine_dof) > 0.5  # m/s


# ---------------------------------------------------------------------- refinements (issue 18)
REFINED = {"flight_torque": "level", "rescue": "graded"}


@pytest.fixture(scope="module")
def traverse_suite():
    from rough_terrain_gym.agents.suites import load_suite

    return load_suite("traverse-test-v0")


def _suite_planner(suite, episode_id, **options):
    """The planner of ``dfs``'s ``plan_for`` for one suite episode, and its env (reset into it)."""
    (ep,) = [e for e in suite.episodes if e.id == episode_id]
    env = suite.make_env()
    env.reset(seed=ep.seed, options=ep.reset_options())
    return ep, env, DepthFirstPlanner.from_env(env, **options)


def test_default_options_plan_bit_for_bit_as_before(traverse_suite):
    """rough-0.5-1's maximum needs seven rescues and leaves the ground: the options named at their
    defaults give the same plan, and it is the plan the frozen suite recorded before they existed."""
    from rough_terrain_gym.agents.evaluation import run_episode

    ep, env, planner = _suite_planner(traverse_suite, "rough-0.5-1")
    default = planner.plan("max")
    named = _suite_planner(traverse_suite, "rough-0.5-1", flight_torque="thesis", rescue="full")[2].plan("max")
    assert default.ok and sum(default.airborne) > 0
    assert named.torque == default.torque and named.segment_sims == default.segment_sims
    assert len(named.states) == len(default.states)
    for a, b in zip(named.states, default.states):
        np.testing.assert_array_equal(a, b)
    assert default.time_s == pytest.approx(ep.dfs.time_s, abs=1e-9)
    policy = DFSReplayPolicy(
        planner.boundaries[: len(default.torque) + 1],
        np.array(default.torque),
        planner.terrain.goal_x,
        planner.params.max_torque,
        planner.params.bearing_damping,
    )
    replayed_return = run_episode(env, policy, ep.seed, options=ep.reset_options()).episode_return
    assert replayed_return == pytest.approx(ep.dfs.episode_return, rel=1e-9)  # the last digits: library versions


def test_level_flight_torque_changes_the_plan_only_where_it_flies(car):
    hill = make_profile("single_hill")
    thesis = DepthFirstPlanner(car, hill, segments=200, torques=20).plan("max")
    level = DepthFirstPlanner(car, hill, segments=200, torques=20, flight_torque="level").plan("max")
    first = thesis.airborne.index(True)  # no wheel leaves the ground before this segment
    assert level.torque[:first] == thesis.torque[:first]
    for a, b in zip(level.states[: first + 1], thesis.states[: first + 1]):
        np.testing.assert_array_equal(a, b)
    assert not all(np.array_equal(a, b) for a, b in zip(level.states, thesis.states))  # it did fly
    assert level.ok and level.time_s <= thesis.time_s
    # On the ground all the way, the two rules are one.
    flat = make_profile("flat:40")
    grounded = [DepthFirstPlanner(car, flat, 40, 10, flight_torque=rule).plan("max") for rule in FLIGHT_TORQUES]
    assert not any(grounded[0].airborne) and grounded[0].torque == grounded[1].torque
    for a, b in zip(*(t.states for t in grounded)):
        np.testing.assert_array_equal(a, b)


def test_refined_plans_replay_exactly_through_the_env(car):
    """The replay applies the planner's flight rule from the float32 observation, as the planner
    does: the env passes through every stored boundary state, in the planned time."""
    env = gym.make("rough_terrain_gym:HighSpeedTraverse-v0", terrain="single_hill")
    env.reset(seed=0)
    base = env.unwrapped
    planner = DepthFirstPlanner(
        car,
        base.profile,
        segments=150,
        torques=20,
        dt=base.dt,
        initial_state=base.sim.get_state(),
        control_steps=base.substeps,
        **REFINED,
    )
    traj = planner.plan("max")
    assert traj.ok and sum(traj.airborne) > 0 and traj.flight_torque == "level"
    policy = DFSReplayPolicy(
        planner.boundaries,
        np.array(traj.torque),
        planner.terrain.goal_x,
        car.max_torque,
        car.bearing_damping,
        traj.flight_torque,
    )
    xs, vs, info = replayed(env, policy)
    assert info["success"]
    assert len(xs) * base.control_dt == pytest.approx(traj.time_s, abs=1e-9)
    np.testing.assert_array_equal(np.interp(traj.x[1:], xs, vs), traj.v[1:])


def test_refined_options_never_lose_an_episode_the_default_plan_crosses(traverse_suite):
    """Every traverse-test-v0 episode whose default plan replays to the goal: the ``dfs_refined``
    policy reaches it too, at most one control interval later (in practice never later), and
    the rough difficulty-0.5 profiles (issue 18: 9-14 % left on the table) all together gain."""
    import dataclasses

    from rough_terrain_gym.agents.suites import run_suite

    crossed = tuple(ep for ep in traverse_suite.episodes if ep.dfs.feasible)
    assert len(crossed) >= 20
    records = run_suite(dataclasses.replace(traverse_suite, episodes=crossed), "dfs_refined")
    env = traverse_suite.make_env()
    control_dt = env.unwrapped.control_dt
    env.close()
    for record in records:
        assert record["success"], record
        assert record["time_s"] <= record["dfs_time_s"] + control_dt + 1e-9, record
    rough = [r for r in records if r["difficulty"] == 0.5]
    assert len(rough) == 5
    assert sum(r["time_s"] for r in rough) <= 0.96 * sum(r["dfs_time_s"] for r in rough)


def test_bad_option_values_are_refused_by_name(car):
    from rough_terrain_gym.planners.dfs import plan_both

    hill = make_profile("single_hill")
    with pytest.raises(ValueError, match=r"flight_torque .*'full'"):
        DepthFirstPlanner(car, hill, flight_torque="full")
    with pytest.raises(ValueError, match=r"rescue .*'level'"):
        DepthFirstPlanner(car, hill, rescue="level")
    with pytest.raises(ValueError, match=r"rescue .*None"):
        DepthFirstPlanner(car, hill, rescue=None)
    with pytest.raises(ValueError, match=r"rescue .*'Graded'"):
        plan_both(car, hill, segments=4, torques=2, rescue="Graded")
    with pytest.raises(ValueError, match=r"flight_torque .*'ballistic'"):
        DFSReplayPolicy(np.arange(3.0), np.zeros(2), 2.0, car.max_torque, car.bearing_damping, "ballistic")


def test_rtg_plan_with_both_refinements(capsys, car):
    argv = ["plan", "single_hill", "--flight-torque", "level", "--rescue", "graded", "--json"]
    assert main(argv) == 0
    report = json.loads(capsys.readouterr().out)
    assert {"terrain", "segments", "torques", "wall_time_s", "max", "min"} <= set(report)
    assert report["max"]["ok"] and report["min"]["ok"]
    default = DepthFirstPlanner(car, make_profile("single_hill"), 600, 80).plan("max")
    assert report["max"]["time_s"] <= default.time_s
    # The flags refine the depth-first search; the island scan and the bare point mass run none.
    for argv in (
        ["plan", "single_hill", "--island-scan", "--rescue", "graded"],
        ["plan", "single_hill", "--model", "point-mass", "--flight-torque", "level"],
        ["plan", "single_hill", "--flight-torque", "full"],
    ):
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and ("refines the depth-first search" in err or "invalid choice" in err), err
