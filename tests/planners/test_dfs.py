"""The depth-first maximum/minimum velocity planner (§3.3.3)."""

import json

import gymnasium as gym
import numpy as np
import pytest

from rough_terrain_gym import envs  # noqa: F401
from rough_terrain_gym.agents.cli import main
from rough_terrain_gym.envs.traverse.terrain import make_profile
from rough_terrain_gym.envs.traverse.vehicle import VehicleParams, VehicleSim
from rough_terrain_gym.planners.dfs import CONTROL_STEPS, DepthFirstPlanner
from rough_terrain_gym.planners.traverse_policies import DFSReplayPolicy


@pytest.fixture(scope="module")
def car():
    return VehicleParams.load("passenger")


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
    obs, _ = env.reset(seed=0)
    xs, vs = [], []
    while True:
        obs, _r, terminated, truncated, info = env.step(policy.predict(obs)[0])
        xs.append(info["x"])
        vs.append(info["vx"])
        if terminated or truncated:
            break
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
