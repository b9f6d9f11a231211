"""The planar vehicle against physics: static sag, ballistic flight, friction limits, energy, dt."""

import math

import numpy as np
import pytest

from rough_terrain_gym.envs.traverse.terrain import make_profile
from rough_terrain_gym.envs.traverse.vehicle import D_COMPRESSION, D_CONTACT, D_DEF_Y, VehicleParams, VehicleSim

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
    """dt = 2 ms against a 0.5 ms reference: the landing point of the first ramp's jump (7.4 m
    past its lip) moves under 1 cm (4.4 mm measured, near the 7 mm that 0.5 ms of flight at
    14 m/s resolves; 4 ms moves it 1.7 cm)."""
    coarse, fine = first_landing(0.002), first_landing(0.0005)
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
    from rough_terrain_gym.envs.traverse.terrain import make_profile
    from rough_terrain_gym.envs.traverse.vehicle import VehicleSim

    sim = VehicleSim(VehicleParams.load("passenger"), make_profile("flat"))
    sim.place(20.0)
    sunk = sim.get_state()
    sunk[1] -= 0.8  # the body's box pushed 2 cm into the ground (its bottom was 0.78 m up)
    for _ in range(3):
        sim.set_state(sunk)
        sim.step(np.zeros(2))
        assert sim.contact_data["body_contact"]


# ---------------------------------------------------------------------- the integrator's limits
def resting_energy_growth(params, dt, seconds=2.0):
    """Energy gained by the car left standing on flat ground, integrated at ``dt`` (set past the
    constructor's check, to probe the integrator itself); inf if it blew up."""
    sim = VehicleSim(params, make_profile("flat"), 0.002)
    sim.dt = dt
    sim.place(0.0)
    state = sim.get_state()
    state[6] += 0.001  # a millimetre along body x: excites the stiff suspension-x mode
    sim.set_state(state)
    e0 = sim.energy()
    with np.errstate(all="ignore"):
        for _ in range(int(seconds / dt)):
            sim.step(np.zeros(2))
            if not np.all(np.isfinite(sim.get_state())) or abs(sim.energy() - e0) > 1e6:
                return math.inf
    return sim.energy() - e0


@pytest.mark.parametrize("vehicle_set", ["passenger", "mars_rover"])
@pytest.mark.parametrize("regime", ["gripping", "sliding"])
def test_the_linearized_step_limit_is_where_the_running_car_goes_unstable(vehicle_set, regime):
    """The linear analysis of one step against the simulation itself, in the contact regime it
    predicts for: 3 % below the computed limit the car rests; 3 % above it, it explodes. On ice
    (mu = 0) the wheels slide, the regime that bounds the step; mu = 5 keeps them gripping."""
    import dataclasses

    from rough_terrain_gym.envs.traverse.terrain import flat
    from rough_terrain_gym.envs.traverse.vehicle import _stable_limit, resting_state

    params = VehicleParams.load(vehicle_set, mu=0.0 if regime == "sliding" else 5.0)
    profile = flat(2.0 * params.wheelbase + 10.0)
    limit = _stable_limit(params, profile.polyline(), resting_state(params, profile, 0.0))
    assert abs(resting_energy_growth(params, 0.97 * limit)) < 0.01 * params.total_mass * params.gravity
    assert resting_energy_growth(params, 1.03 * limit) == math.inf
    # The bound the sims enforce is the tightest regime's.
    from rough_terrain_gym.envs.traverse.vehicle import max_stable_dt

    assert max_stable_dt(dataclasses.replace(params, mu=0.6)) <= limit * (1 + 1e-9)


def test_a_physics_step_past_the_stable_limit_is_refused_naming_it(car):
    from rough_terrain_gym.envs.traverse.vehicle import DT_SAFETY, max_stable_dt

    allowed = max_stable_dt(car) / DT_SAFETY
    assert max_stable_dt(car) == pytest.approx(0.0075, abs=1e-4)
    VehicleSim(car, make_profile("flat"), allowed)
    for bad in (1.01 * allowed, 0.01, 0.0, -0.002, float("nan"), True):
        with pytest.raises(ValueError, match=r"physics dt .*0\.004994"):
            VehicleSim(car, make_profile("flat"), bad)


@pytest.mark.parametrize(
    "overrides, names",
    [
        ({"tire_k": 1.0}, ["tire_k"]),  # 2,977 m under the ground before this check
        ({"wheel_radius": 0.02}, ["tire_k", "wheel_radius"]),
        ({"body_mass": 5e4}, ["body_mass", "tire_k"]),
        ({"suspension_k_y": 100.0}, ["suspension_k_y"]),
        ({"mount_height": 2.0}, ["mount_height"]),
        ({"body_height": 3.0}, ["body_height"]),
        ({"body_mass": 1e300}, ["body_mass"]),
        ({"gravity": 1e6}, ["gravity"]),
        ({"max_torque": 1e300}, ["max_torque"]),
        ({"body_mass": True}, ["body_mass"]),
        ({"mu": "0.7"}, ["mu"]),
    ],
)
def test_a_car_that_cannot_stand_or_would_overflow_is_refused_naming_the_parameters(overrides, names):
    with pytest.raises(ValueError) as err:
        VehicleParams.load("passenger", **overrides)
    for name in names:
        assert repr(name) in str(err.value)


def test_numpy_numbers_are_parameters_like_any_other():
    params = VehicleParams.load("passenger", mu=np.float32(0.5), body_mass=np.int64(500))
    assert params.mu == pytest.approx(0.5) and params.body_mass == 500


# ---------------------------------------------------------------------- state and blow-ups
@pytest.mark.parametrize("body", [0, 1, 2])
@pytest.mark.parametrize("field", ["position", "angle", "velocity", "angular_velocity"])
@pytest.mark.parametrize("bad", [float("nan"), float("inf")])
def test_set_state_restores_a_state_exactly_after_any_non_finite_one(car, body, field, bad):
    """A NaN angle leaves chipmunk's cached transform NaN, which setting a position reads: the
    next reset raised "vehicle state must be 18 finite numbers" on a finite state."""
    sim = VehicleSim(car, make_profile("single_hill"), DT)
    sim.place(0.0, speed=2.0)
    good = sim.get_state()
    target = (sim.body, *sim.wheels)[body]
    setattr(target, field, (bad, bad) if field in ("position", "velocity") else bad)
    sim.step(np.zeros(2))  # and let chipmunk integrate with it
    sim.set_state(good)
    np.testing.assert_array_equal(sim.get_state(), good)
    fresh = VehicleSim(car, make_profile("single_hill"), DT)
    fresh.set_state(good)
    for s in (sim, fresh):
        s.advance(np.full(2, 300.0), 50)
    np.testing.assert_array_equal(sim.get_state(), fresh.get_state())


def test_blow_up_tells_physics_from_numbers_that_only_look_finite(car):
    sim = VehicleSim(car, make_profile("single_hill"), DT)
    sim.place(0.0, speed=5.0)
    before, energy = sim.get_state(), sim.energy_parts()
    torque = np.full(2, car.max_torque)
    sim.advance(torque, 25)
    assert sim.blow_up(before, energy, torque) is None  # driving up a hill at full torque
    moved = sim.get_state()
    moved[6] += 0.3  # a wheel 30 cm along the stiff suspension-x: 84 kJ from nowhere
    sim.set_state(moved)
    assert "J gained" in sim.blow_up(before, energy, torque)
    moved[3] = 150.0
    sim.set_state(moved)
    assert "150 m/s" in sim.blow_up(before, energy, torque)
    moved[3], moved[0] = 5.0, 1e5
    sim.set_state(moved)
    assert "off the mapped ground" in sim.blow_up(before, energy, torque)
