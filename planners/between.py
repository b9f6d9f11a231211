"""Velocity profiles between the maximum and minimum trajectories (thesis §3.3, Figs 31–34).

The thesis conjectures that the band between a terrain's maximum- and minimum-velocity
trajectories measures its traversability (Fig 34), but warns that the band is not proven safe:
an island of inadmissibility may lie inside it (Figs 31–33). This module samples the band and
simulates each sample.

The family of profiles: for a weight w in [0, 1], the speed profile

    v_w(x) = v_min(x) + w (v_max(x) - v_min(x))

over the depth-first search's segment boundaries, and the actuation that goes with it,

    tau_w(x) = tau_min(x) + w (tau_max(x) - tau_min(x)),

the two trajectories' torque levels blended segment by segment. A speed controller tracks
v_w: the blended torque is its feedforward and ``gain * max_torque * (v_w(x) - v)`` its
feedback, clipped to the torque limit; with both wheels off the ground it applies the
bearing-cancelling torque, as the planner does (§3.3.2). At w = 1 and w = 0 the feedforward
is the planned actuation itself and the feedback is off, so the tracker replays the two
trajectories exactly (feedback towards the linear interpolation of v_w between boundaries
would push a marginal bound, a minimum crawling off a lip, off its plan). (Tracking v_w by feedback alone lags the
trajectories by the controller's error; from rest, where v_w(0) = 0, it would not start.)

Each run records its centre-of-mass path, every landing after a flight (which wheels touched
first, where, at what pitch) and the failure that ended it (§3.3.1's pitch, rearward and stall,
and body contact). This module never imports gymnasium.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from rough_terrain_gym.envs.traverse.terrain import TerrainProfile
from rough_terrain_gym.envs.traverse.vehicle import (
    BODY_PITCH,
    BODY_PITCH_RATE,
    BODY_VX,
    BODY_X,
    BODY_Y,
    D_CONTACT,
    FRONT_WHEEL,
    PART_X,
    REAR_WHEEL,
    REARWARD_SPEED,
    WHEEL_SPIN,
    Failure,
    VehicleParams,
    VehicleSim,
)
from rough_terrain_gym.planners.dfs import CONTROL_STEPS, FLIGHT_TORQUES, Trajectory, flight_action

TRACKING_GAIN = 0.5
"""Feedback of the speed controller, torque fraction per m/s of speed error: the gain of the
reference speed-hold policy (``planners/traverse_policies.py``)."""
MAX_PROFILES = 200
"""Most profiles one call samples: each is a full simulation of the traverse."""
MIN_FLIGHT = 0.1
"""s with both wheels off the ground that make a flight (and its end a landing); shorter
losses of contact are bumps, not jumps."""
STALL_TIME = 5.0
"""s over which the body must advance ``STALL_DISTANCE`` while a wheel is on the ground."""
STALL_DISTANCE = 0.05
"""m: less progress than this over ``STALL_TIME`` is §3.3.1's stall ("a lack of progress along
the path"); the minimum trajectory crawls at 0.05–0.2 m/s, which is 5–20 times more."""
TIME_MARGIN = 60.0
"""s a run may take beyond the slower trajectory's planned time before it counts as stalled."""


@dataclasses.dataclass
class Landing:
    """The first ground contact after a flight of at least ``MIN_FLIGHT``.

    :ivar x: body CoM x at touchdown, m. :ivar front, rear: which wheels were touching at the
        first physics step of contact. :ivar pitch_deg: body pitch then, deg (nose up positive).
    :ivar front_wheel_x, rear_wheel_x: the wheel centres' x then, m. :ivar flight_s: time in the
        air before it, s. :ivar front_down_x: body x where the front wheel then touched, m (None
        if it did not before the run ended); equal to ``x`` where the front touched first.
    """

    x: float
    front: bool
    rear: bool
    pitch_deg: float
    front_wheel_x: float
    rear_wheel_x: float
    flight_s: float
    front_down_x: float | None

    @property
    def rear_only(self) -> bool:
        """Only the rear wheel touched at first."""
        return self.rear and not self.front

    def as_json(self) -> dict:
        return {
            "x": self.x,
            "wheels": "both" if self.front and self.rear else ("front" if self.front else "rear"),
            "pitch_deg": self.pitch_deg,
            "front_wheel_x": self.front_wheel_x,
            "rear_wheel_x": self.rear_wheel_x,
            "flight_s": self.flight_s,
            "front_down_x": self.front_down_x,
        }


@dataclasses.dataclass
class ProfileRun:
    """One simulated traverse tracking v_w.

    :ivar weight: w. :ivar ok: the goal was reached. :ivar failure: why not (a
        :class:`~rough_terrain_gym.envs.traverse.vehicle.Failure` value). :ivar failed_x: body x
        at the failure, m. :ivar time_s: time to the goal or the failure, s.
    :ivar states: shape (k, 18), the state at the end of every control interval.
    :ivar target: shape (k,), v_w at the body's x then, m/s. :ivar landings: in order.
    """

    weight: float
    ok: bool
    failure: str | None
    failed_x: float | None
    time_s: float
    states: np.ndarray
    target: np.ndarray
    landings: list[Landing]

    @property
    def x(self) -> np.ndarray:
        """shape (k,): body CoM x, m."""
        return self.states[:, BODY_X]

    @property
    def y(self) -> np.ndarray:
        """shape (k,): body CoM height, m."""
        return self.states[:, BODY_Y]

    @property
    def v(self) -> np.ndarray:
        """shape (k,): body forward speed, m/s."""
        return self.states[:, BODY_VX]

    @property
    def pitch_deg(self) -> np.ndarray:
        """shape (k,): body pitch, deg."""
        return np.degrees(self.states[:, BODY_PITCH])

    @property
    def rear_landing_flip(self) -> bool:
        """The thesis's island case (§3.3, Fig 33): the last landing before the failure put only
        the rear wheel down, and the body pitched past the limit before the front wheel touched."""
        if self.failure != Failure.PITCH.value or not self.landings:
            return False
        last = self.landings[-1]
        return last.rear_only and last.front_down_x is None

    def as_json(self) -> dict:
        return {
            "weight": self.weight,
            "ok": self.ok,
            "failure": self.failure,
            "failed_x": self.failed_x,
            "time_s": self.time_s,
            "top_speed": float(self.v.max()) if self.v.size else 0.0,
            "rear_landing_flip": self.rear_landing_flip,
            "landings": [landing.as_json() for landing in self.landings],
        }


@dataclasses.dataclass
class BetweenResult:
    """The profiles between a maximum and a minimum trajectory, and their outcomes.

    :ivar runs: the K profiles, w ascending, strictly between 0 and 1.
    :ivar max_run, min_run: the same tracker at w = 1 and w = 0: the two trajectories replayed.
    :ivar islands: failing runs of profiles with surviving profiles (or bounds) on both sides:
        ``{"from": w, "to": w, "failures": [...]}``. :ivar params: the vehicle.
    """

    runs: list[ProfileRun]
    max_run: ProfileRun
    min_run: ProfileRun
    islands: list[dict]
    gain: float
    wall_time_s: float
    params: VehicleParams

    def as_json(self) -> dict:
        return {
            "gain": self.gain,
            "wall_time_s": round(self.wall_time_s, 3),
            "survivors": sum(run.ok for run in self.runs),
            "profiles": [run.as_json() for run in self.runs],
            "max_replay": self.max_run.as_json(),
            "min_replay": self.min_run.as_json(),
            "islands": self.islands,
        }


def profile_weights(count: int) -> np.ndarray:
    """``count`` weights evenly inside (0, 1): k / (count + 1) for k = 1..count."""
    if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or not 1 <= count <= MAX_PROFILES:
        raise ValueError(f"the number of profiles must be an int from 1 to {MAX_PROFILES}, got {count!r}")
    return np.arange(1, count + 1) / (count + 1.0)


class ProfileTracker:
    """Tracks the profiles between two depth-first trajectories of one terrain and start.

    :param params: the vehicle. :param terrain: the profile both trajectories crossed.
    :param max_traj, min_traj: the planner's trajectories (both must have reached the goal).
    :param boundaries: shape (n+1,), the planner's segment boundaries, m.
    :param initial_state: shape (18,), the state both started from.
    :param dt: physics step, s. :param control_steps: physics steps per torque decision.
    :param gain: feedback, torque fraction per m/s of speed error (>= 0; 0: the blended
        actuation alone). :param flight_torque: the planner's flight rule (``"thesis"`` or
        ``"level"``), as :class:`~rough_terrain_gym.planners.dfs.DepthFirstPlanner` takes it.
    """

    def __init__(
        self,
        params: VehicleParams,
        terrain: TerrainProfile,
        max_traj: Trajectory,
        min_traj: Trajectory,
        boundaries: np.ndarray,
        initial_state: np.ndarray,
        dt: float = 0.002,
        control_steps: int = CONTROL_STEPS,
        gain: float = TRACKING_GAIN,
        flight_torque: str = "thesis",
    ) -> None:
        for name, traj in (("maximum", max_traj), ("minimum", min_traj)):
            if not traj.ok:
                raise ValueError(
                    f"the {name} trajectory did not reach the goal ({traj.failure} at x = {traj.failed_x}): "
                    "there is no band between the two to sample"
                )
        boundaries = np.asarray(boundaries, dtype=np.float64)
        n = boundaries.size - 1
        if n < 1 or len(max_traj.torque) != n or len(min_traj.torque) != n:
            raise ValueError(
                f"boundaries give {n} segments, the trajectories {len(max_traj.torque)} and {len(min_traj.torque)}"
            )
        if not (isinstance(gain, (int, float)) and math.isfinite(gain) and gain >= 0.0):
            raise ValueError(f"gain must be a finite number >= 0 (torque fraction per m/s), got {gain!r}")
        if flight_torque not in FLIGHT_TORQUES:
            raise ValueError(f"flight_torque must be one of {FLIGHT_TORQUES}, got {flight_torque!r}")
        if not (isinstance(control_steps, int) and control_steps >= 1):
            raise ValueError(f"control_steps must be a positive int, got {control_steps!r}")
        self.params = params
        self.terrain = terrain
        self.boundaries = boundaries
        # Both speeds on the boundaries: a trajectory's stored x is where its body passed each
        # boundary, a little beyond it.
        self.v_max = np.interp(boundaries, max_traj.x, max_traj.v)
        self.v_min = np.interp(boundaries, min_traj.x, min_traj.v)
        self.tau_max = np.asarray(max_traj.torque, dtype=np.float64)
        self.tau_min = np.asarray(min_traj.torque, dtype=np.float64)
        self.initial_state = np.asarray(initial_state, dtype=np.float64).copy()
        self.sim = VehicleSim(params, terrain, dt)
        self.control_steps = control_steps
        self.gain = float(gain)
        self.flight_torque = flight_torque
        slowest = max(max_traj.time_s or 0.0, min_traj.time_s or 0.0)
        self.time_limit = 2.0 * slowest + TIME_MARGIN
        self._max_pitch = math.radians(params.max_pitch_deg)

    def target(self, weight: float) -> np.ndarray:
        """shape (n+1,): v_w on the boundaries, m/s."""
        return self.v_min + weight * (self.v_max - self.v_min)

    def run(self, weight: float) -> ProfileRun:
        """Simulate the traverse tracking v_w from the trajectories' start state."""
        if not (isinstance(weight, (int, float, np.floating)) and 0.0 <= weight <= 1.0):
            raise ValueError(f"weight must be a number in [0, 1], got {weight!r}")
        weight = float(weight)
        params, sim = self.params, self.sim
        target_v = self.target(weight)
        feedforward = self.tau_min + weight * (self.tau_max - self.tau_min)
        limit = params.max_torque
        # At w = 0 and w = 1 the feedforward is the planned actuation itself: no feedback, so
        # that the bounds replay their trajectories exactly. v_w is interpolated linearly
        # between boundaries, so feedback there would push a marginal trajectory (a minimum
        # crawling off a lip) off its plan, and the band's bounds would fail where the planner
        # had found them safe.
        gain = 0.0 if weight in (0.0, 1.0) else self.gain
        sim.set_state(self.initial_state)
        state = self.initial_state
        both = np.empty(2)
        in_flight = False
        step_count = 0
        states: list[np.ndarray] = []
        targets: list[float] = []
        landings: list[Landing] = []
        contact = (True, True)  # at rest on the ground
        off_since: int | None = None  # physics step at which both wheels last left the ground
        waiting_front: Landing | None = None  # a rear-first landing whose front wheel is still up
        progress_mark = (0, float(state[BODY_X]))
        failure = None
        intervals = int(self.time_limit / (sim.dt * self.control_steps)) + 1
        n = feedforward.size
        for _ in range(intervals):
            x = float(state[BODY_X])
            k = min(max(int(np.searchsorted(self.boundaries, x, side="right")) - 1, 0), n - 1)
            wanted = float(np.interp(x, self.boundaries, target_v))
            if in_flight:
                # As the planner computes it, from float32 values, so that a replay is exact.
                action = flight_action(
                    np.float32(state[WHEEL_SPIN[0]]),
                    np.float32(state[WHEEL_SPIN[1]]),
                    np.float32(state[BODY_PITCH_RATE]),
                    params.bearing_damping,
                    limit,
                )
                cancelling = float(action) * limit
                torque = cancelling if self.flight_torque == "thesis" else max(feedforward[k], cancelling)
            else:
                torque = min(max(feedforward[k] + gain * limit * (wanted - float(state[BODY_VX])), -limit), limit)
            both[0] = both[1] = torque
            if all(contact):
                sim.advance(both, self.control_steps)
                step_count += self.control_steps
                now = (sim.diag[0, D_CONTACT] > 0.0, sim.diag[1, D_CONTACT] > 0.0)
                if not any(now):
                    off_since = step_count
                contact = now
            else:
                # A wheel is off the ground: one physics step at a time, so that a landing's
                # first touch is seen (the torque is still held for the whole interval).
                for _step in range(self.control_steps):
                    sim.advance(both, 1)
                    step_count += 1
                    now = (sim.diag[0, D_CONTACT] > 0.0, sim.diag[1, D_CONTACT] > 0.0)
                    if not any(now) and any(contact):
                        off_since = step_count
                    elif any(now) and not any(contact) and off_since is not None:
                        airborne = (step_count - off_since) * sim.dt
                        if airborne >= MIN_FLIGHT:
                            touch = sim.get_state()
                            landing = Landing(
                                x=float(touch[BODY_X]),
                                front=bool(now[0]),
                                rear=bool(now[1]),
                                pitch_deg=math.degrees(float(touch[BODY_PITCH])),
                                front_wheel_x=float(touch[FRONT_WHEEL + PART_X]),
                                rear_wheel_x=float(touch[REAR_WHEEL + PART_X]),
                                flight_s=airborne,
                                front_down_x=float(touch[BODY_X]) if now[0] else None,
                            )
                            landings.append(landing)
                            waiting_front = None if now[0] else landing
                    if waiting_front is not None and now[0]:
                        waiting_front.front_down_x = float(sim.get_state()[BODY_X])
                        waiting_front = None
                    contact = now
            state = sim.get_state()
            states.append(state)
            targets.append(wanted)
            in_flight = not any(contact)
            if not np.all(np.isfinite(state)):
                failure = Failure.NUMERICAL.value
            elif sim.contact_data["body_contact"]:
                failure = Failure.BODY_CONTACT.value
            elif abs(state[BODY_PITCH]) > self._max_pitch:
                failure = Failure.PITCH.value
            elif state[BODY_VX] < -REARWARD_SPEED:
                failure = Failure.REARWARD.value
            elif state[BODY_X] >= self.terrain.goal_x:
                break
            elif not in_flight:
                mark_step, mark_x = progress_mark
                if (step_count - mark_step) * sim.dt >= STALL_TIME:
                    if state[BODY_X] - mark_x < STALL_DISTANCE:
                        failure = Failure.STALL.value
                    progress_mark = (step_count, float(state[BODY_X]))
            if failure is not None:
                break
        else:
            failure = Failure.STALL.value  # out of time short of the goal
        end = np.array(states)
        return ProfileRun(
            weight=weight,
            ok=failure is None,
            failure=failure,
            failed_x=None if failure is None else float(state[BODY_X]),
            time_s=step_count * sim.dt,
            states=end,
            target=np.array(targets),
            landings=landings,
        )


def find_islands(runs: list[ProfileRun]) -> list[dict]:
    """Failing runs of profiles (w ascending) with a surviving profile on both sides."""
    ok = [run.ok for run in runs]
    islands = []
    k = 0
    while k < len(runs):
        if not ok[k] and any(ok[:k]):
            start = k
            while k < len(runs) and not ok[k]:
                k += 1
            if k < len(runs):
                islands.append(
                    {
                        "from": runs[start].weight,
                        "to": runs[k - 1].weight,
                        "failures": sorted({runs[j].failure for j in range(start, k)}),
                    }
                )
        k += 1
    return islands


def between_profiles(
    params: VehicleParams,
    terrain: TerrainProfile,
    max_traj: Trajectory,
    min_traj: Trajectory,
    boundaries: np.ndarray,
    initial_state: np.ndarray,
    count: int,
    dt: float = 0.002,
    control_steps: int = CONTROL_STEPS,
    gain: float = TRACKING_GAIN,
    flight_torque: str = "thesis",
    progress=None,
) -> BetweenResult:
    """``count`` profiles between the two trajectories (:func:`profile_weights`), each tracked
    and simulated, and the two trajectories replayed by the same tracker. ``progress(1)`` is
    called after each simulation. The arguments are :class:`ProfileTracker`'s."""
    weights = profile_weights(count)
    started = time.perf_counter()
    tracker = ProfileTracker(
        params, terrain, max_traj, min_traj, boundaries, initial_state, dt, control_steps, gain, flight_torque
    )
    runs = []
    for weight in [0.0, *weights, 1.0]:
        runs.append(tracker.run(weight))
        if progress is not None:
            progress(1)
    return BetweenResult(
        runs=runs[1:-1],
        max_run=runs[-1],
        min_run=runs[0],
        islands=find_islands(runs),
        gain=float(gain),
        wall_time_s=time.perf_counter() - started,
        params=params,
    )
