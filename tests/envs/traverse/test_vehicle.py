"""The planar vehicle against physics: static sag, ballistic flight, friction limits, energy, dt."""

import math

import numpy as np
import pytest

from envs.traverse.terrain import make_profile
from envs.traverse.vehicle import D_COMPRESSION, D_CONTACT, D_DEF_Y, VehicleParams, VehicleSim

DT = 0.002


@pytest.fixture(scope="module")
def car():
    return VehicleParams.load("passenger")


def system_com(sim):
    p = sim.params
    s = sim.get_state()
    m = np.array([p.body_mass, p.wheel_mass, p.wheel_mass])
    x = np.array([s[0], s[6], s[12]])
    y = np.array([s[1], s[7], s[13]])
    vx = np.array([s[3], s[9], s[15]])
    vy = np.array([s[4], s[10], s[16]])
    return m @ x / m.sum(), m @ y / m.sum(), m @ vx / m.sum(), m @ vy / m.sum()


@pytest.mark.parametrize("vehicle_set", ["passenger", "mars_rover"])
def test_static_sag_is_load_over_stiffness(vehicle_set):
    p = VehicleParams.load(vehicle_set)
    sim = VehicleSim(p, make_profile("flat"), DT)
    sim.place(20.0)
    state = sim.get_state()
    state[1] += 0.05  # start the body 5 cm off its equilibrium and let the damping settle it
    sim.set_state(state)
    for _ in range(int(8.0 / DT)):
        sim.step(np.zeros(2))
    suspension = 0.5 * p.body_mass * p.gravity / p.suspension_k_y
    tire = 0.5 * p.total_mass * p.gravity / p.tire_k
    np.testing.assert_allclose(sim.diag[:, D_DEF_Y], suspension, rtol=0.02)
    np.testing.assert_allclose(sim.diag[:, D_COMPRESSION], tire, rtol=0.02)


def test_ballistic_flight_keeps_horizontal_velocity_and_follows_the_parabola(car):
    sim = VehicleSim(car, make_profile("flat"), DT)
    sim.place(20.0, speed=12.0)
    state = sim.get_state()
    state[[1, 7, 13]] += 30.0  # high above the ground
    state[[4, 10, 16]] += 3.0  # moving up
    state[5] = 0.4  # and tumbling, so the body and wheels trade momentum inside the system
    sim.set_state(state)
    x0, y0, vx0, vy0 = system_com(sim)
    for k in range(1, 501):
        sim.step(np.zeros(2))
        t = k * DT
        x, y, vx, vy = system_com(sim)
        assert sim.diag[:, D_CONTACT].sum() == 0
        assert vx == pytest.approx(vx0, rel=0.01)
        assert x == pytest.approx(x0 + vx0 * t, abs=0.01)
        # Symplectic Euler lags the exact parabola by g t dt / 2: 1 cm after 1 s at dt = 2 ms.
        assert y == pytest.approx(y0 + vy0 * t - 0.5 * car.gravity * t * t, abs=0.012)


def test_full_torque_climbs_20_degrees_from_rest_but_not_40(car):
    results = {}
    for angle in (20, 40):
        sim = VehicleSim(car, make_profile(f"incline:{angle}"), DT)
        sim.place(25.0)  # on the slope, at rest
        x0 = sim.get_state()[0]
        for _ in range(int(8.0 / DT)):
            sim.step(np.full(2, car.max_torque))
        results[angle] = sim.get_state()[0] - x0
    assert results[20] > 5.0  # climbing
    assert results[40] < 0.0  # tan 40 deg > mu: it slides back whatever the torque
    # And torque alone holds the car on at most asin(2 tau / (W r)).
    limit = math.degrees(math.asin(2 * car.max_torque / (car.total_mass * car.gravity * car.wheel_radius)))
    assert 20.0 < limit < math.degrees(math.atan(car.mu))


def test_without_damping_energy_grows_under_one_percent_in_10_s(car):
    p = VehicleParams.load("passenger", suspension_c=0.0, tire_c=0.0, bearing_damping=0.0)
    sim = VehicleSim(p, make_profile("single_hill"), DT)
    sim.place(-5.0, speed=8.0)
    state = sim.get_state()
    state[[1, 7, 13]] += 0.05  # drop it a little so the springs work
    sim.set_state(state)
    e0 = sim.energy()  # potential energy from y = 0, the profile's lowest point
    assert e0 > 2e4  # about 20 kJ of motion and 8 kJ of height: a scale the 1 % is of
    worst = 0.0
    for _ in range(int(10.0 / DT)):
        sim.step(np.zeros(2))
        worst = max(worst, sim.energy() - e0)
    assert worst <= 0.01 * e0


def first_landing(dt, speed=14.0):
    car = VehicleParams.load("passenger")
    sim = VehicleSim(car, make_profile("two_ramps"), dt)
    sim.place(10.0, speed=speed)
    flying = False
    for _ in range(int(4.0 / dt)):
        sim.step(np.zeros(2))
        contact = sim.diag[:, D_CONTACT].sum()
        if contact == 0:
            flying = True
        elif flying:
            return sim.get_state()[0]
    raise AssertionError("the vehicle never left the ground")


def test_dt_convergence_of_a_jumps_landing_point():
    """dt = 2 ms against 1 ms: the landing point of the first ramp's jump (7.4 m past its lip)
    moves under 1 cm (0.4 mm measured; 4 ms moves it 2 cm)."""
    coarse, fine = first_landing(0.002), first_landing(0.001)
    assert fine > 30.0  # it did jump the ramp, which ends at x = 28 m
    assert abs(coarse - fine) < 0.01
    # The stiffest spring, the suspension's 1.87e6 N/m on a 36.6 kg wheel: sqrt(k/m) dt = 0.45,
    # inside symplectic Euler's stability limit of 2.
    car = VehicleParams.load("passenger")
    assert math.sqrt(car.suspension_k_x / car.wheel_mass) * 0.002 == pytest.approx(0.452, abs=0.001)


@pytest.mark.parametrize(
    "overrides, name",
    [
        ({"body_mass": -1.0}, "body_mass"),
        ({"mu": -0.1}, "mu"),
        ({"wheels": 3}, "wheels"),
        ({"tire_k": float("nan")}, "tire_k"),
    ],
)
def test_bad_parameters_raise_naming_them(overrides, name):
    with pytest.raises(ValueError, match=name):
        VehicleParams.load("passenger", **overrides)


def test_a_hill_steeper_than_the_torque_limit_needs_a_running_start(car):
    """26 deg is past the 23.8 deg that full torque holds: from rest the car slides back, with a
    run-up at 12 m/s it carries over the 3 m rise."""
    rise = 3.0
    run = rise / math.tan(math.radians(26.0))
    xs = np.concatenate(
        [np.arange(0.0, 20.0, 0.5), np.linspace(20.0, 20.0 + run, 13), 20.0 + run + np.arange(0.5, 20, 0.5)]
    )
    hill = make_profile({"x": xs, "y": np.clip((xs - 20.0) / run, 0.0, 1.0) * rise})
    top = 20.0 + run + 5.0

    def furthest(start_x, speed):
        sim = VehicleSim(car, hill, DT)
        sim.place(start_x, speed=speed)
        best = -1e9
        for _ in range(int(12.0 / DT)):
            sim.step(np.full(2, car.max_torque))
            best = max(best, sim.get_state()[0])
        return best, sim.get_state()[0]

    _best, end_from_rest = furthest(20.0 + 0.5 * run, 0.0)  # halfway up, at rest
    assert end_from_rest < 20.0 + 0.5 * run
    best, _end = furthest(0.0, 12.0)
    assert best > top


def test_a_body_already_touching_is_seen_touching_after_a_jump_back():
    """The planner backtracks with set_state: a body that touches the ground in the restored
    state must be reported, though chipmunk saw the same pair touching just before (its
    "begin" would not fire again if set_state kept the cached contacts)."""
    from envs.traverse.terrain import make_profile
    from envs.traverse.vehicle import VehicleSim

    sim = VehicleSim(VehicleParams.load("passenger"), make_profile("flat"))
    sim.place(20.0)
    sunk = sim.get_state()
    sunk[1] -= 0.8  # the body's box pushed 2 cm into the ground (its bottom was 0.78 m up)
    for _ in range(3):
        sim.set_state(sunk)
        sim.step(np.zeros(2))
        assert sim.contact_data["body_contact"]
