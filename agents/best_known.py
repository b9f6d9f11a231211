"""Best-known solutions of the traverse suites: the fastest safe traversal found so far of
every profile, with the actions that replay it, as benchmark suites with best-known solutions
keep them.

The suite files are frozen (their hash is their identity); the best-known times live beside
them in ``configs/suites/NAME.best.json`` and only ever improve. Each record holds the time to
the goal, the return, the policy that found it, the DFS plan's time, and one action per control
step, which replays bit for bit from the episode's reset: nothing is recorded that does not.
``rtg suite improve NAME`` tries again (by default the oracle, ``planners.oracle``, and the
suite's other references) and records only what is faster.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from importlib.resources import files
from pathlib import Path
from typing import Any

import numpy as np

from rough_terrain_gym.agents.suites import SUITE_FOLDER, SUITE_PACKAGE, SUITES, Suite, load_suite

IMPROVERS = ("oracle", "dfs", "dfs_refined", "full_throttle", "speed_hold")
"""What ``rtg suite improve`` tries by default, on every profile."""
_EPISODE_KEYS = {"time_s", "return", "found_by", "dfs_time_s", "actions"}


def best_known_path(name: str) -> Path:
    """The packaged best-known file of suite ``name`` (it may not exist yet)."""
    return Path(str(files(SUITE_PACKAGE).joinpath(SUITE_FOLDER, f"{name}.best.json")))


def load_best_known(name: str, path: str | os.PathLike[str] | None = None) -> dict[str, Any]:
    """``{"suite", "suite_sha256", "episodes": {id: record}}``; an empty record set where the
    suite has none yet. ValueError for a file of another suite or version, or a malformed one."""
    suite = load_suite(name)
    path = Path(path) if path is not None else best_known_path(name)
    if not path.exists():
        return {"suite": name, "suite_sha256": suite.sha256, "episodes": {}}
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise ValueError(f"best-known file {path} is not JSON: {err}") from None
    if not isinstance(data, dict) or data.get("suite") != name or data.get("suite_sha256") != SUITES[name]:
        raise ValueError(f"best-known file {path} is not for suite {name} (sha256 {SUITES[name][:12]}…)")
    ids = {ep.id for ep in suite.episodes}
    episodes = data.get("episodes")
    if not isinstance(episodes, dict) or set(episodes) - ids:
        raise ValueError(f"best-known file {path}: episodes must be a mapping of the suite's episode ids")
    for episode_id, record in episodes.items():
        if not isinstance(record, dict) or set(record) != _EPISODE_KEYS:
            raise ValueError(f"best-known file {path}: episode {episode_id!r} must hold {sorted(_EPISODE_KEYS)}")
    return data


def encode_actions(actions: Sequence[Sequence[float]]) -> list[list[Any]]:
    """Actions as runs ``[[action, count], ...]``: a plan holds each torque for many steps."""
    runs: list[list[Any]] = []
    for action in actions:
        action = [float(v) for v in action]
        if runs and runs[-1][0] == action:
            runs[-1][1] += 1
        else:
            runs.append([action, 1])
    return runs


def decode_actions(runs: Sequence[Sequence[Any]]) -> list[list[float]]:
    """The inverse of :func:`encode_actions`."""
    return [list(action) for action, count in runs for _ in range(int(count))]


def best_times(name: str) -> dict[str, float]:
    """Episode id → best-known time to the goal, s, for the suite's solved episodes."""
    return {k: float(r["time_s"]) for k, r in load_best_known(name)["episodes"].items()}


class _Recording:
    """A policy whose actions are written down as it acts."""

    def __init__(self, policy: Any) -> None:
        self.policy = policy
        self.actions: list[list[float]] = []

    def on_reset(self, env: Any, seed: int | None) -> None:
        self.actions = []
        if hasattr(self.policy, "on_reset"):
            self.policy.on_reset(env, seed)

    def predict(self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True):
        action, state = self.policy.predict(observation, state, episode_start, deterministic)
        self.actions.append([float(v) for v in np.asarray(action, dtype=np.float32).ravel()])
        return action, state


def replay_best(name: str, episode_id: str) -> dict[str, Any]:
    """Replay the best-known record of one episode (see :func:`replay`)."""
    record = load_best_known(name)["episodes"][episode_id]
    return replay(load_suite(name), episode_id, decode_actions(record["actions"]))


def replay(suite: Suite, episode_id: str, actions: Sequence[Sequence[float]]) -> dict[str, Any]:
    """Replay ``actions`` from the episode's reset on a fresh env: ``{"success", "time_s",
    "return", "failure", "steps"}`` (success only where the goal was reached within them)."""
    (episode,) = [ep for ep in suite.episodes if ep.id == episode_id]
    env = suite.make_env()
    try:
        env.reset(seed=episode.seed, options=episode.reset_options())
        total, info, ended, steps = 0.0, {}, False, 0
        for action in actions:
            _obs, reward, terminated, truncated, info = env.step(np.asarray(action, dtype=np.float32))
            total += float(reward)
            steps += 1
            if terminated or truncated:
                ended = True
                break
        success = bool(ended and info.get("success"))
        return {
            "success": success,
            "time_s": float(info["t"]) if success else None,
            "return": total,
            "failure": info.get("failure"),
            "steps": steps,
        }
    finally:
        env.close()


def solve_episode(name: str, episode_id: str, policy: str, seed: int = 0) -> dict[str, Any]:
    """Run ``policy`` (``oracle`` or an evaluation policy name) on one episode and return what
    it did, with its actions, checked by a replay."""
    from rough_terrain_gym.agents.evaluation import make_policy
    from rough_terrain_gym.planners.oracle import plan_oracle

    suite = load_suite(name)
    (episode,) = [ep for ep in suite.episodes if ep.id == episode_id]
    env = suite.make_env()
    start = time.perf_counter()
    try:
        obs, _info = env.reset(seed=episode.seed, options=episode.reset_options())
        if policy == "oracle":
            actions = plan_oracle(env, seed=seed).actions
            actions = [[float(v) for v in a] for a in actions]
        else:
            recorder = _Recording(make_policy(policy, env))
            recorder.on_reset(env, episode.seed)
            while True:
                action, _ = recorder.predict(obs, deterministic=True)
                obs, _r, terminated, truncated, _info = env.step(action)
                if terminated or truncated:
                    break
            actions = recorder.actions
    finally:
        env.close()
    wall = time.perf_counter() - start
    result = replay(suite, episode_id, actions)
    return {
        "episode": episode_id,
        "policy": policy if policy != "oracle" else f"oracle(seed={seed})",
        **result,
        "actions": actions,
        "wall_time_s": wall,
    }


def improve(
    name: str,
    policies: Sequence[str] = IMPROVERS,
    seed: int = 0,
    workers: int = 1,
    episodes: Sequence[str] | None = None,
    path: str | os.PathLike[str] | None = None,
    progress: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Try ``policies`` on every DFS-feasible-or-not episode of suite ``name`` (or the listed
    ``episodes``), in ``workers`` processes, and write into the best-known file every success
    faster than the time it holds. Returns ``{"improved": [ids], "tried": n, "file": path}``."""
    suite = load_suite(name)
    if suite.env != "HighSpeedTraverse-v0":
        raise ValueError(f"best-known times are kept for traverse suites; {name} is of {suite.env}")
    if not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers must be a positive integer, got {workers!r}")
    known = {ep.id for ep in suite.episodes}
    chosen = list(episodes) if episodes else [ep.id for ep in suite.episodes]
    unknown = sorted(set(chosen) - known)
    if unknown:
        raise ValueError(f"suite {name} has no episodes {unknown}")
    path = Path(path) if path is not None else best_known_path(name)
    data = load_best_known(name, path)
    dfs_times = {ep.id: (ep.dfs.time_s if ep.dfs and ep.dfs.feasible else None) for ep in suite.episodes}
    tasks = [(name, episode_id, policy, seed) for episode_id in chosen for policy in policies]
    improved = []
    with ProcessPoolExecutor(max_workers=workers) as pool:
        for result in pool.map(_solve, tasks):
            episode_id = result["episode"]
            current = data["episodes"].get(episode_id)
            better = result["success"] and (current is None or result["time_s"] < current["time_s"])
            if progress is not None:
                shown = f"{result['time_s']:.2f} s" if result["success"] else f"failed ({result['failure']})"
                shown += f", found in {result['wall_time_s']:.1f} s"
                progress(f"{episode_id} {result['policy']}: {shown}" + (" (best so far)" if better else ""))
            if better:
                data["episodes"][episode_id] = {
                    "time_s": result["time_s"],
                    "return": result["return"],
                    "found_by": result["policy"],
                    "dfs_time_s": dfs_times[episode_id],
                    "actions": encode_actions(result["actions"]),
                }
                improved.append(episode_id)
                _write(path, data)  # after each improvement: an interrupted run keeps what it found
    return {"improved": sorted(set(improved)), "tried": len(tasks), "file": str(path)}


def _solve(task: tuple[str, str, str, int]) -> dict[str, Any]:
    return solve_episode(*task)


def _write(path: Path, data: dict[str, Any]) -> None:
    from rough_terrain_gym.agents.artifacts import atomic_write_bytes

    ordered = {**data, "episodes": dict(sorted(data["episodes"].items()))}
    atomic_write_bytes(path, (json.dumps(ordered, indent=1, sort_keys=True) + "\n").encode())
