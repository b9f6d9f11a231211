"""The thesis's depth-first search for maximum- and minimum-velocity trajectories (§3.3.3).

The path is split into ``segments`` pieces by x and the torque range into ``torques`` levels.
From the initial state the vehicle model is driven across one segment at a time with the first
level that carries it across without failure — highest first for the maximum-velocity
trajectory, lowest first for the minimum — and the state at each boundary is stored. Both wheels
get the same torque; in flight only the torque that cancels the bearing friction is applied
(§3.3.2).

Two things make it fast without changing what it finds where the thesis's search succeeds:

* Each segment's first level is found by galloping out from the previous segment's level and
  bisecting: success is monotone along the order in practice.
* When no level crosses a segment, the thesis backs up one segment at a time and retries every
  level, which is exponential when the remedy lies many segments back (a running start before a
  hill too steep for the engine, or braking well before a crest that must not be jumped). Here
  the search backs up instead to the latest segment from which full effort — the order's last
  level, full throttle for the minimum, full brake for the maximum — carries the vehicle across,
  found by doubling the distance back and bisecting, and applies it from there: the run-up or
  the slowing-down starts as late as it can. Where full effort breaks a constraint of its own (a
  braked wheel slipping under ``no_slip``), milder levels from the same end are tried.

The torque is held for ``control_steps`` physics steps at a time (by default ``CONTROL_STEPS``,
20 ms at dt = 2 ms), so a planned trajectory replays exactly through ``HighSpeedTraverse-v0``
whose control interval is the same (``control_hz = 50`` by default; the replay policy plans
with the env's own interval).

This module never imports gymnasium.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time

import numpy as np

from rough_terrain_gym.envs.traverse.terrain import TerrainProfile
from rough_terrain_gym.envs.traverse.vehicle import (
    BODY_PITCH,
    BODY_PITCH_RATE,
    BODY_VX,
    BODY_X,
    D_CONTACT,
    REARWARD_SPEED,
    WHEEL_SPIN,
    Failure,
    VehicleParams,
    VehicleSim,
)

logger = logging.getLogger(__name__)

CONTROL_STEPS = 10
"""Physics steps per torque decision (20 ms at dt = 2 ms): the replay env runs at 50 Hz."""
MIN_SPEED = 0.05
"""m/s: the 'small delta' of §3.3 below which the vehicle has stopped short of the goal."""
NO_SLIP_TOLERANCE = 0.05
"""m/s of contact-point slip that breaks the no-slip constraint (the traction cap was reached)."""
START_GRACE = 1.0
"""s: a segment entered below ``MIN_SPEED`` may take this long to pull away (the suspension is
still settling from rest) before slowness counts as a stall."""
SEGMENT_TIME_LIMIT = 20.0
"""s: a segment not crossed in this long has stalled."""


@dataclasses.dataclass
class Trajectory:
    """A planned trajectory; the lists run along the path.

    :ivar x: shape (k+1,), segment boundaries reached, m.
    :ivar v: shape (k+1,), body forward speed at each boundary, m/s.
    :ivar torque: shape (k,), the torque level chosen for each segment, N m.
    :ivar airborne: shape (k,), whether a wheel left the ground in the segment.
    :ivar states: shape (k+1, 18), the stored states.
    :ivar ok: the goal was reached.
    :ivar failure: why not: the failure that stopped every level, and where.
    """

    x: list[float]
    v: list[float]
    torque: list[float]
    airborne: list[bool]
    states: list[np.ndarray]
    ok: bool
    failure: str | None = None
    failed_segment: int | None = None
    failed_x: float | None = None
    segment_sims: int = 0
    physics_steps: int = 0
    search_exhausted: bool = False
    """The search budget ran out before every combination was tried."""

    def as_json(self) -> dict:
        return {
            "x": self.x,
            "v": self.v,
            "torque": self.torque,
            "airborne": self.airborne,
            "ok": self.ok,
            "failure": self.failure,
            "failed_segment": self.failed_segment,
            "failed_x": self.failed_x,
            "search_exhausted": self.search_exhausted,
        }


class DepthFirstPlanner:
    """Build with the vehicle and terrain, then call :meth:`plan` with ``"max"`` or ``"min"``.

    :param segments: n, the number of terrain segments between ``start_x`` and the goal.
    :param torques: m, torque levels spread evenly over [-max_torque, max_torque].
    :param start_speed: initial forward speed, m/s. :param dt: physics step, s.
    :param no_slip, no_flight: the interaction constraints of Figs 44–45 as extra failures.
    :param control_steps: physics steps per torque decision; a plan replays exactly through the
        env whose control interval is ``control_steps * dt``.
    """

    def __init__(
        self,
        params: VehicleParams,
        terrain: TerrainProfile,
        segments: int = 600,
        torques: int = 80,
        start_x: float = 0.0,
        start_speed: float = 0.0,
        dt: float = 0.002,
        initial_state: np.ndarray | None = None,
        max_segment_sims: int = 50_000,
        initially_in_flight: bool = False,
        no_slip: bool = False,
        no_flight: bool = False,
        control_steps: int = CONTROL_STEPS,
    ) -> None:
        if not (isinstance(control_steps, int) and control_steps >= 1):
            raise ValueError(f"control_steps must be a positive int, got {control_steps!r}")
        if not (isinstance(segments, int) and segments >= 1):
            raise ValueError(f"segments must be a positive int, got {segments!r}")
        if not (isinstance(torques, int) and torques >= 2):
            raise ValueError(f"torques must be an int >= 2, got {torques!r}")
        if not terrain.goal_x > start_x:
            raise ValueError(f"the goal x {terrain.goal_x!r} must lie beyond start_x {start_x!r}")
        self.params = params
        self.terrain = terrain
        self.segments = segments
        # Each level as the env applies it: a float32 action times max_torque.
        fractions = np.linspace(-1.0, 1.0, torques).astype(np.float32).astype(np.float64)
        self.levels = fractions * params.max_torque
        self.boundaries = np.linspace(start_x, terrain.goal_x, segments + 1)
        self.sim = VehicleSim(params, terrain, dt)
        if initial_state is None:
            self.sim.place(start_x, speed=start_speed)
            initial_state = self.sim.get_state()
        self.initial_state = np.asarray(initial_state, dtype=np.float64).copy()
        self.max_segment_sims = int(max_segment_sims)
        self.initially_in_flight = bool(initially_in_flight)
        # Figs 44–45's "interaction constraints": keep traction without slipping, keep contact.
        self.no_slip = bool(no_slip)
        self.no_flight = bool(no_flight)
        self.control_steps = control_steps
        self._max_pitch = math.radians(params.max_pitch_deg)

    def flight_torque(self, state: np.ndarray) -> float:
        """The same torque on both wheels that cancels their mean bearing friction in flight, N m,
        computed as :class:`~rough_terrain_gym.planners.traverse_policies.DFSReplayPolicy` computes it from the
        env's float32 observation, so that a replay is bit-identical."""
        action = flight_action(
            np.float32(state[WHEEL_SPIN[0]]),
            np.float32(state[WHEEL_SPIN[1]]),
            np.float32(state[BODY_PITCH_RATE]),
            self.params.bearing_damping,
            self.params.max_torque,
        )
        return float(action) * self.params.max_torque

    def cross(
        self, state: np.ndarray, torque: float, x_end: float, in_flight: bool = False
    ) -> tuple[str | None, np.ndarray, bool, int, bool]:
        """Drive from ``state`` at ``torque`` until the body passes ``x_end``; ``in_flight`` says
        whether both wheels were off the ground at the end of the last control interval.

        Returns ``(failure or None, end state, airborne, physics steps, in flight at the end)``.
        """
        sim = self.sim
        sim.set_state(state)
        steps = 0
        airborne = False
        limit = int(SEGMENT_TIME_LIMIT / (sim.dt * self.control_steps))
        both = np.empty(2)
        current = state
        previous_speed = state[BODY_VX]
        for _ in range(limit):
            tq = self.flight_torque(current) if in_flight else torque
            both[0] = both[1] = tq
            slip = sim.advance(both, self.control_steps)
            steps += self.control_steps
            current = sim.get_state()
            contact = sim.diag[:, D_CONTACT]
            if self.no_flight and (contact[0] == 0.0 or contact[1] == 0.0):
                return "flight", current, True, steps, in_flight
            if self.no_slip and slip > NO_SLIP_TOLERANCE:
                return "slip", current, airborne, steps, in_flight
            in_flight = contact[0] == 0.0 and contact[1] == 0.0
            airborne = airborne or contact[0] == 0.0 or contact[1] == 0.0
            if not np.all(np.isfinite(current)):
                return Failure.NUMERICAL.value, current, airborne, steps, in_flight
            if sim.contact_data["body_contact"]:
                return Failure.BODY_CONTACT.value, current, airborne, steps, in_flight
            if abs(current[BODY_PITCH]) > self._max_pitch:
                return Failure.PITCH.value, current, airborne, steps, in_flight
            if current[BODY_VX] < -REARWARD_SPEED:
                return Failure.REARWARD.value, current, airborne, steps, in_flight
            if current[BODY_X] >= x_end:
                return None, current, airborne, steps, in_flight
            starting = state[BODY_VX] < MIN_SPEED and steps * sim.dt < START_GRACE  # pulling away from rest
            if current[BODY_VX] < MIN_SPEED and current[BODY_VX] <= previous_speed and not in_flight and not starting:
                return (
                    Failure.STALL.value,
                    current,
                    airborne,
                    steps,
                    in_flight,
                )  # stopped, or stopping, short of the goal
            previous_speed = current[BODY_VX]
        return Failure.STALL.value, current, airborne, steps, in_flight

    def plan(self, kind: str = "max", progress=None) -> Trajectory:
        """The maximum- (``"max"``) or minimum-velocity (``"min"``) trajectory."""
        if kind not in ("max", "min"):
            raise ValueError(f"kind must be 'max' or 'min', got {kind!r}")
        order = self.levels[::-1] if kind == "max" else self.levels
        n = self.segments
        states: list[np.ndarray | None] = [None] * (n + 1)
        states[BODY_X] = self.initial_state
        flight = np.zeros(n + 1, dtype=bool)  # both wheels off the ground on arrival at each boundary
        flight[0] = self.initially_in_flight
        chosen = np.full(n, -1)
        next_level = np.zeros(n, dtype=np.int64)
        airborne = np.zeros(n, dtype=bool)
        last_failure = np.empty(n, dtype=object)
        sims = 0
        physics = 0

        def accept(seg, level, end, flying, flew):
            states[seg + 1] = end
            flight[seg + 1] = flying
            chosen[seg] = level
            airborne[seg] = flew
            next_level[seg] = level + 1

        i = 0
        deepest = 0
        while 0 <= i < n:
            if states[i][BODY_X] >= self.boundaries[i + 1]:
                # Crossed within the previous segment's last control interval: the torque acting
                # here was that segment's, and there is nothing to choose.
                states[i + 1] = states[i]
                flight[i + 1] = flight[i]
                chosen[i] = chosen[i - 1] if i > 0 else 0
                next_level[i] = order.size
                i += 1
                continue
            crossed = False
            first = next_level[i]
            if first == 0:
                # A fresh visit: success is monotone along the order in practice (more torque
                # does not make a crawl stall; less does not make a run crash), so bisect for
                # the first level that crosses; the scan below confirms it or carries on.
                cache = {}

                def probe(j, i=i, cache=cache):
                    nonlocal sims, physics
                    if j not in cache:
                        failure, end, flew, steps, flying = self.cross(
                            states[i], order[j], self.boundaries[i + 1], flight[i]
                        )
                        sims += 1
                        physics += steps
                        cache[j] = (failure, end, flew, flying)
                        if failure is not None:
                            last_failure[i] = failure
                    return cache[j][0] is None

                # Gallop out from the previous segment's level (the actuation is smooth along the
                # path, so the answer is usually a level or two away), then bisect the bracket.
                guess = int(chosen[i - 1]) if i > 0 and chosen[i - 1] >= 0 else 0
                if probe(guess):
                    hi_j, step = guess, 1
                    lo_j = guess
                    while lo_j > 0:
                        lo_j = max(guess - step, 0)
                        if not probe(lo_j):
                            lo_j += 1
                            break
                        hi_j = lo_j
                        step *= 2
                    lo_j = min(lo_j, hi_j)
                else:
                    lo_j, step = guess + 1, 1
                    hi_j = order.size - 1
                    while lo_j <= hi_j:
                        cand = min(guess + step, order.size - 1)
                        if probe(cand):
                            hi_j = cand
                            break
                        lo_j = cand + 1
                        if cand == order.size - 1:
                            break
                        step *= 2
                    if lo_j > hi_j:
                        lo_j = order.size  # nothing crosses: the scan below is empty
                while lo_j < hi_j:
                    mid = (lo_j + hi_j) // 2
                    if probe(mid):
                        hi_j = mid
                    else:
                        lo_j = mid + 1
                first = lo_j
                if first in cache and cache[first][0] is None:
                    _f, end, flew, flying = cache[first]
                    accept(i, first, end, flying, flew)
                    crossed = True
            if not crossed:
                for j in range(first, order.size):
                    if sims >= self.max_segment_sims:
                        reason = last_failure[deepest] if deepest < n and last_failure[deepest] else "saturated"
                        logger.warning(
                            "%s trajectory: search budget of %d segment simulations spent; deepest "
                            "segment %d (x = %.2f m) fails by %s",
                            kind,
                            sims,
                            deepest,
                            self.boundaries[deepest],
                            reason,
                        )
                        return self._result(
                            kind, states, chosen, order, airborne, deepest, reason, sims, physics, exhausted=True
                        )
                    failure, end, flew, steps, flying = self.cross(
                        states[i], order[j], self.boundaries[i + 1], flight[i]
                    )
                    sims += 1
                    physics += steps
                    if failure is None:
                        accept(i, j, end, flying, flew)
                        crossed = True
                        break
                    last_failure[i] = failure
            if crossed:
                i += 1
                if i > deepest:
                    deepest = i
                    if progress is not None:
                        progress(1)
            else:
                # Segment i cannot be crossed from its stored state. Back up to the latest
                # earlier segment from which full effort (the order's last level: full throttle
                # for the minimum, full brake for the maximum) carries the vehicle across it, and
                # apply full effort from there: the run-up or the slowing-down starts as late as
                # it can. (The thesis's one-level-at-a-time back-up finds the same stretch, but
                # after trying every combination of levels along it.)
                # Full effort first; where it breaks a constraint of its own (a locked wheel
                # slipping under no_slip), progressively milder levels from the same end.
                for effort_index in range(order.size - 1, (order.size - 1) // 2 - 1, -max(1, order.size // 16)):
                    rescue = self._latest_rescue(i, states, flight, order[effort_index])
                    sims += rescue[-2]
                    physics += rescue[-1]
                    if rescue[0] is not None:
                        break
                if rescue[0] is None:
                    i = -1
                    break
                k, run = rescue[0], rescue[1]
                for seg, (end, flying, flew) in enumerate(run, start=k):
                    chosen[seg] = effort_index
                    states[seg + 1] = end
                    flight[seg + 1] = flying
                    airborne[seg] = flew
                    next_level[seg] = order.size  # committed: a deeper rescue may still replace it
                i = k + len(run)
                if i > deepest:
                    deepest = i
                if sims >= self.max_segment_sims:
                    reason = last_failure[deepest] if deepest < n and last_failure[deepest] else "saturated"
                    return self._result(
                        kind, states, chosen, order, airborne, deepest, reason, sims, physics, exhausted=True
                    )
        if i < 0:
            at = deepest
            reason = last_failure[at] if at < n and last_failure[at] is not None else "saturated"
            logger.info(
                "%s trajectory: no level crosses segment %d at x = %.2f m (%s)", kind, at, self.boundaries[at], reason
            )
            return self._result(kind, states, chosen, order, airborne, at, reason, sims, physics)
        return self._result(kind, states, chosen, order, airborne, None, None, sims, physics)

    def _run_full(self, state, in_flight, torque, k, f):
        """Cross segments k..f at ``torque``; returns ``(ok, [(state, in flight, airborne)] per
        segment crossed, sims, steps)``."""
        run = []
        sims = 0
        steps = 0
        for seg in range(k, f + 1):
            if state[BODY_X] >= self.boundaries[seg + 1]:
                run.append((state, in_flight, False))
                continue
            failure, state, flew, used, in_flight = self.cross(state, torque, self.boundaries[seg + 1], in_flight)
            sims += 1
            steps += used
            if failure is not None:
                return False, run, sims, steps
            run.append((state, in_flight, flew))
        return True, run, sims, steps

    def _latest_rescue(self, f, states, flight, effort):
        """The latest segment k < f from which ``effort`` on k..f crosses segment f: searched by
        doubling the distance back and then bisecting (an earlier start never hurts). Returns
        ``(k, run, sims, steps)``, k None if even the first segment cannot."""
        sims = 0
        steps = 0
        tried: dict[int, tuple] = {}

        def works(k: int) -> bool:
            nonlocal sims, steps
            if k not in tried:
                ok, run, s_used, p_used = self._run_full(states[k], flight[k], effort, k, f)
                sims += s_used
                steps += p_used
                tried[k] = (ok, run)
            return tried[k][0]

        late, distance = f, 1  # `late` fails (f itself did); look for an earlier k that works
        early = None
        while True:
            k = max(f - distance, 0)
            if works(k):
                early = k
                break
            late = k
            if k == 0:
                return None, None, sims, steps
            distance *= 2
        while late - early > 1:
            mid = (late + early) // 2
            if works(mid):
                early = mid
            else:
                late = mid
        return early, tried[early][1], sims, steps

    def _result(
        self, kind, states, chosen, order, airborne, failed_at, failure, sims, physics, exhausted=False
    ) -> Trajectory:
        k = 0
        while k < self.segments and chosen[k] >= 0 and states[k + 1] is not None:
            k += 1
        kept = [states[i] for i in range(k + 1)]
        return Trajectory(
            x=[float(s[BODY_X]) for s in kept],
            v=[float(s[BODY_VX]) for s in kept],
            torque=[float(order[chosen[i]]) for i in range(k)],
            airborne=[bool(airborne[i]) for i in range(k)],
            states=kept,
            ok=failed_at is None,
            failure=failure,
            failed_segment=failed_at,
            failed_x=None if failed_at is None else float(self.boundaries[failed_at]),
            segment_sims=sims,
            physics_steps=physics,
            search_exhausted=exhausted,
        )


def flight_action(spin_front, spin_rear, pitch_rate, bearing_damping: float, max_torque: float) -> np.float32:
    """The float32 action whose torque cancels the wheels' mean bearing friction (§3.3.2)."""
    torque = -bearing_damping * (0.5 * (float(spin_front) + float(spin_rear)) - float(pitch_rate))
    return np.float32(min(max(torque / max_torque, -1.0), 1.0))


def plan_both(
    params: VehicleParams,
    terrain: TerrainProfile,
    segments: int = 600,
    torques: int = 80,
    start_speed: float = 0.0,
    progress=None,
) -> dict:
    """Both trajectories of one terrain, timed; what ``rtg plan`` reports."""
    start = time.perf_counter()
    results = {}
    sims = 0
    physics = 0
    for kind in ("max", "min"):
        planner = DepthFirstPlanner(params, terrain, segments, torques, start_speed=start_speed)
        results[kind] = planner.plan(kind, progress=progress)
        sims += results[kind].segment_sims
        physics += results[kind].physics_steps
    return {"wall_time_s": time.perf_counter() - start, "segment_sims": sims, "physics_steps": physics, **results}


def take_off_outcome(
    params: VehicleParams, terrain: TerrainProfile, speed: float, dt: float = 0.002, gain: float = 0.5
) -> tuple[str | None, float]:
    """Drive the profile holding ``speed`` (proportional control on the wheels, the bearing-
    cancelling torque in flight) and report ``(failure or None, x reached)``."""
    planner = DepthFirstPlanner(params, terrain, segments=1, torques=2, start_speed=speed, dt=dt)
    sim = planner.sim
    sim.set_state(planner.initial_state)
    max_pitch = math.radians(params.max_pitch_deg)
    in_flight = False
    budget = int((2.0 * terrain.goal_x / max(speed, 0.5) + 10.0) / (dt * CONTROL_STEPS))
    both = np.empty(2)
    state = planner.initial_state
    for _ in range(budget):
        tq = (
            planner.flight_torque(state)
            if in_flight
            else float(np.clip(gain * (speed - state[BODY_VX]), -1.0, 1.0)) * params.max_torque
        )
        both[:] = tq
        sim.advance(both, CONTROL_STEPS)
        state = sim.get_state()
        in_flight = sim.diag[0, D_CONTACT] == 0.0 and sim.diag[1, D_CONTACT] == 0.0
        if sim.contact_data["body_contact"]:
            return Failure.BODY_CONTACT.value, float(state[BODY_X])
        if abs(state[BODY_PITCH]) > max_pitch:
            return Failure.PITCH.value, float(state[BODY_X])
        if state[BODY_VX] < -REARWARD_SPEED:
            return Failure.REARWARD.value, float(state[BODY_X])
        if state[BODY_X] >= terrain.goal_x:
            return None, float(state[BODY_X])
    return Failure.STALL.value, float(state[BODY_X])


def island_scan(params: VehicleParams, terrain: TerrainProfile, speeds: np.ndarray) -> dict:
    """Success or failure against take-off speed; ``islands`` lists failing bands that lie
    between successful speeds (the islands of inadmissibility of §3.3, Figs 31–33)."""
    outcomes = [take_off_outcome(params, terrain, float(v)) for v in speeds]
    ok = [failure is None for failure, _x in outcomes]
    islands = []
    k = 0
    while k < len(ok):
        if not ok[k] and any(ok[:k]) and any(ok[k:]):
            start = k
            while k < len(ok) and not ok[k]:
                k += 1
            if k < len(ok):
                islands.append(
                    {
                        "from": float(speeds[start]),
                        "to": float(speeds[k - 1]),
                        "failures": sorted({outcomes[j][0] for j in range(start, k)}),
                    }
                )
        k += 1
    return {
        "speed": [float(v) for v in speeds],
        "ok": ok,
        "failure": [f for f, _x in outcomes],
        "x_reached": [x for _f, x in outcomes],
        "islands": islands,
    }
