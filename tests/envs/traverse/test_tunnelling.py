"""No tunnelling: the body and the wheels driven at 1.5 times the top speed into the thinnest
ridges and steepest cliffs the profile represents never end up below the surface."""

import numpy as np
import pytest

from rough_terrain_gym.envs.traverse.terrain import TerrainProfile
from rough_terrain_gym.envs.traverse.vehicle import RIM_FRACTION, VehicleParams, VehicleSim, nearest_on_profile

PARAMS = VehicleParams.load("passenger")
# On flat ground the drive torque is all spent against bearing damping at the top speed:
# c_b * omega = max_torque, v = omega * r (no aerodynamic drag in the model): 60 m/s.
TOP_SPEED = PARAMS.max_torque / PARAMS.bearing_damping * PARAMS.wheel_radius
X = np.arange(0.0, 400.0, 0.05)  # the points at the profile's own polyline spacing
FEATURES = {
    # ridges about 0.3 m wide at the base: a few polyline segments
    "ridge 0.5 m": 0.5 * np.exp(-(((X - 30.0) / 0.1) ** 2)),
    "ridge 2 m": 2.0 * np.exp(-(((X - 30.0) / 0.1) ** 2)),
    # cliffs that rise over about 0.3 m
    "cliff 3 m": 3.0 / (1.0 + np.exp(-(X - 30.0) / 0.05)),
    "cliff 10 m": 10.0 / (1.0 + np.exp(-(X - 30.0) / 0.05)),
    "drop 5 m": -5.0 / (1.0 + np.exp(-(X - 30.0) / 0.05)),
}


def test_top_speed_is_what_the_flat_ground_gives():
    assert TOP_SPEED == pytest.approx(60.0)


@pytest.mark.parametrize("feature", FEATURES)
def test_nothing_passes_below_the_surface_at_one_and_a_half_times_top_speed(feature):
    profile = TerrainProfile(X, FEATURES[feature], name=feature)
    sim = VehicleSim(PARAMS, profile, 0.002)
    sim.place(10.0, speed=1.5 * TOP_SPEED)
    rim = RIM_FRACTION * PARAMS.wheel_radius
    closest_wheel = np.inf
    lowest_body = np.inf
    wheel_after, body_after = np.inf, np.inf  # over the last second, after the impact
    hl, hh = 0.5 * PARAMS.body_length, 0.5 * PARAMS.body_height
    corners = np.array([(-hl, -hh), (hl, -hh), (hl, hh), (-hl, hh)])
    for step in range(1500):  # 3 s: the impact and whatever follows it
        sim.step(np.full(2, PARAMS.max_torque))
        s = sim.get_state()
        assert np.all(np.isfinite(s))
        for o in (6, 12):
            d, _, _ = nearest_on_profile(sim._xs0, sim._dx, sim._ys, s[o], s[o + 1], PARAMS.wheel_radius)
            closest_wheel = min(closest_wheel, d)
            if step >= 1000:
                wheel_after = min(wheel_after, d)
        c, sn = np.cos(s[2]), np.sin(s[2])
        for cx, cy in s[:2] + corners @ np.array([[c, sn], [-sn, c]]):
            d, _, _ = nearest_on_profile(sim._xs0, sim._dx, sim._ys, cx, cy, 1.0)
            lowest_body = min(lowest_body, d)
            if step >= 1000:
                body_after = min(body_after, d)
    # Signed distances to the surface. In the impact a rim or a corner may overlap the ground
    # by up to a step's travel (pymunk has no continuous collision detection), but no wheel
    # centre ever goes below the surface and no corner deeper than that step.
    assert closest_wheel > 0.0, closest_wheel
    assert lowest_body > -1.5 * TOP_SPEED * sim.dt, lowest_body
    # And once the impact is over everything is back outside: the rims and the body, less
    # pymunk's 1 cm slop, the ground polygons' 0.5 cm tolerance, and the centimetre a corner
    # resting on a ridge's sharp crest sinks under one step of gravity before it is pushed out.
    assert wheel_after > rim - 0.03, wheel_after
    assert body_after > -0.03, body_after


def test_the_env_ends_a_crash_as_body_contact_with_everything_above_ground():
    import gymnasium as gym

    from rough_terrain_gym import envs  # noqa: F401

    cliff = {"x": list(X[:1200]), "y": list(FEATURES["cliff 3 m"][:1200])}
    env = gym.make("rough_terrain_gym:HighSpeedTraverse-v0", terrain=cliff)
    env.reset(seed=0)
    sim = env.unwrapped.sim
    state = sim.get_state()
    for o in (3, 9, 15):  # the body and both wheels at 1.5 times the top speed
        state[o] = 1.5 * TOP_SPEED
    state[[11, 17]] = -1.5 * TOP_SPEED / PARAMS.wheel_radius
    sim.set_state(state)
    for _ in range(100):
        obs, _, terminated, truncated, info = env.step(np.ones(1, np.float32))
        assert np.all(np.isfinite(obs))
        if terminated:
            break
    assert terminated and info["failure"] == "body_contact"
    s = sim.get_state()
    assert s[1] > env.unwrapped.profile.height(s[0])
