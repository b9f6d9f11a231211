"""The thesis's depth-first search for maximum- and minimum-velocity trajectories (§3.3.3).

The path is split into ``segments`` pieces by x and the torque range into ``torques`` levels.
From the initial state the vehicle model is driven across one segment at a time with the first
level that carries it across without failure — highest first for the maximum-velocity
trajectory, lowest first for the minimum — and the state at each boundary is stored. When no
level crosses a segment from its stored state, the search backs up one segment and tries that
segment's next level, as far back as needed, until the goal is reached or every level of the
first segment has failed. Both wheels get the same torque; in flight only the torque that
cancels the bearing friction is applied (§3.3.2).

The torque is held for ``CONTROL_STEPS`` physics steps at a time (10 ms at dt = 2 ms), so a
planned trajectory replays exactly through ``HighSpeedTraverse-v0`` at ``control_hz = 100``.

This module never imports gymnasium.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time

import numpy as np

from envs.traverse.terrain import TerrainProfile
from envs.traverse.vehicle import D_CONTACT, VehicleParams, VehicleSim

logger = logging.getLogger(__name__)

CONTROL_STEPS = 5
"""Physics steps per torque decision (10 ms at dt = 2 ms): the replay env runs at 100 Hz."""
REARWARD_SPEED = 0.2
"""m/s backward that is a failure, as in the env."""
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
    ) -> None:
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
        self._max_pitch = math.radians(params.max_pitch_deg)

    def flight_torque(self, state: np.ndarray) -> float:
        """The same torque on both wheels that cancels their mean bearing friction in flight, N m,
        computed as :class:`~planners.traverse_policies.DFSReplayPolicy` computes it from the
        env's float32 observation, so that a replay is bit-identical."""
        action = flight_action(
            np.float32(state[11]),
            np.float32(state[17]),
            np.float32(state[5]),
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
        limit = int(SEGMENT_TIME_LIMIT / (sim.dt * CONTROL_STEPS))
        both = np.empty(2)
        current = state
        previous_speed = state[3]
        for _ in range(limit):
            tq = self.flight_torque(current) if in_flight else torque
            both[0] = both[1] = tq
            slip = sim.advance(both, CONTROL_STEPS)
            steps += CONTROL_STEPS
            current = sim.get_state()
            contact = sim.diag[:, D_CONTACT]
            if self.no_flight and (contact[0] == 0.0 or contact[1] == 0.0):
                return "flight", current, True, steps, in_flight
            if self.no_slip and slip > NO_SLIP_TOLERANCE:
                return "slip", current, airborne, steps, in_flight
            in_flight = contact[0] == 0.0 and contact[1] == 0.0
            airborne = airborne or contact[0] == 0.0 or contact[1] == 0.0
            if not np.all(np.isfinite(current)):
                return "numerical", current, airborne, steps, in_flight
            if sim.contact_data["body_contact"]:
                return "body_contact", current, airborne, steps, in_flight
            if abs(current[2]) > self._max_pitch:
                return "pitch", current, airborne, steps, in_flight
            if current[3] < -REARWARD_SPEED:
                return "rearward", current, airborne, steps, in_flight
            if current[0] >= x_end:
                return None, current, airborne, steps, in_flight
            starting = state[3] < MIN_SPEED and steps * sim.dt < START_GRACE  # pulling away from rest
            if current[3] < MIN_SPEED and current[3] <= previous_speed and not in_flight and not starting:
                return "stall", current, airborne, steps, in_flight  # stopped, or stopping, short of the goal
            previous_speed = current[3]
        return "stall", current, airborne, steps, in_flight

    def plan(self, kind: str = "max", progress=None) -> Trajectory:
        """The maximum- (``"max"``) or minimum-velocity (``"min"``) trajectory."""
        if kind not in ("max", "min"):
            raise ValueError(f"kind must be 'max' or 'min', got {kind!r}")
        order = self.levels[::-1] if kind == "max" else self.levels
        n = self.segments
        states: list[np.ndarray | None] = [None] * (n + 1)
        states[0] = self.initial_state
        flight = np.zeros(n + 1, dtype=bool)  # both wheels off the ground on arrival at each boundary
        flight[0] = self.initially_in_flight
        chosen = np.full(n, -1)
        next_level = np.zeros(n, dtype=np.int64)
        airborne = np.zeros(n, dtype=bool)
        last_failure = np.empty(n, dtype=object)
        sims = 0
        physics = 0
        i = 0
        deepest = 0
        while 0 <= i < n:
            if states[i][0] >= self.boundaries[i + 1]:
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
                    states[i + 1] = end
                    flight[i + 1] = flying
                    chosen[i] = first
                    airborne[i] = flew
                    next_level[i] = first + 1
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
                        states[i + 1] = end
                        flight[i + 1] = flying
                        chosen[i] = j
                        airborne[i] = flew
                        next_level[i] = j + 1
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
                # earlier segment from which it can, and take there the first level (after the
                # ones already tried) that makes it crossable: a depth-first search that skips
                # the levels which, success being monotone along the order, cannot help.
                jump = self._back_jump(i, states, flight, order, next_level)
                sims += jump[-2]
                physics += jump[-1]
                if jump[0] is None:
                    i = -1
                    break
                k, j, end, flying, flew = jump[:5]
                chosen[k] = j
                states[k + 1] = end
                flight[k + 1] = flying
                airborne[k] = flew
                next_level[k] = j + 1
                next_level[k + 1 : i + 1] = 0
                i = k + 1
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

    def _run_through(self, state, in_flight, first, k, f, safest):
        """Cross segment k at torque ``first``, then k+1..f at ``safest``.

        Returns ``(crossed f, state after k, in flight after k, airborne in k, sims, steps)``.
        """
        sims = 0
        steps = 0
        after_k = None
        flying_k = False
        airborne_k = False
        for seg in range(k, f + 1):
            if state[0] >= self.boundaries[seg + 1]:
                if seg == k:
                    after_k, flying_k = state, in_flight
                continue
            failure, state, flew, used, in_flight = self.cross(
                state, first if seg == k else safest, self.boundaries[seg + 1], in_flight
            )
            sims += 1
            steps += used
            if failure is not None:
                return False, after_k, flying_k, airborne_k, sims, steps
            if seg == k:
                after_k, flying_k, airborne_k = state, in_flight, flew
        return True, after_k, flying_k, airborne_k, sims, steps

    def _back_jump(self, f, states, flight, order, next_level):
        """The latest segment k < f, and its first untried level j, from which segment f can be
        crossed (with the order's last, safest level on k+1..f); ``k`` is None if there is none.

        Returns ``(k, j, state after k, in flight after k, airborne in k, sims, steps)``.
        """
        safest = order[-1]
        sims = 0
        steps = 0
        for k in range(f - 1, -1, -1):
            lo = int(next_level[k])
            if lo >= order.size or states[k] is None:
                continue
            ok, *_rest, s_used, p_used = self._run_through(states[k], flight[k], safest, k, f, safest)
            sims += s_used
            steps += p_used
            if not ok:
                continue
            hi = order.size - 1  # the safest level is known to work
            best = None
            while lo < hi:
                mid = (lo + hi) // 2
                ok, end, flying, flew, s_used, p_used = self._run_through(
                    states[k], flight[k], order[mid], k, f, safest
                )
                sims += s_used
                steps += p_used
                if ok:
                    hi = mid
                    best = (end, flying, flew, mid)
                else:
                    lo = mid + 1
            if best is None or best[3] != lo:
                ok, end, flying, flew, s_used, p_used = self._run_through(states[k], flight[k], order[lo], k, f, safest)
                sims += s_used
                steps += p_used
                best = (end, flying, flew, lo)
            return k, lo, best[0], best[1], best[2], sims, steps
        return None, None, None, None, None, sims, steps

    def _result(
        self, kind, states, chosen, order, airborne, failed_at, failure, sims, physics, exhausted=False
    ) -> Trajectory:
        k = 0
        while k < self.segments and chosen[k] >= 0 and states[k + 1] is not None:
            k += 1
        kept = [states[i] for i in range(k + 1)]
        return Trajectory(
            x=[float(s[0]) for s in kept],
            v=[float(s[3]) for s in kept],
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
            else float(np.clip(gain * (speed - state[3]), -1.0, 1.0)) * params.max_torque
        )
        both[:] = tq
        sim.advance(both, CONTROL_STEPS)
        state = sim.get_state()
        in_flight = sim.diag[0, D_CONTACT] == 0.0 and sim.diag[1, D_CONTACT] == 0.0
        if sim.contact_data["body_contact"]:
            return "body_contact", float(state[0])
        if abs(state[2]) > max_pitch:
            return "pitch", float(state[0])
        if state[3] < -REARWARD_SPEED:
            return "rearward", float(state[0])
        if state[0] >= terrain.goal_x:
            return None, float(state[0])
    return "stall", float(state[0])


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
