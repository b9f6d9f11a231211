"""Named, versioned, frozen held-out evaluation suites: a benchmark protocol to cite.

A suite is a JSON file in ``configs/suites/`` (``srr-test-v0``, ``srr-reversals-test-v0``,
``traverse-test-v0``, and ``traverse-val-v0`` to choose among a run's checkpoints without
looking at the test suite): its env,
the env's fixed ``gymnasium.make`` kwargs, and a list of episodes, each replayed exactly by
``env.reset(seed=episode.seed, options={"terrain": episode.terrain})``. Every terrain is drawn
from its env's held-out TEST seeds or is a deterministic library profile. Each episode records
a replay fingerprint (the return and length of one cheap deterministic reference policy) and,
on the traverse, what the depth-first planner's maximum-velocity plan achieves when the ``dfs``
policy replays it through the env (``dfs.feasible``): what any policy could do there.

The file's SHA-256 is listed in :data:`SUITES` and checked on every load: a suite is never
edited, only superseded by a new name (``-v1``). ``python -m rough_terrain_gym.agents.suites
NAME`` regenerates a file byte for byte (:func:`generate_suite`); :func:`run_suite` is the one
place a suite episode is run.
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import hashlib
import json
import math
import os
import sys
from collections.abc import Callable, Iterator, Sequence
from importlib.resources import files
from pathlib import Path
from typing import Any

import gymnasium as gym

from rough_terrain_gym import envs

SUITES: dict[str, str] = {
    "srr-test-v0": "77020f2fdc67de4f98a5399393c305e216c38e8d7b8063d5d9580d678305f950",
    "srr-reversals-test-v0": "6c2e105695f0886a854e2f5f5ace9752fa7ee83ccc0327051cbf78b94a7420a0",
    "traverse-test-v0": "3226f06c86882940feb846f299341b527ff0fac20c7cabd5ae82c51721d0e8dd",
    "traverse-val-v0": "558b25bd0e6936d74c473d85e3e01bcf8f0490cd36b4b520d6ca1495f1044156",
}
"""Every shipped suite by name, with the SHA-256 of its file's bytes: the ones that count."""
SUITE_ENVS: dict[str, str] = {
    "srr-test-v0": "SRRReconfig-v0",
    "srr-reversals-test-v0": "SRRReconfig-v0",
    "traverse-test-v0": "HighSpeedTraverse-v0",
    "traverse-val-v0": "HighSpeedTraverse-v0",
}
"""Each suite's env, known without reading its file (``rtg evaluate --help`` lists them)."""

SUITE_PACKAGE = "rough_terrain_gym.configs"
SUITE_FOLDER = "suites"
FINGERPRINT_POLICIES = {"SRRReconfig-v0": "fixed", "HighSpeedTraverse-v0": "full_throttle"}
"""Per env the cheap deterministic reference whose return and length fingerprint each episode."""
RESET_SEEDS = range(0, 2**31)
"""Where an episode's reset seed (its start noise) is drawn from."""
TIME_LIMIT = "time_limit"
"""A traverse record's ``failure`` when the registry's time limit ended it short of the goal."""

_SUITE_KEYS = {"name", "env", "version", "description", "env_kwargs", "fingerprint_policy", "episodes"}
_EPISODE_KEYS = {"id", "terrain", "seed", "difficulty", "feature", "fingerprint"}
_DFS_KEYS = {"feasible", "time_s", "failure", "return", "plan_ok", "plan_failure", "plan_failed_x"}


@dataclasses.dataclass(frozen=True)
class DFSFeasibility:
    """The depth-first maximum-velocity plan of a traverse episode and its replay by the ``dfs``
    policy through the env. ``feasible``, ``time_s`` (s, to the goal), ``failure`` and
    ``episode_return`` are the env replay's; ``plan_*`` is the planner's own verdict."""

    feasible: bool
    time_s: float | None
    failure: str | None
    episode_return: float
    plan_ok: bool
    plan_failure: str | None
    plan_failed_x: float | None


@dataclasses.dataclass(frozen=True)
class SuiteEpisode:
    """One frozen episode: ``terrain`` is the reset option's spec, ``seed`` the reset seed;
    ``fingerprint_return`` and ``fingerprint_length`` are the suite's fingerprint policy's."""

    id: str
    terrain: Any
    seed: int
    difficulty: float | None
    feature: str
    fingerprint_return: float
    fingerprint_length: int
    dfs: DFSFeasibility | None = None

    def reset_options(self) -> dict[str, Any]:
        """The options of this episode's ``reset`` (a fresh copy: an env may not change the suite)."""
        return {"terrain": copy.deepcopy(self.terrain)}


@dataclasses.dataclass(frozen=True)
class Suite:
    """A loaded, verified suite; ``env`` is the registry's id, without the package prefix."""

    name: str
    env: str
    version: int
    description: str
    env_kwargs: dict[str, Any]
    fingerprint_policy: str
    episodes: tuple[SuiteEpisode, ...]
    sha256: str

    def make_env(self) -> gym.Env:
        """The suite's evaluation env: ``gym.make`` of its id with its kwargs."""
        return gym.make(envs.public_id(self.env), **copy.deepcopy(self.env_kwargs))


# ---------------------------------------------------------------------- loading
def suite_path(name: str) -> Path:
    """Where the packaged file of suite ``name`` lies."""
    return Path(str(files(SUITE_PACKAGE).joinpath(SUITE_FOLDER, f"{name}.json")))


def _read_suite_bytes(name: str) -> bytes:
    return files(SUITE_PACKAGE).joinpath(SUITE_FOLDER, f"{name}.json").read_bytes()


def suite_names(env_id: str | None = None) -> list[str]:
    """The shipped suites' names, those of ``env_id`` only if given (with or without the prefix)."""
    if env_id is None:
        return sorted(SUITES)
    env_id = envs.registered_id(env_id)
    return sorted(name for name in SUITES if SUITE_ENVS[name] == env_id)


def load_suite(name: str, path: str | os.PathLike[str] | None = None) -> Suite:
    """The suite ``name``, its file's SHA-256 checked against :data:`SUITES` and its structure
    validated; ValueError, naming the suite, for an unknown name, a hash that differs or a
    malformed file.

    :param path: read the bytes from this file instead of the packaged one (to check a copy);
        they are held to the same hash.
    """
    if name not in SUITES:
        raise ValueError(f"unknown evaluation suite {name!r}; choose from {sorted(SUITES)}")
    data = _read_suite_bytes(name) if path is None else Path(path).read_bytes()
    found = hashlib.sha256(data).hexdigest()
    if found != SUITES[name]:
        raise ValueError(
            f"evaluation suite {name!r} does not match its SHA-256: expected {SUITES[name]}, found {found} "
            "(a suite is frozen; regenerate it under a new name)"
        )
    try:
        raw = json.loads(data)
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise ValueError(f"evaluation suite {name!r} is not JSON: {err}") from None
    return parse_suite(raw, name, found)


def _expect(where: str, value: Any, kinds: tuple[type, ...], what: str, optional: bool = False) -> Any:
    if value is None and optional:
        return None
    if (isinstance(value, bool) and bool not in kinds) or not isinstance(value, kinds):
        raise ValueError(f"{where} must be {what}, got {value!r:.60}")
    return value


def _keys(where: str, mapping: Any, required: set[str], optional: set[str] = frozenset()) -> dict[str, Any]:
    if not isinstance(mapping, dict):
        raise ValueError(f"{where} must be a JSON object, got {type(mapping).__name__}")
    missing, unknown = sorted(required - set(mapping)), sorted(set(mapping) - required - optional)
    if missing or unknown:
        raise ValueError(f"{where}: missing keys {missing}, unknown keys {unknown}")
    return mapping


def terrain_seed(env_id: str, terrain: Any) -> tuple[int | None, float | None]:
    """The random seed and difficulty that a suite's terrain spec draws from, ``(None, None)``
    for a deterministic library profile or scenario; ValueError for a spec that would draw a
    fresh terrain at each reset."""
    if env_id == "SRRReconfig-v0":
        if isinstance(terrain, dict):
            _keys("terrain", terrain, {"seed", "difficulty"})
            seed = _expect("terrain seed", terrain["seed"], (int,), "an int")
            return seed, float(_expect("terrain difficulty", terrain["difficulty"], (int, float), "a number"))
        if isinstance(terrain, str) and terrain.startswith("reversals:"):
            if not terrain[len("reversals:") :].isdigit():
                raise ValueError(f"a reversals suite terrain names its seed, 'reversals:SEED', got {terrain!r}")
            return int(terrain[len("reversals:") :]), None
        if isinstance(terrain, str) and terrain not in ("random", "reversals") and not terrain.startswith("random:"):
            return None, None
        raise ValueError(
            f"an SRR suite terrain is {{'seed': s, 'difficulty': d}}, 'reversals:SEED' or a scenario, got {terrain!r}"
        )
    if not isinstance(terrain, str) or terrain == "rough" or terrain.lower().endswith(".csv"):
        raise ValueError(f"a traverse suite terrain is a library spec such as 'rough:SEED:DIFFICULTY', got {terrain!r}")
    from rough_terrain_gym.envs.traverse.terrain import RANDOM_GENERATORS

    name, *params = terrain.split(":")
    if name not in RANDOM_GENERATORS:
        return None, None
    if len(params) != 2 or not params[0].isdigit():
        raise ValueError(
            f"a {name} suite terrain names its seed and difficulty, '{name}:SEED:DIFFICULTY', got {terrain!r}"
        )
    return int(params[0]), float(params[1])


def parse_suite(raw: Any, name: str, sha256: str) -> Suite:
    """A :class:`Suite` from a file's parsed JSON; ValueError naming what is malformed."""
    where = f"evaluation suite {name!r}"
    _keys(where, raw, _SUITE_KEYS)
    if raw["name"] != name:
        raise ValueError(f"{where} calls itself {raw['name']!r}")
    env_id = envs.registered_id(_expect(f"{where} env", raw["env"], (str,), "an env id"))
    if raw["env"] != SUITE_ENVS.get(name, env_id):
        raise ValueError(f"{where} env must be {SUITE_ENVS[name]!r}, got {raw['env']!r}")
    _expect(f"{where} version", raw["version"], (int,), "an int")
    _expect(f"{where} description", raw["description"], (str,), "a string")
    _expect(f"{where} env_kwargs", raw["env_kwargs"], (dict,), "an object")
    clash = sorted({"terrain", "terrain_split", "difficulty", "render_mode"} & set(raw["env_kwargs"]))
    if clash:
        raise ValueError(f"{where} env_kwargs may not set {clash}: the episodes fix the terrain")
    if raw["fingerprint_policy"] != FINGERPRINT_POLICIES[env_id]:
        raise ValueError(f"{where} fingerprint_policy must be {FINGERPRINT_POLICIES[env_id]!r}")
    if not isinstance(raw["episodes"], list) or not raw["episodes"]:
        raise ValueError(f"{where} episodes must be a non-empty list")
    from rough_terrain_gym.envs.srr.terrain import TEST_SEEDS as SRR_TEST_SEEDS
    from rough_terrain_gym.envs.traverse.terrain import TEST_SEEDS as TRAVERSE_TEST_SEEDS

    test_seeds = SRR_TEST_SEEDS if env_id == "SRRReconfig-v0" else TRAVERSE_TEST_SEEDS
    episodes: list[SuiteEpisode] = []
    for k, ep in enumerate(raw["episodes"]):
        here = f"{where} episode {k}"
        traverse = env_id == "HighSpeedTraverse-v0"
        _keys(here, ep, _EPISODE_KEYS | ({"dfs"} if traverse else set()))
        episode_id = _expect(f"{here} id", ep["id"], (str,), "a string")
        here = f"{where} episode {episode_id!r}"
        seed = _expect(f"{here} seed", ep["seed"], (int,), "an int")
        if seed not in RESET_SEEDS:
            raise ValueError(f"{here} seed must lie in [0, 2**31), got {seed}")
        difficulty = _expect(f"{here} difficulty", ep["difficulty"], (int, float), "a number or null", optional=True)
        try:
            drawn, drawn_difficulty = terrain_seed(env_id, ep["terrain"])
        except ValueError as err:
            raise ValueError(f"{here}: {err}") from None
        if drawn is not None and drawn not in test_seeds:
            raise ValueError(f"{here} terrain seed {drawn} is not a held-out TEST seed ({test_seeds})")
        if drawn_difficulty != (None if difficulty is None else float(difficulty)):
            raise ValueError(f"{here} difficulty {difficulty!r} is not its terrain's {drawn_difficulty!r}")
        fingerprint = _keys(f"{here} fingerprint", ep["fingerprint"], {"return", "length"})
        dfs = None
        if traverse:
            d = _keys(f"{here} dfs", ep["dfs"], _DFS_KEYS)
            dfs = DFSFeasibility(
                feasible=_expect(f"{here} dfs feasible", d["feasible"], (bool,), "a bool"),
                time_s=_expect(f"{here} dfs time_s", d["time_s"], (float,), "a number or null", optional=True),
                failure=_expect(f"{here} dfs failure", d["failure"], (str,), "a string or null", optional=True),
                episode_return=_expect(f"{here} dfs return", d["return"], (float,), "a number"),
                plan_ok=_expect(f"{here} dfs plan_ok", d["plan_ok"], (bool,), "a bool"),
                plan_failure=_expect(f"{here} plan_failure", d["plan_failure"], (str,), "a string", optional=True),
                plan_failed_x=_expect(f"{here} plan_failed_x", d["plan_failed_x"], (float,), "a number", optional=True),
            )
            if dfs.feasible != (dfs.time_s is not None) or dfs.feasible == (dfs.failure is not None):
                raise ValueError(f"{here} dfs: a feasible episode has a time and no failure, an infeasible one not")
        episodes.append(
            SuiteEpisode(
                id=episode_id,
                terrain=ep["terrain"],
                seed=seed,
                difficulty=None if difficulty is None else float(difficulty),
                feature=_expect(f"{here} feature", ep["feature"], (str,), "a string"),
                fingerprint_return=_expect(f"{here} fingerprint return", fingerprint["return"], (float,), "a number"),
                fingerprint_length=_expect(f"{here} fingerprint length", fingerprint["length"], (int,), "an int"),
                dfs=dfs,
            )
        )
    ids = [ep.id for ep in episodes]
    if len(set(ids)) != len(ids):
        raise ValueError(f"{where} repeats episode ids: {sorted({i for i in ids if ids.count(i) > 1})}")
    return Suite(
        name=name,
        env=env_id,
        version=raw["version"],
        description=raw["description"],
        env_kwargs=dict(raw["env_kwargs"]),
        fingerprint_policy=raw["fingerprint_policy"],
        episodes=tuple(episodes),
        sha256=sha256,
    )


# ---------------------------------------------------------------------- running
PolicyLike = Any
"""A policy name of :func:`~rough_terrain_gym.agents.evaluation.make_policy` (``"cg"``,
``"dfs"``, ``"ppo:PATH"``, ...), an object with stable-baselines3's ``predict``, or a callable
that builds one from the env."""


def _replay(
    env_id: str,
    env_kwargs: dict[str, Any],
    episodes: Sequence[tuple[int, dict[str, Any]]],
    policy: PolicyLike,
    progress: Callable[[int], None] | None = None,
) -> Iterator[Any]:
    """Each ``(seed, reset options)`` episode with ``policy``, as an ``EpisodeResult``: the one
    loop that runs suite episodes (generation runs through it too)."""
    from rough_terrain_gym.agents import evaluation

    env = gym.make(envs.public_id(env_id), **{**env_kwargs, **evaluation.sensing_kwargs(env_id, policy)})
    try:
        if isinstance(policy, str):
            actor = evaluation.make_policy(policy, env)
        elif hasattr(policy, "predict"):
            actor = policy
        elif callable(policy):
            actor = policy(env)
        else:
            raise TypeError(f"a policy is a name, an object with predict() or a factory, got {type(policy).__name__}")
        for seed, options in episodes:
            yield evaluation.run_episode(env, actor, seed, options=options)
            if progress is not None:
                progress(1)
    finally:
        env.close()


def _ratio(time_s: float | None, reference: float | None) -> float | None:
    return time_s / reference if time_s is not None and reference is not None else None


def run_suite(
    suite: Suite | str, policy: PolicyLike, progress: Callable[[int], None] | None = None
) -> list[dict[str, Any]]:
    """Evaluate one policy on every episode of ``suite`` (a :class:`Suite` or a name).

    :param progress: called with 1 after each episode.
    :return: one record per episode, in the suite's order: ``id``, ``feature``, ``difficulty``,
        ``return``, ``length``, ``failure``, ``success``; for the SRR also
        ``mean_stability_deg`` (the mean over steps of the minimum stability angle, deg),
        ``episode_min_stability_deg``, ``tipover`` (success: the path ended without a
        failure) and ``mean_joint_change_deg`` (the mean over steps and joints of a joint's
        change in one step, deg: how much the policy moves the rover); for the traverse
        ``time_s`` (to the goal, s; None unless success), ``dfs_feasible``, ``dfs_time_s`` and
        ``time_ratio_to_dfs`` (``time_s / dfs_time_s`` where both crossed, else None). A
        traverse episode that the time limit ended short of the goal has the failure
        ``"time_limit"``.
    """
    if isinstance(suite, str):
        suite = load_suite(suite)
    if isinstance(policy, str):
        from rough_terrain_gym.agents.evaluation import check_policy_name

        check_policy_name(policy, suite.env)
    plan = [(ep.seed, ep.reset_options()) for ep in suite.episodes]
    records = []
    for ep, result in zip(suite.episodes, _replay(suite.env, suite.env_kwargs, plan, policy, progress)):
        record: dict[str, Any] = {
            "id": ep.id,
            "feature": ep.feature,
            "difficulty": ep.difficulty,
            "return": result.episode_return,
            "length": result.length,
            "failure": result.failure,
        }
        if suite.env == "SRRReconfig-v0":
            stability = result.min_stability_deg
            record["success"] = result.failure is None
            record["mean_stability_deg"] = math.fsum(stability) / len(stability)
            record["episode_min_stability_deg"] = min(stability)
            record["tipover"] = result.failure == "tipover"
            record["mean_joint_change_deg"] = math.fsum(result.joint_change_deg) / len(result.joint_change_deg)
        else:
            record["success"] = result.success
            if result.failure is None and not result.success:
                record["failure"] = TIME_LIMIT
            record["time_s"] = result.duration_s if result.success else None
            record["dfs_feasible"] = ep.dfs.feasible
            record["dfs_time_s"] = ep.dfs.time_s
            record["time_ratio_to_dfs"] = _ratio(record["time_s"], ep.dfs.time_s)
        records.append(record)
    return records


def _mean(values: Sequence[float]) -> float | None:
    return math.fsum(values) / len(values) if values else None


def summarize_records(env_id: str, records: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """A policy's suite score: episodes, mean return, failures by name, and for the traverse the
    success rate (over all episodes and over the DFS-feasible ones), the mean time to the goal
    of its successes and the mean time ratio to DFS where both crossed; for the SRR the mean
    stability, the mean of the episodes' minima, the lowest of all and the tipovers."""
    from rough_terrain_gym.agents.evaluation import interval_stats

    failures: dict[str, int] = {}
    for r in records:
        if r["failure"] is not None:
            failures[r["failure"]] = failures.get(r["failure"], 0) + 1
    out: dict[str, Any] = {
        "episodes": len(records),
        "mean_return": _mean([r["return"] for r in records]),
        "success_rate": _mean([float(r["success"]) for r in records]),
        "failures": dict(sorted(failures.items())),
    }
    if env_id == "SRRReconfig-v0":
        out["mean_stability_deg"] = _mean([r["mean_stability_deg"] for r in records])
        out["mean_episode_min_stability_deg"] = _mean([r["episode_min_stability_deg"] for r in records])
        out["lowest_stability_deg"] = min(r["episode_min_stability_deg"] for r in records)
        out["tipovers"] = sum(r["tipover"] for r in records)
        out["mean_joint_change_deg"] = _mean([r["mean_joint_change_deg"] for r in records])
        metrics = ("mean_stability_deg", "episode_min_stability_deg", "return")
    else:
        feasible = [r for r in records if r["dfs_feasible"]]
        ratios = [r["time_ratio_to_dfs"] for r in records if r["time_ratio_to_dfs"] is not None]
        out["dfs_feasible"] = len(feasible)
        out["success_rate_on_dfs_feasible"] = _mean([float(r["success"]) for r in feasible])
        out["mean_time_s"] = _mean([r["time_s"] for r in records if r["success"]])
        out["mean_time_ratio_to_dfs"] = _mean(ratios)
        out["time_ratio_episodes"] = len(ratios)
        metrics = ("success", "time_s", "time_ratio_to_dfs", "return")
    out["stats"] = {
        m: interval_stats([float(r[m]) for r in records if r[m] is not None]) for m in metrics
    }  # 95 % bootstrap intervals of the mean, as rtg evaluate reports them
    return out


def evaluate_suite(
    suite: Suite | str, policies: Sequence[PolicyLike], progress: Callable[[int], None] | None = None
) -> dict[str, Any]:
    """Every policy on ``suite``: ``{"suite", "sha256", "env", "policies": {name: {"episodes":
    [records of run_suite], "summary": summarize_records(...)}}}``."""
    if isinstance(suite, str):
        suite = load_suite(suite)
    out: dict[str, Any] = {"suite": suite.name, "sha256": suite.sha256, "env": suite.env, "policies": {}}
    for policy in policies:
        name = policy if isinstance(policy, str) else type(policy).__name__
        records = run_suite(suite, policy, progress)
        out["policies"][name] = {"episodes": records, "summary": summarize_records(suite.env, records)}
    return out


def _cell(value: Any, digits: int = 2) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def suite_tables(report: dict[str, Any]) -> str:
    """A report of :func:`evaluate_suite` as markdown: one row per policy, then per policy one
    row per feature and difficulty."""
    traverse = report["env"] == "HighSpeedTraverse-v0"
    if traverse:
        header = "| policy | success | success on DFS-feasible | mean time (s) | mean time / DFS's | mean return |"
    else:
        header = (
            "| policy | mean stability (deg) | an episode's minimum, mean (deg) | lowest (deg) | tipovers "
            "| mean return |"
        )
    lines = [f"suite {report['suite']} ({report['env']}, sha256 {report['sha256'][:12]}…)", "", header]
    lines.append("|" + "---|" * (header.count("|") - 1))
    for name, entry in report["policies"].items():
        s = entry["summary"]
        if traverse:
            cells = [
                _cell(s["success_rate"]),
                _cell(s["success_rate_on_dfs_feasible"]),
                _cell(s["mean_time_s"]),
                _cell(s["mean_time_ratio_to_dfs"], 3),
            ]
        else:
            cells = [
                _cell(s["mean_stability_deg"]),
                _cell(s["mean_episode_min_stability_deg"]),
                _cell(s["lowest_stability_deg"]),
                str(s["tipovers"]),
            ]
        lines.append(f"| {name} | " + " | ".join([*cells, _cell(s["mean_return"], 1)]) + " |")
    for name, entry in report["policies"].items():
        lines += ["", f"{name} by feature:", "", _feature_table(entry["episodes"], traverse)]
    return "\n".join(lines)


def _feature_table(records: Sequence[dict[str, Any]], traverse: bool) -> str:
    groups: dict[tuple[str, Any], list[dict[str, Any]]] = {}
    for r in records:
        groups.setdefault((r["feature"], r["difficulty"]), []).append(r)
    if traverse:
        lines = ["| feature | difficulty | n | DFS-feasible | success | mean time (s) | mean time / DFS's | failures |"]
    else:
        lines = ["| feature | difficulty | n | mean stability (deg) | an episode's minimum, mean (deg) | tipovers |"]
    lines.append("|" + "---|" * (lines[0].count("|") - 1))
    for (feature, difficulty), rows in groups.items():
        head = [feature, "-" if difficulty is None else f"{difficulty:g}", str(len(rows))]
        if traverse:
            ratios = [r["time_ratio_to_dfs"] for r in rows if r["time_ratio_to_dfs"] is not None]
            failures: dict[str, int] = {}
            for r in rows:
                if r["failure"]:
                    failures[r["failure"]] = failures.get(r["failure"], 0) + 1
            cells = [
                str(sum(r["dfs_feasible"] for r in rows)),
                _cell(_mean([float(r["success"]) for r in rows])),
                _cell(_mean([r["time_s"] for r in rows if r["success"]])),
                _cell(_mean(ratios), 3),
                ", ".join(f"{k} {v}" for k, v in sorted(failures.items())) or "none",
            ]
        else:
            cells = [
                _cell(_mean([r["mean_stability_deg"] for r in rows])),
                _cell(_mean([r["episode_min_stability_deg"] for r in rows])),
                str(sum(r["tipover"] for r in rows)),
            ]
        lines.append("| " + " | ".join(head + cells) + " |")
    return "\n".join(lines)


# ---------------------------------------------------------------------- generation
TRAVERSE_DIFFICULTIES = (0.1, 0.3, 0.5, 0.7, 1.0)
TRAVERSE_PER_DIFFICULTY = 6
TRAVERSE_FEATURES = (
    ("single_hill", "single_hill", 2),
    ("two_ramps", "two_ramps", 2),
    ("hill_ditch", "hill_ditch", 2),
    ("incline", "incline:10", 1),
    ("incline", "incline:20", 1),
    ("incline", "incline:25", 1),
    ("incline", "incline:30", 1),  # past what full torque climbs from the 10 m run-up: infeasible
)
"""The library's features: (feature, terrain spec, episodes with different start noise)."""
VALIDATION_TRAVERSE = (("rough", (0.1, 0.3, 0.5, 0.7), 8), ("ledges", (0.3,), 12))
"""``traverse-val-v0``'s episodes: (generator, difficulties, profiles at each). Difficulty 1.0,
where DFS crosses none of the test suite's, would tell checkpoints nothing apart."""
SRR_DIFFICULTIES = (0.4, 0.7, 1.0)
SRR_PER_DIFFICULTY = 7
SRR_REVERSALS_EPISODES = 20
SRR_REVERSALS_KWARGS = {"reconfigure": "both", "shoulder_rate_deg_s": 1.5, "arm_rate_deg_s": 3.0}
"""Issue 14's task where sequence matters: the joints at a quarter of their rates (the terrain,
``reversals:SEED``, is each episode's)."""

_DESCRIPTIONS = {
    "srr-test-v0": (
        "SRRReconfig-v0 (reconfigure both: shoulders and arm) on 21 held-out random rough terrains, 7 at each "
        "difficulty 0.4, 0.7 and 1.0. Fingerprint: the fixed policy's return and length."
    ),
    "srr-reversals-test-v0": (
        "SRRReconfig-v0 (reconfigure both) with the joints at a quarter of their rates (shoulders 1.5 deg/s, arm "
        "3 deg/s) on 20 held-out paths of cross-slope reversals (terrain reversals:SEED: +-35 deg flipping over "
        "0.3 m every 0.8-1.6 m after a level metre), where the rover must start its swing before each flip. "
        "Fingerprint: the fixed policy's return and length."
    ),
    "traverse-val-v0": (
        "HighSpeedTraverse-v0 (the Table 1 car, time_weight 1.0) for choosing among a run's checkpoints: 32 "
        "held-out random rough profiles, 8 at each difficulty 0.1, 0.3, 0.5 and 0.7, and 12 held-out ledges "
        "profiles at difficulty 0.3 (rough ground with, 8 times in 10, a hill, take-off ramps, a ledge and ditch "
        "or a climb; ledges:SEED:0.3), none of them traverse-test-v0's and no library profile. dfs: as in "
        "traverse-test-v0. Fingerprint: the full_throttle policy's return and length."
    ),
    "traverse-test-v0": (
        "HighSpeedTraverse-v0 (the Table 1 car, time_weight 1.0) on 30 held-out random rough profiles, 6 at each "
        "difficulty 0.1, 0.3, 0.5, 0.7 and 1.0, and the library's features: single_hill, two_ramps and hill_ditch "
        "(2 starts each) and inclines of 10, 20, 25 and 30 deg. dfs: the depth-first maximum-velocity plan "
        "(600 segments, 80 torque levels) and its replay by the dfs policy through the env. "
        "Fingerprint: the full_throttle policy's return and length."
    ),
}


def _derived_seed(label: str, seeds: range) -> int:
    """A seed in ``seeds`` fixed by ``label`` alone: the first 8 bytes of its SHA-256, so no
    library's random stream (which may change between versions) decides a suite."""
    return seeds.start + int.from_bytes(hashlib.sha256(label.encode()).digest()[:8], "big") % len(seeds)


def _drafts(name: str) -> tuple[str, dict[str, Any], list[dict[str, Any]]]:
    """A suite's env, env kwargs and episodes (id, terrain, seed, difficulty, feature)."""
    if name == "srr-test-v0":
        from rough_terrain_gym.envs.srr.terrain import TEST_SEEDS

        episodes = []
        for difficulty in SRR_DIFFICULTIES:
            for k in range(SRR_PER_DIFFICULTY):
                episode_id = f"rough-{difficulty:g}-{k}"
                terrain = {"seed": _derived_seed(f"{name}/{episode_id}/terrain", TEST_SEEDS), "difficulty": difficulty}
                episodes.append({"id": episode_id, "terrain": terrain, "difficulty": difficulty, "feature": "rough"})
        env_id, kwargs = "SRRReconfig-v0", {"reconfigure": "both"}
    elif name == "srr-reversals-test-v0":
        from rough_terrain_gym.envs.srr.terrain import TEST_SEEDS

        episodes = []
        for k in range(SRR_REVERSALS_EPISODES):
            episode_id = f"reversals-{k}"
            terrain = f"reversals:{_derived_seed(f'{name}/{episode_id}/terrain', TEST_SEEDS)}"
            episodes.append({"id": episode_id, "terrain": terrain, "difficulty": None, "feature": "reversals"})
        env_id, kwargs = "SRRReconfig-v0", dict(SRR_REVERSALS_KWARGS)
    elif name == "traverse-test-v0":
        from rough_terrain_gym.envs.traverse.terrain import TEST_SEEDS

        episodes = []
        for difficulty in TRAVERSE_DIFFICULTIES:
            for k in range(TRAVERSE_PER_DIFFICULTY):
                episode_id = f"rough-{difficulty:g}-{k}"
                seed = _derived_seed(f"{name}/{episode_id}/terrain", TEST_SEEDS)
                terrain = f"rough:{seed}:{difficulty:g}"
                episodes.append({"id": episode_id, "terrain": terrain, "difficulty": difficulty, "feature": "rough"})
        for feature, terrain, starts in TRAVERSE_FEATURES:
            for k in range(starts):
                episode_id = terrain.replace(":", "-") + f"-{k}"
                episodes.append({"id": episode_id, "terrain": terrain, "difficulty": None, "feature": feature})
        # The README's PPO recipe evaluates with these (configs/ppo.yml, rtg:), less the terrain's.
        env_id, kwargs = "HighSpeedTraverse-v0", {"time_weight": 1.0}
    elif name == "traverse-val-v0":
        from rough_terrain_gym.envs.traverse.terrain import TEST_SEEDS

        episodes = []
        for generator, difficulties, count in VALIDATION_TRAVERSE:
            for difficulty in difficulties:
                for k in range(count):
                    episode_id = f"{generator}-{difficulty:g}-{k}"
                    seed = _derived_seed(f"{name}/{episode_id}/terrain", TEST_SEEDS)
                    terrain = f"{generator}:{seed}:{difficulty:g}"
                    episodes.append(
                        {"id": episode_id, "terrain": terrain, "difficulty": difficulty, "feature": generator}
                    )
        env_id, kwargs = "HighSpeedTraverse-v0", {"time_weight": 1.0}
    else:
        raise ValueError(f"unknown evaluation suite {name!r}; choose from {sorted(SUITES)}")
    for ep in episodes:
        ep["seed"] = _derived_seed(f"{name}/{ep['id']}/reset", RESET_SEEDS)
    return env_id, kwargs, episodes


def _plan_verdicts(env_kwargs: dict[str, Any], drafts: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The planner's own verdict on each traverse episode, from the start its reset gives: the
    maximum-velocity trajectory as ``DFSReplayPolicy.plan_for`` (the ``dfs`` policy) plans it."""
    from rough_terrain_gym.planners.dfs import DepthFirstPlanner

    env = gym.make(envs.public_id("HighSpeedTraverse-v0"), **env_kwargs)
    verdicts = []
    try:
        for ep in drafts:
            env.reset(seed=ep["seed"], options={"terrain": ep["terrain"]})
            trajectory = DepthFirstPlanner.from_env(env).plan("max")
            verdicts.append(
                {"plan_ok": trajectory.ok, "plan_failure": trajectory.failure, "plan_failed_x": trajectory.failed_x}
            )
    finally:
        env.close()
    return verdicts


def generate_suite(name: str, progress: Callable[[int], None] | None = None) -> dict[str, Any]:
    """The content of suite ``name``'s file, computed afresh: the episodes (seeds derived from
    their labels), each one's fingerprint and, on the traverse, its DFS feasibility.
    :func:`suite_bytes` of it is the file, byte for byte."""
    env_id, kwargs, drafts = _drafts(name)
    plan = [(ep["seed"], {"terrain": ep["terrain"]}) for ep in drafts]
    fingerprint_policy = FINGERPRINT_POLICIES[env_id]
    for ep, result in zip(drafts, _replay(env_id, kwargs, plan, fingerprint_policy, progress)):
        ep["fingerprint"] = {"return": result.episode_return, "length": result.length}
    if env_id == "HighSpeedTraverse-v0":
        verdicts = _plan_verdicts(kwargs, drafts)
        for ep, verdict, result in zip(drafts, verdicts, _replay(env_id, kwargs, plan, "dfs", progress)):
            ep["dfs"] = {
                "feasible": result.success,
                "time_s": result.duration_s if result.success else None,
                "failure": None if result.success else result.failure or TIME_LIMIT,
                "return": result.episode_return,
                **verdict,
            }
    return {
        "name": name,
        "env": env_id,
        "version": int(name.rsplit("-v", 1)[1]),
        "description": _DESCRIPTIONS[name],
        "env_kwargs": kwargs,
        "fingerprint_policy": fingerprint_policy,
        "episodes": drafts,
    }


def suite_bytes(content: dict[str, Any]) -> bytes:
    """The file of a suite's content: sorted keys, 2-space indent, Python's shortest float
    repr (which reads back exactly), UTF-8, a final newline."""
    return (json.dumps(content, indent=2, sort_keys=True, allow_nan=False, ensure_ascii=False) + "\n").encode()


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m rough_terrain_gym.agents.suites",
        description="Regenerate an evaluation suite's file and print its SHA-256 (for SUITES).",
    )
    parser.add_argument("name", choices=sorted(SUITES))
    parser.add_argument("--out", metavar="FILE", help="write here (default: the packaged file)")
    args = parser.parse_args(argv)
    data = suite_bytes(generate_suite(args.name))
    out = Path(args.out) if args.out else suite_path(args.name)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_bytes(data)
    sha = hashlib.sha256(data).hexdigest()
    note = "matches SUITES" if SUITES.get(args.name) == sha else "SUITES must list it"
    print(f"wrote {out}: {len(data)} bytes, sha256 {sha} ({note})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
