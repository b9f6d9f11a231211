"""The thesis's depth-first search for maximum- and minimum-velocity trajectories (§3.3.3).

The path is split into ``segments`` pieces by x and the torque range into ``torques`` levels.
From the initial state the vehicle model is driven across one segment at a time with the first
level that carries it across without failure — highest first for the maximum-velocity
trajectory, lowest first for the minimum — and the state at each boundary is stored. Both wheels
get the same torque; in flight only the torque that cancels the bearing friction is applied
(§3.3.2; but see ``flight_torque`` below).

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

Both rules of the thesis leave time on the table, and two options, off by default, refine them
(the defaults plan bit for bit as before):

* ``flight_torque="level"``: in flight the segment's chosen level (full torque on the maximum
  trajectory, spinning the wheels up for the landing) instead of the bearing-cancelling torque;
  never less than that torque, since a brake in flight does nothing but pitch the nose down.
* ``rescue="graded"``: before full effort from the latest segment that works, full effort over
  only the first part of the stretch, the ordinary search resuming after it (a short, early
  brake and then drive into the hazard, where braking into it dives the nose), keeping the
  candidate that reaches the far end of the failing segment soonest.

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
from typing import Any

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
FLIGHT_TORQUES = ("thesis", "level")
"""What :class:`DepthFirstPlanner` applies with both wheels off the ground: ``"thesis"`` the
torque that cancels the bearing friction (§3.3.2); ``"level"`` the segment's chosen level, or
that torque where it is the larger."""
RESCUES = ("full", "graded")
"""How :class:`DepthFirstPlanner` backs up from a segment that no level crosses (its docstring)."""
GRADED_PARTS = (0.25, 0.5, 1.0)
"""``rescue="graded"``: the parts of a back-up stretch k..f, from its start, given full effort
before the ordinary search resumes (1.0: all of it, as ``rescue="full"`` does)."""
RELEASE_GAPS = (1, 2, 4, 8, 16, 32, 64, 128)
"""``rescue="graded"``, where no part works: segments between the end of the full effort and
the failing segment, each with the shortest effort that works there."""
_CROSSED, _FAILED, _SLOWER = "crossed", "failed", "slower"
"""The outcomes of one graded rescue attempt."""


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
    :ivar time_s: planned time from the start to the last boundary reached, s (a whole number of
        control intervals; where ``ok``, the replay's time to the goal).
    :ivar flight_torque: the planner's flight rule, which a replay must apply too.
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
    time_s: float | None = None
    flight_torque: str = "thesis"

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
            "time_s": self.time_s,
        }


class DepthFirstPlanner:
    """Build with the vehicle and terrain, then call :meth:`plan` with ``"max"`` or ``"min"``.

    :param segments: n, the number of terrain segments between ``start_x`` and the goal.
    :param torques: m, torque levels spread evenly over [-max_torque, max_torque].
    :param start_speed: initial forward speed, m/s. :param dt: physics step, s.
    :param no_slip, no_flight: the interaction constraints of Figs 44–45 as extra failures.
    :param control_steps: physics steps per torque decision; a plan replays exactly through the
        env whose control interval is ``control_steps * dt``.
    :param flight_torque: with both wheels off the ground, ``"thesis"`` (default) applies the
        torque that cancels the bearing friction (§3.3.2); ``"level"`` the segment's chosen
        level, or the bearing-cancelling torque where that is the larger (a brake in flight only
        pitches the body nose-down). A plan made with ``"level"`` must be replayed with it.
    :param rescue: where no level crosses a segment f from its stored state, ``"full"``
        (default) backs up to the latest segment k from which full effort on k..f crosses f.
        ``"graded"`` first tries full effort on only the first quarter or half of k..f (or all
        of it), the ordinary search (no backing up) resuming after it to f, for k = f-1, f-2,
        f-4, ...; in the first k where any crosses, it keeps the part that reaches the end of f
        soonest (for the minimum trajectory, latest) and bisects k towards f for it, keeping
        the soonest again. Where none crosses from anywhere, it tries ending the full effort 1,
        2, 4, ... 128 segments before f, each with the shortest effort that lets the resumed
        search cross f; and failing that, ``"full"``'s back-up. Each choice is local: a graded
        plan is usually faster, but not provably never slower.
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
        flight_torque: str = "thesis",
        rescue: str = "full",
    ) -> None:
        if not isinstance(flight_torque, str) or flight_torque not in FLIGHT_TORQUES:
            raise ValueError(f"flight_torque must be one of {FLIGHT_TORQUES}, got {flight_torque!r}")
        if not isinstance(rescue, str) or rescue not in RESCUES:
            raise ValueError(f"rescue must be one of {RESCUES}, got {rescue!r}")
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
        self.flight_torque = flight_torque
        self.rescue = rescue
        self._max_pitch = math.radians(params.max_pitch_deg)

    def bearing_cancelling_torque(self, state: np.ndarray) -> float:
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
            if not in_flight:
                tq = torque
            elif self.flight_torque == "thesis":
                tq = self.bearing_cancelling_torque(current)
            else:
                tq = max(torque, self.bearing_cancelling_torque(current))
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

    @classmethod
    def from_env(cls, env: Any, segments: int = 600, torques: int = 80, **options: Any) -> DepthFirstPlanner:
        """A planner of the episode ``env`` (a ``HighSpeedTraverse-v0``, wrapped or not) has just
        been reset into: its car, profile, physics step and start state, and its control
        interval, so that a plan replays exactly through it."""
        base = env.unwrapped
        return cls(
            base.params,
            base.profile,
            segments,
            torques,
            dt=base.dt,
            initial_state=base.sim.get_state(),
            control_steps=base.substeps,
            **options,
        )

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
        clock = np.zeros(n + 1, dtype=np.int64)  # physics steps from the start to each boundary
        chosen = np.full(n, -1)
        next_level = np.zeros(n, dtype=np.int64)
        airborne = np.zeros(n, dtype=bool)
        last_failure = np.empty(n, dtype=object)
        sims = 0
        physics = 0

        def accept(seg, level, end, flying, flew, steps):
            states[seg + 1] = end
            flight[seg + 1] = flying
            clock[seg + 1] = clock[seg] + steps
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
                clock[i + 1] = clock[i]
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
                        cache[j] = (failure, end, flew, flying, steps)
                        if failure is not None:
                            last_failure[i] = failure
                    return cache[j][0] is None

                guess = int(chosen[i - 1]) if i > 0 and chosen[i - 1] >= 0 else 0
                first = _first_crossing(probe, guess, order.size)
                if first in cache and cache[first][0] is None:
                    _f, end, flew, flying, steps = cache[first]
                    accept(i, first, end, flying, flew, steps)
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
                            clock, states, chosen, order, airborne, deepest, reason, sims, physics, exhausted=True
                        )
                    failure, end, flew, steps, flying = self.cross(
                        states[i], order[j], self.boundaries[i + 1], flight[i]
                    )
                    sims += 1
                    physics += steps
                    if failure is None:
                        accept(i, j, end, flying, flew, steps)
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
                # Segment i cannot be crossed from its stored state: replace the stretch before it.
                if self.rescue == "graded":
                    k, run, used, steps = self._graded_rescue(kind, i, order, states, flight, clock, chosen)
                else:
                    k, run, used, steps = self._full_rescue(i, order, states, flight)
                sims += used
                physics += steps
                if k is None:
                    i = -1
                    break
                for seg, (level, end, flying, flew, seg_steps) in enumerate(run, start=k):
                    chosen[seg] = level
                    states[seg + 1] = end
                    flight[seg + 1] = flying
                    clock[seg + 1] = clock[seg] + seg_steps
                    airborne[seg] = flew
                    next_level[seg] = order.size  # committed: a deeper rescue may still replace it
                i = k + len(run)
                if i > deepest:
                    deepest = i
                if sims >= self.max_segment_sims:
                    reason = last_failure[deepest] if deepest < n and last_failure[deepest] else "saturated"
                    return self._result(
                        clock, states, chosen, order, airborne, deepest, reason, sims, physics, exhausted=True
                    )
        if i < 0:
            at = deepest
            reason = last_failure[at] if at < n and last_failure[at] is not None else "saturated"
            logger.info(
                "%s trajectory: no level crosses segment %d at x = %.2f m (%s)", kind, at, self.boundaries[at], reason
            )
            return self._result(clock, states, chosen, order, airborne, at, reason, sims, physics)
        return self._result(clock, states, chosen, order, airborne, None, None, sims, physics)

    def _full_rescue(self, f, order, states, flight):
        """The rescue of ``rescue="full"``: back up to the latest segment k < f from which full
        effort (the order's last level: full throttle for the minimum, full brake for the
        maximum) carries the vehicle across f, and apply it on k..f: the run-up or the
        slowing-down starts as late as it can. (The thesis's one-level-at-a-time back-up finds
        the same stretch, but after trying every combination of levels along it.) Where full
        effort breaks a constraint of its own (a locked wheel slipping under no_slip),
        progressively milder levels from the same end. Returns ``(k, run, sims, steps)``, run
        ``[(level index, state, in flight, airborne, steps)]`` for k..f, k None if none works."""
        sims = 0
        steps = 0
        for effort_index in range(order.size - 1, (order.size - 1) // 2 - 1, -max(1, order.size // 16)):
            k, run, used, used_steps = self._latest_rescue(f, states, flight, order[effort_index])
            sims += used
            steps += used_steps
            if k is not None:
                return k, [(effort_index, *entry) for entry in run], sims, steps
        return None, None, sims, steps

    def _graded_rescue(self, kind, f, order, states, flight, clock, chosen):
        """The rescue of ``rescue="graded"`` (see the class docstring); returns as
        :meth:`_full_rescue` does."""
        sims = 0
        steps = 0

        def attempt(k, j, bound=None):
            nonlocal sims, steps
            outcome, used, used_steps = self._effort_then_resume(
                kind, f, k, j, order, states, flight, clock, chosen, bound
            )
            sims += used
            steps += used_steps
            return outcome

        def part_end(k, part):
            return k + max(1, math.ceil(part * (f - k + 1))) - 1

        # Full effort on a part of k..f from its start, for k ever further back.
        distance, late = 1, f
        while True:
            k = max(f - distance, 0)
            outcomes = [(attempt(k, part_end(k, part)), part) for part in GRADED_PARTS]
            crossing = [(outcome, part) for outcome, part in outcomes if outcome[0] == _CROSSED]
            if crossing or k == 0:
                break
            late = k
            distance *= 2
        if crossing:
            (_status, best_score, best_run), part = min(crossing, key=lambda c: c[0][1])
            best_k, early = k, k
            while late - early > 1:  # the latest k from which this part crosses too
                mid = (late + early) // 2
                status, score, run = attempt(mid, part_end(mid, part))
                if status != _CROSSED:
                    late = mid
                else:
                    early = mid
                    if score < best_score:
                        best_score, best_run, best_k = score, run, mid
            return best_k, best_run, sims, steps
        # From nowhere: end the full effort `gap` segments before f, as short as it can be.
        best = None
        for gap in RELEASE_GAPS:
            j = f - gap
            if j < 0:
                break
            tried: dict[int, tuple] = {}
            # Slower than the best so far is as good as failed (the maximum trajectory only).
            bound = best[0][0] if best is not None and kind == "max" else None

            def test(d, j=j, tried=tried, bound=bound):
                if d not in tried:
                    tried[d] = attempt(j - d + 1, j, bound)
                return tried[d][0]

            d, failing = 1, 0
            while (status := test(d)) == _FAILED and d < j + 1:
                failing = d
                d = min(2 * d, j + 1)
            if status == _FAILED:
                continue
            while d - failing > 1:  # the shortest effort that crosses (or is already slower)
                mid = (failing + d) // 2
                if test(mid) == _FAILED:
                    failing = mid
                else:
                    d = mid
            for length in sorted(tried):
                status, score, run = tried[length]
                if status == _CROSSED and (best is None or score < best[0]):
                    best = (score, j - length + 1, run)
        if best is not None:
            return best[1], best[2], sims, steps
        k, run, used, used_steps = self._full_rescue(f, order, states, flight)
        return k, run, sims + used, steps + used_steps

    def _effort_then_resume(self, kind, f, k, j, order, states, flight, clock, chosen, bound=None):
        """Full effort (the order's last level) on segments k..j from the stored state at k, then
        the ordinary search, without backing up, on j+1..f. Returns ``((status, score, run),
        sims, steps)``: status :data:`_CROSSED` (run: ``[(level index, state, in flight,
        airborne, steps)]`` for k..f; score: lower is better, from the arrival at the end of f in
        physics steps, then the speed there), :data:`_FAILED`, or :data:`_SLOWER` where the
        clock passed ``bound`` (physics steps) first."""
        last = order.size - 1
        state, in_flight, t = states[k], flight[k], int(clock[k])
        run = []
        sims = 0
        steps = 0
        for seg in range(k, j + 1):
            if state[BODY_X] >= self.boundaries[seg + 1]:
                run.append((last, state, in_flight, False, 0))
                continue
            failure, state, flew, used, in_flight = self.cross(state, order[last], self.boundaries[seg + 1], in_flight)
            sims += 1
            steps += used
            t += used
            if failure is not None:
                return (_FAILED, None, None), sims, steps
            if bound is not None and t >= bound:
                return (_SLOWER, None, None), sims, steps
            run.append((last, state, in_flight, flew, used))
        guess = int(chosen[j + 1]) if j < f and chosen[j + 1] >= 0 else 0
        for seg in range(j + 1, f + 1):
            if state[BODY_X] >= self.boundaries[seg + 1]:
                run.append((guess, state, in_flight, False, 0))
                continue
            cache = {}

            def crosses(level, state=state, in_flight=in_flight, seg=seg, cache=cache):
                nonlocal sims, steps
                if level not in cache:
                    cache[level] = self.cross(state, order[level], self.boundaries[seg + 1], in_flight)
                    sims += 1
                    steps += cache[level][3]
                return cache[level][0] is None

            guess = _first_crossing(crosses, guess, order.size)
            if guess not in cache or cache[guess][0] is not None:
                return (_FAILED, None, None), sims, steps
            _failure, state, flew, used, in_flight = cache[guess]
            t += used
            if bound is not None and t >= bound:
                return (_SLOWER, None, None), sims, steps
            run.append((guess, state, in_flight, flew, used))
        speed = float(run[-1][1][BODY_VX])
        score = (t, -speed) if kind == "max" else (-t, speed)
        return (_CROSSED, score, run), sims, steps

    def _run_full(self, state, in_flight, torque, k, f):
        """Cross segments k..f at ``torque``; returns ``(ok, [(state, in flight, airborne, steps)]
        per segment crossed, sims, steps)``."""
        run = []
        sims = 0
        steps = 0
        for seg in range(k, f + 1):
            if state[BODY_X] >= self.boundaries[seg + 1]:
                run.append((state, in_flight, False, 0))
                continue
            failure, state, flew, used, in_flight = self.cross(state, torque, self.boundaries[seg + 1], in_flight)
            sims += 1
            steps += used
            if failure is not None:
                return False, run, sims, steps
            run.append((state, in_flight, flew, used))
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
        self, clock, states, chosen, order, airborne, failed_at, failure, sims, physics, exhausted=False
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
            time_s=float(clock[k] * self.sim.dt),
            flight_torque=self.flight_torque,
        )


def _first_crossing(crosses, guess: int, size: int) -> int:
    """The first level index in ``0..size-1`` for which ``crosses(index)`` holds, assuming that
    it holds from some index on: galloped out from ``guess`` (the actuation is smooth along the
    path, so the answer is usually a level or two from the previous segment's), then bisected.
    ``size`` where no probed level crosses."""
    if crosses(guess):
        hi, step = guess, 1
        lo = guess
        while lo > 0:
            lo = max(guess - step, 0)
            if not crosses(lo):
                lo += 1
                break
            hi = lo
            step *= 2
        lo = min(lo, hi)
    else:
        lo, step = guess + 1, 1
        hi = size - 1
        while lo <= hi:
            cand = min(guess + step, size - 1)
            if crosses(cand):
                hi = cand
                break
            lo = cand + 1
            if cand == size - 1:
                break
            step *= 2
        if lo > hi:
            return size
    while lo < hi:
        mid = (lo + hi) // 2
        if crosses(mid):
            hi = mid
        else:
            lo = mid + 1
    return lo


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
    flight_torque: str = "thesis",
    rescue: str = "full",
    no_slip: bool = False,
) -> dict:
    """Both trajectories of one terrain, timed; what ``rtg plan`` reports. ``flight_torque``,
    ``rescue`` and ``no_slip`` are :class:`DepthFirstPlanner`'s (the defaults keep the thesis's
    rules, slip allowed)."""
    start = time.perf_counter()
    results = {}
    sims = 0
    physics = 0
    for kind in ("max", "min"):
        planner = DepthFirstPlanner(
            params,
            terrain,
            segments,
            torques,
            start_speed=start_speed,
            flight_torque=flight_torque,
            rescue=rescue,
            no_slip=no_slip,
        )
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
            planner.bearing_cancelling_torque(state)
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
