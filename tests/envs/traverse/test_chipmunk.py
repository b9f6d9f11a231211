"""The compiled physics loop against pymunk's own cffi calls: the same numbers, bit for bit."""

import copy
import pickle

import numpy as np
import pymunk
import pytest
from numba import njit

from rough_terrain_gym.envs.traverse import chipmunk
from rough_terrain_gym.envs.traverse.chipmunk import FIELDS, load_word, store_word
from rough_terrain_gym.envs.traverse.terrain import make_profile
from rough_terrain_gym.envs.traverse.vehicle import VehicleParams, VehicleSim

CAR = VehicleParams.load("passenger")


@njit
def _read(address, index):
    return load_word(address, index)


@njit
def _write(address, index, value):
    store_word(address, index, value)


def test_the_body_layout_is_found_on_this_pymunk_and_agrees_with_its_getters_and_setters():
    layout = chipmunk.body_layout()
    assert layout is not None, f"pymunk {pymunk.version}: chipmunk's cpBody layout was not recognized"
    assert len(layout) == len(FIELDS) == len(set(layout))
    assert all(0 <= k < chipmunk.PROBE_WORDS for k in layout)
    offset = dict(zip(FIELDS, layout))
    body = pymunk.Body(5.0, 7.0)
    body.angle, body.position, body.velocity, body.angular_velocity = 0.25, (1.5, -2.5), (3.25, 4.75), -6.5
    h = chipmunk.address(body._body)
    read = {name: _read(h, offset[name]) for name in ("px", "py", "vx", "vy", "angle", "spin")}
    assert read == {"px": 1.5, "py": -2.5, "vx": 3.25, "vy": 4.75, "angle": 0.25, "spin": -6.5}
    _write(h, offset["fx"], 10.5)
    _write(h, offset["fy"], -11.25)
    _write(h, offset["torque"], 12.125)
    assert tuple(body.force) == (10.5, -11.25) and body.torque == 12.125
    # A write lands in its own field and nowhere else.
    assert (tuple(body.position), tuple(body.velocity), body.angle) == ((1.5, -2.5), (3.25, 4.75), 0.25)


def _drive(sims, torques, steps=25):
    """Step every sim with the same torques; assert they stay bit-identical; return the last."""
    for torque in torques:
        slips = [sim.advance(torque, steps) for sim in sims]
        states = [sim.get_state() for sim in sims]
        for sim, slip, state in zip(sims[1:], slips[1:], states[1:]):
            assert slip == slips[0]
            assert np.array_equal(state, states[0])
            assert np.array_equal(sim.diag, sims[0].diag)
            assert sim.contact_data == sims[0].contact_data
            assert sim.energy_parts() == sims[0].energy_parts()
    return sims[0]


@pytest.mark.parametrize("terrain", ["single_hill", "two_ramps", "hill_ditch", "rough:1000003:1"])
def test_the_compiled_loop_computes_what_the_cffi_loop_does_bit_for_bit(terrain):
    sims = [VehicleSim(CAR, make_profile(terrain), compiled=c) for c in (True, False)]
    assert [sim.runs_compiled for sim in sims] == [True, False]
    for sim in sims:
        sim.place(0.0, speed=5.0)
    rng = np.random.default_rng(7)
    torques = rng.uniform(-CAR.max_torque, CAR.max_torque, size=(300, 2))
    torques[:100] = CAR.max_torque  # full throttle first: jumps and landings
    last = _drive(sims, torques)
    assert last.time == pytest.approx(300 * 25 * last.dt)


def test_body_contact_seen_through_chipmunk_callback_from_compiled_code():
    """The body landing on the ground: chipmunk calls pymunk's Python callback from inside the
    compiled loop, and the rims' hard contacts resolve as in pymunk's own step."""
    sims = [VehicleSim(CAR, make_profile("flat"), compiled=c) for c in (True, False)]
    for sim in sims:
        sim.place(20.0)
        state = sim.get_state()
        state[2] = 1.2  # nose up 69 deg, a metre up: it falls onto its tail
        state[1::6] += 1.0
        sim.set_state(state)
    last = _drive(sims, [np.zeros(2)] * 60)
    assert last.contact_data["body_contact"]


def test_a_copy_steps_its_own_bodies_never_the_original():
    sim = VehicleSim(CAR, make_profile("single_hill"))
    sim.place(0.0, speed=3.0)
    sim.advance(np.full(2, 300.0), 50)
    for twin in (copy.deepcopy(sim), pickle.loads(pickle.dumps(sim))):
        assert twin.runs_compiled
        assert not set(twin._body_addresses) & set(sim._body_addresses)
        before = sim.get_state()
        twin.advance(np.full(2, 600.0), 200)
        assert np.array_equal(sim.get_state(), before)  # the original did not move
        reference = copy.deepcopy(sim)
        sim_slip, reference_slip = sim.advance(np.zeros(2), 10), reference.advance(np.zeros(2), 10)
        assert sim_slip == reference_slip and np.array_equal(sim.get_state(), reference.get_state())


def test_without_a_recognized_layout_the_cffi_loop_runs(monkeypatch):
    monkeypatch.setattr(chipmunk, "body_layout", lambda: None)
    sim = VehicleSim(CAR, make_profile("flat"))
    assert not sim.runs_compiled
    reference = VehicleSim(CAR, make_profile("flat"), compiled=False)
    for s in (sim, reference):
        s.place(5.0)
    _drive([sim, reference], [np.full(2, 200.0)] * 20)


def test_set_state_then_step_matches_a_fresh_sim():
    """States set from outside are what the compiled loop reads next (nothing cached)."""
    rng = np.random.default_rng(3)
    a, b = (VehicleSim(CAR, make_profile("two_ramps"), compiled=c) for c in (True, False))
    for _ in range(5):
        a.place(float(rng.uniform(0, 20)), speed=float(rng.uniform(0, 15)))
        state = a.get_state()
        state[[0, 6, 12]] += rng.uniform(-0.01, 0.01, 3)
        a.set_state(state)
        b.set_state(state)
        assert np.array_equal(a.get_state(), b.get_state())
        _drive([a, b], rng.uniform(-600, 600, size=(10, 2)))


def test_space_step_through_its_address_is_chipmunks_step():
    """Two free bodies, one stepped by pymunk, one through the compiled call: the same motion."""
    spaces, bodies = [], []
    for _ in range(2):
        space = pymunk.Space()
        space.gravity = (0.0, -9.81)
        body = pymunk.Body(1.0, 1.0)
        body.velocity, body.angular_velocity = (3.0, 4.0), 2.0
        space.add(body)
        spaces.append(space)
        bodies.append(body)

    @njit
    def steps(function, space, dt, n):
        for _ in range(n):
            chipmunk.space_step(function, space, dt)

    for _ in range(100):
        spaces[0].step(0.01)
    steps(chipmunk.step_function_address(), chipmunk.address(spaces[1]._space), 0.01, 100)
    assert tuple(bodies[0].position) == tuple(bodies[1].position)
    assert tuple(bodies[0].velocity) == tuple(bodies[1].velocity)
    assert bodies[0].angle == bodies[1].angle
    assert bodies[1].angle == pytest.approx(2.0, abs=1e-12)
