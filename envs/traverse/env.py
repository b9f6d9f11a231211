"""``HighSpeedTraverse-v0``: the nine-DOF planar vehicle driven over a terrain profile."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numba import njit

from rough_terrain_gym.envs.common import OwnsRenderer, checked_action, ended_episode_error
from rough_terrain_gym.envs.params import checked_number, flag_setting
from rough_terrain_gym.envs.traverse.terrain import (
    RANDOM_GENERATORS,
    TEST_SEEDS,
    TRAIN_SEEDS,
    TerrainProfile,
    heights_at,
    make_profile,
)
from rough_terrain_gym.envs.traverse.vehicle import (
    BODY_PITCH,
    BODY_PITCH_RATE,
    BODY_VX,
    BODY_VY,
    BODY_X,
    BODY_Y,
    D_CONTACT,
    D_DEF_X,
    D_DEF_Y,
    D_RATE_X,
    D_RATE_Y,
    D_SLIP,
    FRONT_WHEEL,
    REAR_WHEEL,
    REARWARD_SPEED,
    SPEED_LIMIT,
    Failure,
    VehicleParams,
    VehicleSim,
    check_time_step,
)

LOOKAHEAD = tuple(float(d) for d in range(1, 11))
"""Distances ahead of the body's CoM of the terrain samples in the default observation, m
(``lookahead_m=10``; ``lookahead_m=N`` samples 1, 2, ..., N m ahead, and with
``lookahead_spacing_m=d`` d, 2d, ..., N m)."""
MAX_LOOKAHEAD_M = 100
"""Most metres of terrain the observation may sample ahead."""
MIN_LOOKAHEAD_SPACING_M = 0.05
"""The finest spacing of the terrain samples, m."""
MAX_LOOKAHEAD_SAMPLES = 400
"""Most terrain samples in an observation."""
OBS_SIZE = 19 + len(LOOKAHEAD)
# Observation layout (see the class docstring).
OBS_BODY_VELOCITY = slice(0, 2)
OBS_BODY_VX = 0
OBS_PITCH, OBS_PITCH_RATE = 2, 3
OBS_DEFLECTION = slice(4, 8)
OBS_DEFLECTION_RATE = slice(8, 12)
OBS_WHEEL_SPIN = slice(12, 14)
OBS_SLIP = slice(14, 16)
OBS_CONTACT = slice(16, 18)
OBS_GOAL_DISTANCE = 18
OBS_LOOKAHEAD = slice(19, OBS_SIZE)
OBS_DEFLECTION_START, OBS_DEFLECTION_RATE_START, OBS_WHEEL_SPIN_START = 4, 8, 12
OBS_SLIP_START, OBS_CONTACT_START, OBS_LOOKAHEAD_START = 14, 16, 19
OBS_LIMITS = np.array(
    [100.0, 100.0, math.pi, 50.0]  # body velocity (body frame), pitch, pitch rate
    + [2.0] * 4
    + [50.0] * 4  # suspension deflections and rates, front then rear, x then y
    + [500.0] * 2
    + [100.0] * 2
    + [1.0] * 2  # wheel spin, slip, contact
    + [1000.0]  # distance to the goal along x
    + [50.0] * len(LOOKAHEAD),
    dtype=np.float32,
)


@njit(cache=True)
def _observe(s, diag, goal_x, breaks, coefficients, low, high, ahead_x, out):  # pragma: no cover  (compiled)
    """The observation of state ``s`` and the force kernel's ``diag`` into ``out`` (float32):
    the layout of the class docstring with the terrain sampled ``ahead_x`` m ahead, a
    non-finite entry as 0, each clipped to its bound."""
    c = math.cos(s[BODY_PITCH])
    sn = math.sin(s[BODY_PITCH])
    vx = s[BODY_VX]
    vy = s[BODY_VY]
    size = OBS_LOOKAHEAD_START + ahead_x.shape[0]
    obs = np.empty(size)
    obs[OBS_BODY_VX] = c * vx + sn * vy
    obs[OBS_BODY_VX + 1] = -sn * vx + c * vy
    obs[OBS_PITCH] = s[BODY_PITCH]
    obs[OBS_PITCH_RATE] = s[BODY_PITCH_RATE]
    for i in range(2):
        obs[OBS_DEFLECTION_START + 2 * i] = diag[i, D_DEF_X]
        obs[OBS_DEFLECTION_START + 2 * i + 1] = diag[i, D_DEF_Y]
        obs[OBS_DEFLECTION_RATE_START + 2 * i] = diag[i, D_RATE_X]
        obs[OBS_DEFLECTION_RATE_START + 2 * i + 1] = diag[i, D_RATE_Y]
        obs[OBS_WHEEL_SPIN_START + i] = s[FRONT_WHEEL + 5 + (REAR_WHEEL - FRONT_WHEEL) * i]
        obs[OBS_SLIP_START + i] = diag[i, D_SLIP]
        obs[OBS_CONTACT_START + i] = diag[i, D_CONTACT]
    obs[OBS_GOAL_DISTANCE] = goal_x - s[BODY_X]
    ahead = heights_at(breaks, coefficients, s[BODY_X] + ahead_x, np.empty(ahead_x.shape[0]))
    for k in range(ahead.shape[0]):
        obs[OBS_LOOKAHEAD_START + k] = ahead[k] - s[BODY_Y]
    for k in range(size):
        value = obs[k] if math.isfinite(obs[k]) else 0.0
        out[k] = np.float32(min(max(value, np.float64(low[k])), np.float64(high[k])))
    return out


def _same_profile(a: TerrainProfile, b: TerrainProfile) -> bool:
    """The same ground (a copy of an env holds a copy of its profile)."""
    return a is b or (
        a.name == b.name and a.goal_x == b.goal_x and np.array_equal(a.x, b.x) and np.array_equal(a.y, b.y)
    )


def _finite(value: float) -> float:
    return value if math.isfinite(value) else 0.0


def _is_random(spec: Any) -> bool:
    """Whether a terrain spec asks for a random profile at each reset: a generator's name, or a
    list of them (:func:`_generator_mix`)."""
    return (isinstance(spec, str) and spec in RANDOM_GENERATORS) or isinstance(spec, tuple)


MAX_GENERATOR_MIX = 100
"""Most names in a ``terrain`` list of generators."""


def _generator_mix(spec: Any) -> Any:
    """``spec``, with a list of random generators' names made a tuple: the generators a
    profile is drawn from at each reset, each name as likely as any other (repeat a name to
    weight it). Anything else is returned as it is."""
    if not isinstance(spec, (list, tuple)):
        return spec
    if not 1 <= len(spec) <= MAX_GENERATOR_MIX:
        raise ValueError(f"a terrain list names 1 to {MAX_GENERATOR_MIX} generators, got {len(spec)}")
    for name in spec:
        if not isinstance(name, str) or name not in RANDOM_GENERATORS:
            raise ValueError(f"a terrain list names random generators {list(RANDOM_GENERATORS)}, got {name!r:.80}")
    return tuple(spec)


def _difficulty_setting(value: Any) -> float | tuple[float, float]:
    """``difficulty``: a number in [0, 1], or a pair ``(low, high)`` of them with low <= high."""
    if isinstance(value, (list, tuple)):
        if len(value) != 2:
            raise ValueError(f"difficulty must be a number in [0, 1] or a pair (low, high), got {len(value)} values")
        low = checked_number("difficulty low", value[0], 0.0, 1.0)
        high = checked_number("difficulty high", value[1], 0.0, 1.0)
        if low > high:
            raise ValueError(f"difficulty (low, high) must have low <= high, got ({low:g}, {high:g})")
        return (float(low), float(high))
    return float(checked_number("difficulty", value, 0.0, 1.0))


def _startable(profile: TerrainProfile) -> TerrainProfile:
    """``profile``, if the car can start on it: every episode starts with the body over x = 0."""
    if not (profile.x[0] <= 0.0 < profile.goal_x):
        raise ValueError(
            f"terrain {profile.name!r} must contain the start x = 0 and put its goal past it: it spans x in "
            f"[{float(profile.x[0]):g}, {float(profile.x[-1]):g}] m with goal_x = {profile.goal_x:g} m"
        )
    return profile


@dataclasses.dataclass(frozen=True)
class TraverseSnapshot:
    """An episode's state at one step (:meth:`HighSpeedTraverseEnv.get_snapshot`)."""

    profile: TerrainProfile
    state: np.ndarray
    diag: np.ndarray
    time: float
    body_contact: bool
    steps: int
    history: tuple[float, ...]
    last_physical: np.ndarray
    failure: str | None
    ended: str | None


class HighSpeedTraverseEnv(OwnsRenderer, gym.Env):
    """
    ## Description

    The thesis's nine-DOF planar vehicle (Chapter 3): a body (x, y, pitch) and two wheels
    (x, y, spin) joined by spring–damper suspensions, on spring–damper tires with Coulomb
    friction, so that wheels slip, the vehicle jumps and lands. pymunk integrates it at a fixed
    physics step; the agent sets the wheel torque at the control rate. The default task is the
    fastest safe traverse of the profile to its goal; ``task="min_velocity"`` rewards reaching
    the goal as slowly as possible (the thesis's minimum-velocity trajectory, which needs running
    starts on hills).

    ## Action Space

    ``Box(-1, 1, (1,), float32)``: the torque on both wheels as a fraction of ``max_torque``
    (positive drives forward, negative brakes or reverses); ``(2,)`` with
    ``per_wheel_torque=True`` (front, rear).

    ## Observation Space

    ``Box(float32, (19 + N,))``, each entry clipped to its bound; N d = ``lookahead_m`` with
    d = ``lookahead_spacing_m``: (29,) by default, 10 samples a metre apart.

    | Num | Observation | Min | Max | Unit |
    |-----|-------------|-----|-----|------|
    | 0–1 | body velocity along body x, body y | -100 | 100 | m/s |
    | 2 | body pitch (nose up positive) | -pi | pi | rad |
    | 3 | body pitch rate | -50 | 50 | rad/s |
    | 4–7 | suspension deflection: front x, front y, rear x, rear y (body frame) | -2 | 2 | m |
    | 8–11 | suspension deflection rates, same order | -50 | 50 | m/s |
    | 12–13 | wheel spin rate, front, rear (negative rolls forward) | -500 | 500 | rad/s |
    | 14–15 | wheel slip: contact-point speed along the ground, front, rear | -100 | 100 | m/s |
    | 16–17 | wheel contact flags, front, rear | 0 | 1 | - |
    | 18 | distance from the body's CoM to the goal along x | -1000 | 1000 | m |
    | 19–(18 + N) | terrain height d, 2d, ..., N d m ahead of the CoM, relative to it (below) | -50 | 50 | m |

    ## Rewards

    ``reward = progress + time + speed + effort + failure + success``, each in ``info`` as
    ``reward_<name>``: ``progress`` = metres gained toward the goal this step;
    ``time`` = ``-time_weight * dt`` (``max_velocity`` only; ``time_weight`` defaults to
    ``TIME_WEIGHT``); ``speed`` =
    ``-SPEED_WEIGHT * vx² * dt`` (``min_velocity`` only); ``effort`` =
    ``-EFFORT_WEIGHT * |a|² * dt``; ``failure`` = ``-FAILURE_PENALTY`` on the failing step;
    ``success`` = ``SUCCESS_BONUS`` on reaching the goal. Here ``dt`` is the control interval.

    Bounds, per step: ``|progress| <= SPEED_LIMIT * dt`` (100 m/s); ``time`` in
    ``[-time_weight * dt, 0]``; ``speed`` in ``[-SPEED_WEIGHT * SPEED_LIMIT² * dt, 0]``;
    ``effort`` in ``[-EFFORT_WEIGHT * n * dt, 0]`` for ``n`` action entries; ``failure`` 0 or
    ``-FAILURE_PENALTY``; ``success`` 0 or ``SUCCESS_BONUS``.

    ## Starting State

    At rest (a forward speed uniform in [0, 0.5] m/s) with the body's CoM over x = 0, suspension
    and tires at their static sag plus uniform noise of +-``start_suspension_noise`` (1 cm) on
    each wheel's position relative to the body, along x and y.

    ## Episode End

    * Termination: success when the body's CoM passes the goal x; failure (§3.3.1), named in
      ``info["failure"]``: ``"pitch"`` (|pitch| > ``max_pitch_deg``), ``"rearward"`` (moving
      away from the goal faster than 0.2 m/s), ``"stall"`` (under 0.1 m of progress in 2 s
      while a wheel slips at over 0.5 m/s), ``"body_contact"`` (the body touches the terrain),
      ``"numerical"`` (motion that is not physics: a non-finite state, a part faster than
      ``SPEED_LIMIT``, a part off the mapped ground, or energy gained beyond the drive's work;
      ``info["numerical"]`` says which). A numerical step pays no progress, and its observation
      and ``info`` are the last physical state's.
    * Truncation: the registered time limit, 1,200 steps (60 s at 20 Hz); the env never truncates.
    * After termination, ``step()`` raises RuntimeError until ``reset()``.

    ## Arguments

    | Parameter | Type | Default | Description |
    |-----------|------|---------|-------------|
    | ``terrain`` | str, list, dict or TerrainProfile | ``"single_hill"`` | a profile (below) |
    | ``vehicle_set`` | str | ``"passenger"`` | ``"passenger"`` (Table 1) or ``"mars_rover"`` or a YAML path |
    | ``vehicle`` | dict or None | None | overrides of single vehicle values |
    | ``task`` | str | ``"max_velocity"`` | or ``"min_velocity"`` |
    | ``control_hz`` | float | 20.0 | control rate |
    | ``dt`` | float | 0.002 | physics step, s, in [1e-5, 0.01] and within the vehicle's stable step (below) |
    | ``per_wheel_torque`` | bool | False | one torque per wheel |
    | ``difficulty`` | float or pair | 0.5 | of random terrains; a pair (low, high): drawn each reset, to 0.01 |
    | ``terrain_split`` | str | ``"train"`` | seed range of random terrains (``"test"`` held out) |
    | ``start_suspension_noise`` | float | 0.01 | half-width of the uniform start perturbation of each wheel, m |
    | ``time_weight`` | float | 1.0 | reward lost per second (``max_velocity``): the price of time against safety |
    | ``lookahead_m`` | int | 10 | metres of terrain the observation samples ahead, in [1, 100] |
    | ``lookahead_spacing_m`` | float | 1.0 | metres between samples, >= 0.05; divides ``lookahead_m`` in <= 400 |
    | ``render_mode`` | str or None | None | ``"rgb_array"`` or ``"human"`` |

    ``terrain`` is a library name (``flat``, ``incline[:deg]``, ``single_hill``, ``two_ramps``,
    ``hill_ditch``, ``rough[:seed[:difficulty]]``, ``features[:seed[:difficulty]]``,
    ``ledges[:seed[:difficulty]]``, ``ledges_long_climbs[:seed[:difficulty]]``), ``"rough"``,
    ``"features"``, ``"ledges"`` or ``"ledges_long_climbs"`` for a random profile of that
    generator drawn at each reset from the ``terrain_split`` seeds (``features`` is rough ground
    with, at a random place, a big hill, take-off ramps, a ledge and ditch or a climb, sized
    around the library's own: a training distribution; ``ledges`` the same with four profiles in
    ten holding a ledge and ditch sized around ``hill_ditch``'s; ``ledges_long_climbs`` that with
    its climbs 10-60 m long instead of 10-30 m, as long as the library's inclines), a list of
    those generators' names, such as ``["ledges", "rough"]``, to draw each reset's profile from
    one of them, each name as likely (repeat a name to weight it), ``{"x": [...], "y": [...]}``,
    or a CSV path with columns x,y; it must contain the start, x = 0, and put its goal past it.
    ``reset(options={"terrain": ...})`` takes the same forms.

    Numbers are Python's or numpy's (not bools); flags are bools. ``dt`` must also keep the
    car's stiffest mode stable with a margin: at most ``max_stable_dt(params) / DT_SAFETY``
    (``envs.traverse.vehicle``), 5.0 ms for the Table 1 car and 3.1 ms for the Mars rover, and a
    vehicle set must stand on flat ground (its tires and suspension not bottomed out at rest).

    ## Version History

    * v0: initial release. Revised without a new version, since every run it changes was broken:
      a ``dt`` beyond the vehicle's stable step and vehicle sets that cannot stand are refused,
      blow-ups end as ``"numerical"`` without progress, and stepping an ended episode raises.
      Episodes at valid settings are unchanged, step for step.
    * The id is ``rough_terrain_gym:HighSpeedTraverse-v0``, formerly ``envs:HighSpeedTraverse-v0``:
      the package installs one import name, and the id carries it, so that ``gym.make``
      imports it in any process.
    * Added without a new version (issue 14), since no earlier argument's episodes change:
      ``terrain="features"`` and the ``features:SEED:DIFFICULTY`` profiles, ``difficulty``
      as a pair ``(low, high)``, and ``lookahead_m`` and ``lookahead_spacing_m`` (the defaults, 10
      and 1, are the observation as it was). Later, the same way: ``terrain="ledges"`` and the
      ``ledges:SEED:DIFFICULTY`` profiles (``features`` profiles are unchanged), and then
      ``terrain="ledges_long_climbs"`` and its profiles (``ledges`` profiles are unchanged),
      and ``terrain`` as a list of generators (a name alone draws as it did).
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 20}

    TIME_WEIGHT = 1.0
    """Default reward lost per second spent (max_velocity)."""
    SPEED_WEIGHT = 0.05
    """Reward per (m/s)² second (min_velocity)."""
    EFFORT_WEIGHT = 0.01
    """Reward per unit |action|² per second."""
    FAILURE_PENALTY = 100.0
    SUCCESS_BONUS = 50.0
    REARWARD_SPEED = REARWARD_SPEED
    """m/s backward that counts as moving away from the goal."""
    STALL_WINDOW_S = 2.0
    STALL_PROGRESS = 0.1
    STALL_SLIP = 0.5

    def __init__(
        self,
        terrain: str | dict | TerrainProfile = "single_hill",
        vehicle_set: str = "passenger",
        vehicle: dict | None = None,
        task: str = "max_velocity",
        control_hz: float = 20.0,
        dt: float = 0.002,
        per_wheel_torque: bool = False,
        difficulty: float | tuple[float, float] = 0.5,
        terrain_split: str = "train",
        start_suspension_noise: float = 0.01,
        time_weight: float | None = None,
        render_mode: str | None = None,
        lookahead_m: int = len(LOOKAHEAD),
        lookahead_spacing_m: float = 1.0,
    ) -> None:
        if time_weight is None:
            time_weight = self.TIME_WEIGHT
        time_weight = checked_number("time_weight", time_weight, 0.0, 1000.0, unit="per s")
        start_suspension_noise = checked_number("start_suspension_noise", start_suspension_noise, 0.0, 0.1, unit="m")
        lookahead_m = checked_number("lookahead_m", lookahead_m, 1, MAX_LOOKAHEAD_M, integer=True, unit="m")
        spacing = checked_number(
            "lookahead_spacing_m", lookahead_spacing_m, MIN_LOOKAHEAD_SPACING_M, lookahead_m, unit="m"
        )
        samples = round(lookahead_m / spacing)
        if abs(samples * spacing - lookahead_m) > 1e-9 * lookahead_m or samples > MAX_LOOKAHEAD_SAMPLES:
            raise ValueError(
                f"lookahead_spacing_m must divide lookahead_m = {lookahead_m} m into at most "
                f"{MAX_LOOKAHEAD_SAMPLES} whole samples, got {lookahead_spacing_m!r} m"
            )
        if task not in ("max_velocity", "min_velocity"):
            raise ValueError(f"task must be 'max_velocity' or 'min_velocity', got {task!r}")
        if terrain_split not in ("train", "test"):
            raise ValueError(f"terrain_split must be 'train' or 'test', got {terrain_split!r}")
        control_hz = checked_number("control_hz", control_hz, 1.0, 1000.0, unit="Hz")
        per_wheel_torque = flag_setting("per_wheel_torque", per_wheel_torque)
        difficulty = _difficulty_setting(difficulty)
        if vehicle is not None and not isinstance(vehicle, dict):
            raise ValueError(f"vehicle must be a dict of parameter overrides or None, got {vehicle!r}")
        self.params = VehicleParams.load(vehicle_set, **(vehicle or {}))
        # Below 1e-5 s a control step would take over 10^5 physics steps (and 1/dt overflows
        # for subnormal dt): refused rather than left to hang. Above, the car's own stiffest
        # mode sets the limit: past it the integrator blows up.
        dt = checked_number("dt", dt, 1e-5, 0.01, unit="s")
        check_time_step(self.params, dt)
        substeps = round(1.0 / (control_hz * dt))
        if substeps < 1 or abs(substeps * dt * control_hz - 1.0) > 1e-6:
            raise ValueError(
                f"1/control_hz must be a whole number of physics steps dt, got {control_hz!r} Hz, dt={dt!r}"
            )
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}")
        self.task = task
        self.dt = float(dt)
        self.substeps = int(substeps)
        self.control_dt = self.substeps * self.dt
        self.per_wheel_torque = bool(per_wheel_torque)
        self.difficulty = difficulty
        self.terrain_split = terrain_split
        self.start_suspension_noise = float(start_suspension_noise)
        self.time_weight = float(time_weight)
        self.terrain_spec = terrain = _generator_mix(terrain)
        if not _is_random(terrain):
            self._fixed_profile = _startable(make_profile(terrain))
        self.render_mode = render_mode
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2 if per_wheel_torque else 1,), dtype=np.float32)
        self.lookahead_m = int(lookahead_m)
        self.lookahead_spacing_m = float(spacing)
        # k d for k = 1..N, not a running sum: 1 m spacing gives exactly the old samples.
        self._ahead_x = np.arange(1, samples + 1) * self.lookahead_spacing_m
        limits = np.concatenate([OBS_LIMITS[:OBS_LOOKAHEAD_START], np.full(samples, 50.0, np.float32)])
        self.observation_space = spaces.Box(-limits, limits, dtype=np.float32)
        self.observation_space.low[OBS_CONTACT] = 0.0
        self.sim: VehicleSim | None = None
        self._renderer = None

    # ------------------------------------------------------------------ gym API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = options or {}
        unknown = sorted(set(options) - {"terrain"})
        if unknown:
            raise ValueError(f"unknown reset option(s) {unknown}; HighSpeedTraverse takes 'terrain'")
        spec = _generator_mix(options["terrain"]) if "terrain" in options else self.terrain_spec
        if _is_random(spec):
            if isinstance(spec, tuple):
                spec = spec[int(self.np_random.integers(len(spec)))]
            seeds = TRAIN_SEEDS if self.terrain_split == "train" else TEST_SEEDS
            seed_drawn = int(self.np_random.integers(seeds.start, seeds.stop))
            if isinstance(self.difficulty, tuple):
                difficulty = round(float(self.np_random.uniform(*self.difficulty)), 2)
            else:
                difficulty = self.difficulty
            spec = f"{spec}:{seed_drawn}:{difficulty:g}"
        profile = self._fixed_profile if spec is self.terrain_spec else _startable(make_profile(spec))
        if self.sim is None or self.sim.terrain is not profile:
            self.sim = VehicleSim(self.params, profile, self.dt)
        if getattr(self, "profile", None) is not profile:
            self._pieces = profile.pieces()
        self.profile = profile
        self.sim.place(0.0, speed=float(self.np_random.uniform(0.0, 0.5)))
        state = self.sim.get_state()
        noise = self.start_suspension_noise
        for o in (FRONT_WHEEL, REAR_WHEEL):  # perturb each wheel, so each suspension, along both axes
            state[o : o + 2] += self.np_random.uniform(-1.0, 1.0, size=2) * noise
        self.sim.set_state(state)
        self.sim.step(np.zeros(2))  # one step so that every diagnostic belongs to this state
        self._last_physical = self.sim.get_state()
        self._history: list[float] = [float(self.sim.get_state()[BODY_X])]
        self.steps = 0
        self._failure = None
        self._ended = None
        obs = self._observation(self._last_physical)
        no_reward = dict.fromkeys(("progress", "time", "speed", "effort", "failure", "success"), 0.0)
        info = self._info(self._last_physical, None, no_reward)
        if self.render_mode == "human":
            self.render()
        return obs, info

    def step(self, action):
        if self.sim is None:
            raise RuntimeError("call reset() before step()")
        if self._ended is not None:
            raise ended_episode_error(self._ended)
        a = checked_action(action, self.action_space)
        torque = (a if self.per_wheel_torque else np.repeat(a, 2)) * self.params.max_torque
        before = self.sim.get_state()
        self.steps += 1
        if np.isfinite(before).all():
            energy_before = self.sim.energy_parts(before)
            mean_slip = self.sim.advance(torque, self.substeps)
            after = self.sim.get_state()
            blow_up = self.sim.blow_up(before, energy_before, torque, after)
        else:  # set from outside (the state is public): nothing to integrate from
            blow_up, mean_slip = "a non-finite state before the step", 0.0
            after = self.sim.get_state()
        progress = float(after[BODY_X]) - float(before[BODY_X])
        if not blow_up and abs(progress) > SPEED_LIMIT * self.control_dt:
            blow_up = f"{progress:.4g} m in one step, faster than {SPEED_LIMIT:g} m/s"
        if blow_up:
            # Not motion: it pays no progress, and what the agent sees and renders is the last
            # physical state, not numbers that mean nothing.
            state = self._last_physical
            self.sim.set_state(state)
            self.sim.refresh_diagnostics()
            progress = 0.0
            failure = Failure.NUMERICAL.value
        else:
            state = self._last_physical = after
            failure = self._check_failure(state, mean_slip)
        success = failure is None and float(state[BODY_X]) >= self.profile.goal_x
        terms = {
            "progress": progress,
            "time": -self.time_weight * self.control_dt if self.task == "max_velocity" else 0.0,
            "speed": -self.SPEED_WEIGHT * min(float(state[BODY_VX]) ** 2, SPEED_LIMIT**2) * self.control_dt
            if self.task == "min_velocity"
            else 0.0,
            "effort": -self.EFFORT_WEIGHT * float(a @ a) * self.control_dt,
            "failure": -self.FAILURE_PENALTY if failure else 0.0,
            "success": self.SUCCESS_BONUS if success else 0.0,
        }
        reward = float(sum(terms.values()))
        self._failure = failure
        terminated = failure is not None or success
        if terminated:
            self._ended = f"failure {failure!r}" if failure else "success"
        obs = self._observation(state)
        info = self._info(state, failure, terms)
        info["success"] = success
        if blow_up:
            info["numerical"] = blow_up
        if self.render_mode == "human":
            self.render()
        # The time limit is the registry's TimeLimit wrapper's to report: never truncate here.
        return obs, reward, terminated, False, info

    # ------------------------------------------------------------------ planning
    def get_snapshot(self) -> TraverseSnapshot:
        """Everything later steps depend on, for planners that try actions and come back
        (``planners.oracle``): far cheaper than a deepcopy (16 ms), which also copies the space."""
        if self.sim is None:
            raise RuntimeError("call reset() before get_snapshot()")
        return TraverseSnapshot(
            profile=self.profile,
            state=self.sim.get_state(),
            diag=self.sim.diag.copy(),
            time=self.sim.time,
            body_contact=bool(self.sim.contact_data["body_contact"]),
            steps=self.steps,
            history=tuple(self._history),
            last_physical=self._last_physical.copy(),
            failure=self._failure,
            ended=self._ended,
        )

    def set_snapshot(self, snapshot: TraverseSnapshot) -> None:
        """Return to a snapshot of this env's current profile. What follows is the same motion,
        except that chipmunk's cached contact impulses (warm starts) are dropped: a body already
        touching the ground resolves its contact afresh."""
        if self.sim is None or not _same_profile(snapshot.profile, self.profile):
            raise ValueError("a snapshot can only be set on an env on the same profile (this env or a copy of it)")
        self.sim.set_state(snapshot.state)
        self.sim.diag[:] = snapshot.diag
        self.sim.time = snapshot.time
        self.sim.contact_data["body_contact"] = snapshot.body_contact
        self.steps = snapshot.steps
        self._history = list(snapshot.history)
        self._last_physical = snapshot.last_physical.copy()
        self._failure = snapshot.failure
        self._ended = snapshot.ended

    # ------------------------------------------------------------------ model
    def _check_failure(self, state: np.ndarray, mean_slip: float) -> str | None:
        self._history.append(float(state[BODY_X]))
        window = int(round(self.STALL_WINDOW_S / self.control_dt))
        if self.sim.contact_data["body_contact"]:
            return Failure.BODY_CONTACT.value
        if abs(state[BODY_PITCH]) > math.radians(self.params.max_pitch_deg):
            return Failure.PITCH.value
        if state[BODY_VX] < -self.REARWARD_SPEED:
            return Failure.REARWARD.value
        if len(self._history) > window:
            progress = self._history[-1] - self._history[-1 - window]
            if progress < self.STALL_PROGRESS and mean_slip > self.STALL_SLIP:
                return Failure.STALL.value
        return None

    def _observation(self, s: np.ndarray) -> np.ndarray:
        """The observation of the sim's state ``s`` (passed in: a step has it at hand)."""
        breaks, coefficients = self._pieces
        space = self.observation_space
        out = np.empty(space.shape[0], dtype=np.float32)
        diag, goal_x = self.sim.diag, self.profile.goal_x
        return _observe(s, diag, goal_x, breaks, coefficients, space.low, space.high, self._ahead_x, out)

    def _info(self, s: np.ndarray, failure: str | None, terms: dict[str, float]) -> dict[str, Any]:
        d = self.sim.diag
        info = {
            "x": float(s[BODY_X]),
            "y": float(s[BODY_Y]),
            "vx": float(s[BODY_VX]),
            "vy": float(s[BODY_VY]),
            "pitch": float(s[BODY_PITCH]),
            "t": self.steps * self.control_dt,
            "airborne": (bool(d[0, D_CONTACT] == 0.0), bool(d[1, D_CONTACT] == 0.0)),
            "slip": (_finite(float(d[0, D_SLIP])), _finite(float(d[1, D_SLIP]))),
            "failure": failure,
            "terrain": self.profile.name,
        }
        for name, value in terms.items():
            info[f"reward_{name}"] = value
        return info

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array' or 'human'")
            return None
        if self.sim is None:
            raise RuntimeError("call reset() before render()")
        from rough_terrain_gym.envs.traverse.render import TraverseRenderer

        if self._renderer is None:
            self._renderer = TraverseRenderer(
                self.params, human=self.render_mode == "human", fps=self.metadata["render_fps"]
            )
        frame = self._renderer.draw(self.profile, self.sim, self._failure)
        return frame if self.render_mode == "rgb_array" else None
