"""RoverSim against geometry (planes the rover must lie flat on), against one rover at a time, and
against bad input."""

import math

import numpy as np
import pytest

from rough_terrain_gym.envs.srr.rover import RoverParams
from rough_terrain_gym.envs.srr.settle import settle_on_terrain
from rough_terrain_gym.envs.srr.sim import (
    FAILURE_NAMES,
    LOOKAHEAD_AHEAD,
    NO_FAILURE,
    TIPOVER,
    RoverSim,
)
from rough_terrain_gym.envs.srr.terrain import Heightmap, rough_terrain, scenario

PARAMS = RoverParams.from_yaml()
WEIGHT = np.array([0.0, 0.0, -PARAMS.weight])
MAX_STEP = np.radians([10.0, 10.0, 20.0, 20.0, 20.0])


def make_sim(n, force=WEIGHT):
    return RoverSim(PARAMS, n, max_step=MAX_STEP, step_length=0.1, force=force, moment=np.zeros(3))


def plane(roll_deg=0.0, pitch_deg=0.0, length=10.0):
    """A plane rising to the left by ``roll_deg`` and ahead by ``pitch_deg``."""
    xs = np.arange(-1.0, length + 1.0 + 1e-9, 0.02)
    ys = np.arange(-1.5, 1.5 + 1e-9, 0.02)
    h = np.tan(np.radians(pitch_deg)) * xs[None, :] + np.tan(np.radians(roll_deg)) * ys[:, None]
    return Heightmap(h, -1.0, -1.5, 0.02, name=f"plane:{roll_deg}:{pitch_deg}")


def test_on_a_plane_the_body_lies_parallel_to_it_and_the_differential_stays_centred():
    # Equal shoulders on a plane: all four rims touch the same plane, so the body takes its slope.
    sim = make_sim(3)
    terrains = [plane(0.0, 0.0), plane(12.0, 0.0), plane(0.0, -9.0)]
    sim.place([0, 1, 2], terrains, np.tile(PARAMS.joint_nominal, (3, 1)))
    assert np.all(sim.failure == NO_FAILURE)
    roll, pitch, delta = sim.pose[:, 1], sim.pose[:, 2], sim.pose[:, 3]
    # Roll and pitch as the plane's, in the env's senses (left side up, nose up positive).
    assert roll == pytest.approx([0.0, math.radians(12.0), 0.0], abs=1e-6)
    assert pitch == pytest.approx([0.0, 0.0, math.radians(-9.0)], abs=1e-6)
    assert delta == pytest.approx(0.0, abs=1e-6)
    # The contacts lie on the ground, the lookahead reads the plane's rise ahead.
    for i, terrain in enumerate(terrains):
        ground = terrain.height(sim.contacts[i, :, 0], sim.contacts[i, :, 1])
        assert sim.contacts[i, :, 2] == pytest.approx(ground, abs=1e-6)
    ahead = np.tan(np.radians(-9.0)) * np.array(LOOKAHEAD_AHEAD)
    mean_contact_x = sim.contacts[2, :, 0].mean()
    centre = sim.lookahead[2].reshape(len(LOOKAHEAD_AHEAD), 3)[:, 1]
    assert centre == pytest.approx(ahead - np.tan(np.radians(-9.0)) * mean_contact_x, abs=1e-6)


def test_on_level_ground_the_force_angles_are_left_right_symmetric():
    sim = make_sim(1)
    sim.place([0], [scenario("flat")], PARAMS.joint_nominal[None])
    gamma = sim.stability_angles[0]  # axes FL-FR, FR-RR, RR-RL, RL-FL
    # The arm's small lateral offset is zero at yaw 0, and the body CoM sits 0.5 mm off the axis.
    assert gamma[1] == pytest.approx(gamma[3], abs=math.radians(0.2))
    assert np.all(gamma > 0)


def test_a_batch_is_its_rovers_stepped_one_at_a_time_bit_for_bit():
    n = 6
    terrains = [rough_terrain(s, 0.7) for s in range(n)]
    rng = np.random.default_rng(3)
    batch = make_sim(n)
    batch.place(np.arange(n), terrains, np.tile(PARAMS.joint_nominal, (n, 1)))
    singles = [make_sim(1) for _ in range(n)]
    for i, sim in enumerate(singles):
        sim.place([0], [terrains[i]], PARAMS.joint_nominal[None])
    commanded = np.array([True, True, False, True, True])
    for _ in range(15):
        targets = batch.joints + rng.uniform(-0.4, 0.4, (n, 5))
        batch.step(targets, commanded)
        for i, sim in enumerate(singles):
            sim.step(targets[i : i + 1], commanded)
    for name in ("x", "joints", "pose", "contacts", "com", "stability_angles", "failure", "lookahead", "move"):
        got = getattr(batch, name)
        want = np.concatenate([getattr(sim, name) for sim in singles])
        assert np.array_equal(got, want), name


def test_joints_move_within_their_rate_limits_and_uncommanded_joints_hold():
    sim = make_sim(2)
    sim.place([0, 1], [scenario("flat")] * 2, np.tile(PARAMS.joint_nominal, (2, 1)))
    start = sim.joints.copy()
    targets = start + np.array([[1.0, -1.0, 1.0, -1.0, 1.0], [0.01, 0.0, 0.0, 0.0, 0.0]])
    commanded = np.array([True, True, False, True, True])
    sim.step(targets, commanded)
    moves = np.clip(targets - start, -MAX_STEP, MAX_STEP) * commanded
    assert np.array_equal(sim.move, moves)
    assert np.array_equal(sim.joints, start + moves)
    assert sim.x == pytest.approx([0.1, 0.1]) and sim.y == pytest.approx([0.0, 0.0])


def test_only_listed_rovers_step():
    sim = make_sim(3)
    sim.place([0, 1, 2], [scenario("flat")] * 3, np.tile(PARAMS.joint_nominal, (3, 1)))
    sim.step(sim.joints[[2, 0]], np.ones(5, bool), rovers=[2, 0])
    assert list(sim.x) == pytest.approx([0.1, 0.0, 0.1])


def test_a_rover_pushed_over_tips_and_says_so():
    sim = make_sim(1, force=WEIGHT + np.array([0.0, 900.0, 0.0]))  # eight times its weight sideways
    sim.place([0], [scenario("flat")], PARAMS.joint_nominal[None])
    assert sim.failure[0] == TIPOVER and FAILURE_NAMES[TIPOVER] == sim.failure_name(0) == "tipover"
    assert sim.stability_angles[0].min() <= 0.0


def test_the_settle_agrees_with_settle_on_terrain():
    terrain = rough_terrain(11, 0.5)
    sim = make_sim(1)
    sim.place([0], [terrain], PARAMS.joint_nominal[None])
    # settle_on_terrain starts from its own height guess; Newton converges to the same contacts.
    pose = settle_on_terrain(PARAMS, terrain, 0.0, 0.0, 0.0, PARAMS.joint_nominal)
    assert sim.pose[0] == pytest.approx([pose.position[2], pose.roll, pose.pitch, pose.delta], abs=1e-8)
    assert sim.contacts[0] == pytest.approx(pose.contacts, abs=1e-8)


def test_terrains_of_every_size_share_the_buffer_and_read_back_exactly():
    sim = make_sim(3)
    small = Heightmap(np.full((30, 700), 0.01), -1.0, -0.3, 0.02, name="small")
    sim.place([0, 1, 2], [small, rough_terrain(1, 0.3), small], np.tile(PARAMS.joint_nominal, (3, 1)))
    big = Heightmap(np.zeros((200, 1000)), -1.0, -2.0, 0.02, name="big")  # every slot grows
    sim.place([1], [big], PARAMS.joint_nominal[None])
    assert np.array_equal(sim.terrain(0).heights, small.heights)
    assert np.array_equal(sim.terrain(1).heights, big.heights)
    assert sim.terrain(2).name == "small" and sim.terrain(1).resolution == 0.02


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"num_rovers": 0}, "num_rovers"),
        ({"num_rovers": True}, "num_rovers"),
        ({"max_step": np.zeros(5)}, "max_step"),
        ({"max_step": np.ones(4)}, "max_step"),
        ({"step_length": -0.1}, "step_length"),
        ({"force": [0.0, math.nan, 0.0]}, "force"),
        ({"moment": [0.0, 0.0]}, "moment"),
    ],
)
def test_bad_settings_are_refused_by_name(kwargs, match):
    settings = {"num_rovers": 2, "max_step": MAX_STEP, "step_length": 0.1, "force": WEIGHT, "moment": np.zeros(3)}
    settings.update(kwargs)
    n = settings.pop("num_rovers")
    with pytest.raises(ValueError, match=match):
        RoverSim(PARAMS, n, **settings)


def test_bad_calls_are_refused_by_name():
    sim = make_sim(2)
    flat = scenario("flat")
    with pytest.raises(RuntimeError, match="place"):
        sim.step(sim.joints, np.ones(5, bool))
    for rovers in ([0, 0], [2], [-1], [0.5]):
        with pytest.raises(ValueError, match="rover"):
            sim.place(rovers, [flat] * len(rovers), np.tile(PARAMS.joint_nominal, (len(rovers), 1)))
    with pytest.raises(ValueError, match="one terrain"):
        sim.place([0, 1], [flat], np.tile(PARAMS.joint_nominal, (2, 1)))
    with pytest.raises(ValueError, match="finite"):
        sim.place([0], [flat], np.full((1, 5), math.nan))
    sim.place([0, 1], [flat, flat], np.tile(PARAMS.joint_nominal, (2, 1)))
    with pytest.raises(ValueError, match="shape"):
        sim.step(sim.joints[:1], np.ones(5, bool))
    with pytest.raises(RuntimeError, match="placed"):
        make_sim(1).terrain(0)
