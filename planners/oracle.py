"""An oracle for both envs: receding-horizon cross-entropy search with the exact model.

It plans on copies of the env itself (its snapshots on the traverse, deep copies on the SRR:
the same dynamics, the same failures, the same reward), so what it finds is an upper bound on
what any policy could reach with privileged knowledge of the terrain and the car: the
best-known times of the traverse suites, and a check that CG is the SRR's per-step optimum.

* **Traverse** (:class:`TraverseOracle`): the action is one torque for both wheels, held over
  blocks of ``block_steps`` control steps (0.25 s at 20 Hz). Each decision samples ``samples``
  sequences of ``horizon_blocks`` blocks (2 s) around the current mean, scores each by a rollout
  on the scratch env from the real env's snapshot, refits the mean and spread to the
  ``elites`` best, ``iterations`` times, then executes the best sequence's first block on the
  real env and shifts the plan by one block. A rollout that reaches the goal scores by how early;
  one that fails, by how far it got minus a large penalty; otherwise by its progress. Full
  throttle and the previous plan are among the candidates of every decision, so where full
  throttle is safe over the horizon it is never beaten by a slower sequence.
* **SRR** (:class:`SRROracle`): a cross-entropy search, per step, of the joint targets that
  maximize the reward over the next ``horizon`` steps (holding the action), on deep copies.

Deterministic for a seed; the real env is only ever stepped forward, so the recorded actions
replay bit for bit from the same reset.

This module never imports gymnasium.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import time
from typing import Any

import numpy as np

SUCCESS_SCORE = 1e4
"""A rollout that reaches the goal scores this less its steps: any success beats any progress."""
FAILURE_SCORE = -1e4
"""A rollout that fails scores this plus its progress: any survival beats any failure."""


@dataclasses.dataclass
class OracleResult:
    """What a search found from one reset: the actions (one per control step, replayable from
    the same ``reset``), the episode's end and the search's cost."""

    actions: list[list[float]]
    success: bool
    failure: str | None
    time_s: float | None
    episode_return: float
    steps: int
    wall_time_s: float
    rollouts: int

    def as_json(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def cross_entropy(
    score: Any,
    mean: np.ndarray,
    spread: np.ndarray,
    candidates: list[np.ndarray],
    rng: np.random.Generator,
    budget: tuple[int, int, int],
    least_spread: float,
    dtype: Any = np.float64,
) -> np.ndarray:
    """The best point in [-1, 1] that ``budget`` = (samples, iterations, elites) rounds of the
    cross-entropy method find for ``score`` (higher is better): each round draws around the mean,
    scores every draw (and, in the first, the ``candidates``), and refits the mean and spread
    (at least ``least_spread``) to the elites."""
    samples, iterations, elites = budget
    best, best_score = candidates[0], -np.inf
    for iteration in range(iterations):
        drawn = np.clip(mean + spread * rng.standard_normal((samples, *mean.shape)), -1.0, 1.0)
        pool = (np.vstack([*candidates, drawn]) if iteration == 0 else drawn).astype(dtype)
        scores = np.array([score(x) for x in pool])
        order = np.argsort(-scores, kind="stable")
        if scores[order[0]] > best_score:
            best, best_score = pool[order[0]].copy(), float(scores[order[0]])
        elite = pool[order[:elites]]
        mean, spread = elite.mean(axis=0), np.maximum(elite.std(axis=0), least_spread)
    return best


def _checked(name: str, value: Any, low: int) -> int:
    if not isinstance(value, int) or isinstance(value, bool) or value < low:
        raise ValueError(f"oracle {name} must be an integer >= {low}, got {value!r}")
    return value


class TraverseOracle:
    """Receding-horizon cross-entropy search on ``HighSpeedTraverse-v0`` (see the module docstring).

    :param block_steps: control steps a torque is held. :param horizon_blocks: blocks looked ahead.
    :param samples, iterations, elites: the cross-entropy search per decision.
    :param max_steps: the episode's step limit (the registry's 1200 by default).
    :param seed: the sampling's seed.
    :param retries, rewind_blocks: after a failure, search again from this many decisions back
        with a horizon half as long again, up to ``retries`` times.
    """

    def __init__(
        self,
        block_steps: int = 5,
        horizon_blocks: int = 8,
        samples: int = 40,
        iterations: int = 4,
        elites: int = 6,
        max_steps: int = 1200,
        seed: int = 0,
        retries: int = 3,
        rewind_blocks: int = 12,
    ) -> None:
        self.block_steps = _checked("block_steps", block_steps, 1)
        self.horizon_blocks = _checked("horizon_blocks", horizon_blocks, 1)
        self.samples = _checked("samples", samples, 2)
        self.iterations = _checked("iterations", iterations, 1)
        self.elites = _checked("elites", elites, 1)
        if self.elites > self.samples:
            raise ValueError(f"oracle elites ({elites}) must not exceed samples ({samples})")
        self.max_steps = _checked("max_steps", max_steps, 1)
        self.seed = _checked("seed", seed, 0)
        self.retries = _checked("retries", retries, 0)
        self.rewind_blocks = _checked("rewind_blocks", rewind_blocks, 1)
        self.rollouts = 0

    def _score(self, scratch: Any, snapshot: Any, sequence: np.ndarray, *, start_x: float, steps_left: int) -> float:
        """Roll ``sequence`` (one torque per block) out on ``scratch`` from ``snapshot``."""
        scratch.set_snapshot(snapshot)
        self.rollouts += 1
        taken = 0
        action = np.empty(1, dtype=np.float32)
        for torque in sequence:
            action[0] = torque
            for _ in range(self.block_steps):
                if taken >= steps_left:
                    return scratch.sim.get_state()[0] - start_x
                _obs, _r, terminated, _t, info = scratch.step(action)
                taken += 1
                if terminated:
                    if info["success"]:
                        return SUCCESS_SCORE - taken
                    return FAILURE_SCORE + (info["x"] - start_x)
        return info["x"] - start_x

    def solve(self, env: Any) -> OracleResult:
        """Search from ``env``'s current state (just after ``reset``), stepping a copy of it;
        ``env`` itself is not changed.

        Where the search ends in a failure, it rewinds ``rewind_blocks`` decisions, lengthens the
        horizon by half and searches on from there, up to ``retries`` times (a hazard that needs
        braking long before it is out of reach of a short horizon). A rewind replays the kept
        actions on a fresh copy of ``env``, so the result still replays bit for bit."""
        start = time.perf_counter()
        self.rollouts = 0
        scratch = copy.deepcopy(env.unwrapped)
        rng = np.random.default_rng(self.seed)
        horizon = self.horizon_blocks
        actions: list[list[float]] = []
        decisions: list[int] = []  # the action index at which each decision began
        previous = np.ones(horizon)
        for attempt in range(self.retries + 1):
            real = copy.deepcopy(env.unwrapped)
            total = 0.0
            for a in actions:  # the kept prefix: the same motion as before the rewind
                _obs, reward, _terminated, _t, info = real.step(np.asarray(a, dtype=np.float32))
                total += float(reward)
            outcome = self._search(real, scratch, rng, horizon, previous, actions, decisions, total)
            success, failure, total, info = outcome
            if success or failure is None or attempt == self.retries:
                break
            back = max(len(decisions) - self.rewind_blocks, 0)
            del actions[decisions[back] if back < len(decisions) else len(actions) :]
            del decisions[back:]
            horizon = int(round(horizon * 1.5))
            previous = np.full(horizon, -1.0)  # from the rewind point, try braking first
        return OracleResult(
            actions=actions,
            success=success,
            failure=None if success else failure,
            time_s=float(info["t"]) if success else None,
            episode_return=total,
            steps=len(actions),
            wall_time_s=time.perf_counter() - start,
            rollouts=self.rollouts,
        )

    def _search(self, real, scratch, rng, horizon, previous, actions, decisions, total):
        """Decide and execute blocks on ``real`` until the episode ends or the step limit;
        appends to ``actions`` and ``decisions``. Returns ``(success, failure, return, info)``."""
        mean = previous.copy()
        info: dict[str, Any] = {"t": real.steps * real.control_dt, "success": False, "failure": None}
        while len(actions) < self.max_steps:
            snapshot = real.get_snapshot()
            x0 = float(real.sim.get_state()[0])
            steps_left = self.max_steps - len(actions)
            best = cross_entropy(
                functools.partial(self._score, scratch, snapshot, start_x=x0, steps_left=steps_left),
                mean,
                np.full(horizon, 0.6),
                [np.ones(horizon), previous, np.full(horizon, -1.0)],
                rng,
                (self.samples, self.iterations, self.elites),
                least_spread=0.05,
            )
            decisions.append(len(actions))
            torque = np.float32(best[0])
            for _ in range(self.block_steps):
                _obs, reward, terminated, _t, info = real.step(np.array([torque], dtype=np.float32))
                actions.append([float(torque)])
                total += float(reward)
                if terminated:
                    return bool(info["success"]), info["failure"], total, info
                if len(actions) >= self.max_steps:
                    break
            previous = np.concatenate([best[1:], best[-1:]])
            mean = previous.copy()
        return False, None, total, info


class SRROracle:
    """Per-step cross-entropy search on ``SRRReconfig-v0``: the joint targets that maximize the
    reward of the next ``horizon`` steps (the action held), on deep copies of the env."""

    def __init__(self, samples: int = 32, iterations: int = 4, elites: int = 6, horizon: int = 1, seed: int = 0):
        self.samples = _checked("samples", samples, 2)
        self.iterations = _checked("iterations", iterations, 1)
        self.elites = _checked("elites", elites, 1)
        if self.elites > self.samples:
            raise ValueError(f"oracle elites ({elites}) must not exceed samples ({samples})")
        self.horizon = _checked("horizon", horizon, 1)
        self.seed = _checked("seed", seed, 0)
        self.rollouts = 0

    def _rollout(self, real: Any, actions: Any) -> float:
        """The reward of ``actions`` taken in turn from ``real``'s state, on a copy of it."""
        trial = copy.deepcopy(real)
        self.rollouts += 1
        total = 0.0
        for action in actions:
            _obs, reward, terminated, _t, _info = trial.step(action)
            total += float(reward)
            if terminated:
                break
        return total

    def _score(self, real: Any, action: np.ndarray) -> float:
        return self._rollout(real, [action] * self.horizon)

    def _result(self, actions: list[list[float]], failure: str | None, total: float, start: float) -> OracleResult:
        return OracleResult(
            actions=actions,
            success=failure is None,
            failure=failure,
            time_s=None,
            episode_return=total,
            steps=len(actions),
            wall_time_s=time.perf_counter() - start,
            rollouts=self.rollouts,
        )

    def solve(self, env: Any, max_steps: int = 100, guide: Any = None) -> OracleResult:
        """Search from ``env``'s current state (just after ``reset``), on a copy of it.

        :param guide: a policy (``predict``) whose action is one more candidate at every step:
            with CG as the guide, the search can only confirm or beat CG's per-step choice."""
        start = time.perf_counter()
        self.rollouts = 0
        real = copy.deepcopy(env.unwrapped)
        rng = np.random.default_rng(self.seed)
        shape = real.action_space.shape
        mean = np.zeros(shape)
        obs = real.observation()
        actions: list[list[float]] = []
        total, failure, terminated = 0.0, None, False
        for _ in range(max_steps):
            fixed = [mean[None]]
            if guide is not None:
                fixed.append(np.asarray(guide.predict(obs, deterministic=True)[0], dtype=np.float64).reshape(1, *shape))
            best = cross_entropy(
                lambda a: self._score(real, a),
                mean,
                np.full(shape, 0.5),
                fixed,
                rng,
                (self.samples, self.iterations, self.elites),
                least_spread=0.02,
                dtype=np.float32,
            )
            obs, reward, terminated, _t, info = real.step(best)
            actions.append([float(v) for v in best])
            total += float(reward)
            mean = best.astype(np.float64)
            if terminated:
                failure = info["failure"]
                break
        return self._result(actions, failure, total, start)


class SRRSequenceOracle(SRROracle):
    """Receding-horizon cross-entropy search over joint-target *sequences* on ``SRRReconfig-v0``:
    at each step, the ``horizon`` targets (one a step) that maximize the reward of the next
    ``horizon`` steps on deep copies of the env; the first is taken, the rest seed the next
    step's search. Unlike :class:`SRROracle`, which holds one target over its horizon, it can
    move the joints ahead of terrain it has not reached.

    :param guide: (of :meth:`solve`) a policy whose own ``horizon``-step rollout (from a copy) is
        one more candidate at every step: with CG as the guide, each step's plan scores at least
        CG's over the horizon.
    """

    def __init__(self, samples: int = 48, iterations: int = 4, elites: int = 8, horizon: int = 8, seed: int = 0):
        super().__init__(samples, iterations, elites, horizon, seed)

    def _guide_plan(self, real: Any, obs: np.ndarray, guide: Any, previous: np.ndarray) -> np.ndarray:
        """The guide's own actions over the horizon from ``real``'s state (where it fails early,
        the rest of ``previous``)."""
        trial = copy.deepcopy(real)
        plan = previous.copy()
        for k in range(self.horizon):
            plan[k] = np.asarray(guide.predict(obs, deterministic=True)[0], dtype=np.float32)
            obs, _r, terminated, _t, _info = trial.step(plan[k])
            if terminated:
                break
        return plan

    def solve(self, env: Any, max_steps: int = 100, guide: Any = None) -> OracleResult:
        """Search from ``env``'s current state (just after ``reset``), on a copy of it."""
        start = time.perf_counter()
        self.rollouts = 0
        real = copy.deepcopy(env.unwrapped)
        rng = np.random.default_rng(self.seed)
        shape = (self.horizon, *real.action_space.shape)
        plan = np.zeros(shape, dtype=np.float32)
        obs = real.observation()
        actions: list[list[float]] = []
        total, failure, terminated = 0.0, None, False
        for _ in range(max_steps):
            fixed = [plan[None]]
            if guide is not None:
                fixed.append(self._guide_plan(real, obs, guide, plan)[None])
            plan = cross_entropy(
                lambda p: self._rollout(real, p),
                plan.astype(np.float64),
                np.full(shape, 0.3),
                fixed,
                rng,
                (self.samples, self.iterations, self.elites),
                least_spread=0.02,
                dtype=np.float32,
            )
            obs, reward, terminated, _t, info = real.step(plan[0])
            actions.append([float(v) for v in plan[0]])
            total += float(reward)
            if terminated:
                failure = info["failure"]
                break
            plan = np.concatenate([plan[1:], plan[-1:]])
        return self._result(actions, failure, total, start)


class ReplayActions:
    """A recorded action sequence behind stable-baselines3's ``predict``: one action per call,
    in order (a best-known solution, an oracle's plan)."""

    def __init__(self, actions: list[list[float]]) -> None:
        self.actions = [np.asarray(a, dtype=np.float32) for a in actions]
        self.k = 0

    def predict(self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True):
        if self.k >= len(self.actions):
            raise RuntimeError(f"the recorded {len(self.actions)} actions are used up")
        action = self.actions[self.k]
        self.k += 1
        return action, None


def plan_oracle(env: Any, seed: int = 0) -> ReplayActions:
    """The oracle's actions for the episode ``env`` was just reset into, as a policy that
    replays them (the traverse's search where the env takes snapshots, else the SRR's)."""
    limit = env.spec.max_episode_steps if getattr(env, "spec", None) is not None else None
    if hasattr(env.unwrapped, "get_snapshot"):
        oracle: Any = TraverseOracle(seed=seed, max_steps=limit or 1200)
        return ReplayActions(oracle.solve(env).actions)
    from rough_terrain_gym.planners.policies import CGReconfigPolicy

    guide = CGReconfigPolicy.from_env(env)  # so the search confirms or beats the per-step optimum
    return ReplayActions(SRROracle(seed=seed).solve(env, max_steps=limit or 100, guide=guide).actions)
