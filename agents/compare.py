"""The main job, ``rtg compare``: the shipped PPO agents against the classical reference
policies on held-out terrain, the issue's targets checked, and the plots written."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym

from rough_terrain_gym import envs  # noqa: F401  (registers the ids)
from rough_terrain_gym.agents.evaluation import evaluate, markdown_table, stats_table

SRR_ENV_KWARGS: dict[str, Any] = {"reconfigure": "both"}
"""Random rough terrain (difficulty 0.7) from the held-out seeds."""
TRAVERSE_ENV_KWARGS: dict[str, Any] = {"terrain": "rough", "difficulty": 0.3}
"""Random rough profiles from the held-out seeds, at the difficulty where the DFS planner finds
a way over every one of the first 30 (at 0.5 it finds none over about a quarter: ditches that
catch the body, hills too steep at any speed; ``rtg evaluate`` shows it)."""

SRR_STABILITY_RATIO = 0.95
"""PPO's mean stability must be at least this fraction of CG's."""
TRAVERSE_SUCCESS = 0.90
TRAVERSE_TIME_RATIO = 1.15
"""PPO's mean time to the goal may exceed the DFS replay's by at most 15 %."""
FRICTION_CHANGE = 0.20
PERTURBED_SUSPENSION_M = 0.05
"""Half-width of the perturbed start of each wheel against the body (the env's default is 1 cm)."""


def _open_loop_dfs(nominal_kwargs: dict[str, Any]) -> Callable[[gym.Env], Any]:
    """The DFS plan made for the nominal vehicle and start (the planner knows nothing of the
    perturbation) and replayed in the perturbed env: an open-loop plan's robustness."""
    from rough_terrain_gym.planners.traverse_policies import DFSReplayPolicy, ReplanEachEpisode

    def plan(env: gym.Env, seed: int | None) -> Any:
        nominal = gym.make(env.spec.id, **nominal_kwargs)
        nominal.reset(seed=seed)  # the same seed draws the same terrain and start speed
        policy = DFSReplayPolicy.plan_for(nominal)
        nominal.close()
        return policy

    return lambda env: ReplanEachEpisode(plan)


def robustness_cases() -> dict[str, dict[str, Any]]:
    """The robustness cases, by label: each one's change to the nominal env's keyword arguments."""
    from rough_terrain_gym.envs.traverse.vehicle import VehicleParams

    mu = VehicleParams.load("passenger").mu
    return {
        "nominal": {},
        f"friction -{FRICTION_CHANGE:.0%} (mu = {mu * (1 - FRICTION_CHANGE):.2f})": {
            "vehicle": {"mu": mu * (1 - FRICTION_CHANGE)}
        },
        f"friction +{FRICTION_CHANGE:.0%} (mu = {mu * (1 + FRICTION_CHANGE):.2f})": {
            "vehicle": {"mu": mu * (1 + FRICTION_CHANGE)}
        },
        f"suspension start +-{PERTURBED_SUSPENSION_M * 100:.0f} cm": {"start_suspension_noise": PERTURBED_SUSPENSION_M},
    }


def robustness(
    episodes: int, seed: int, progress: Any = None, policy: str | None = "ppo", open_loop_dfs: bool = True
) -> dict[str, Any]:
    """``policy`` (closed loop; the shipped PPO by default, ``ALGO:PATH``, or None) against the
    open-loop DFS replay (unless ``open_loop_dfs`` is False) with friction ±20 % and a perturbed
    initial suspension state, on ``episodes`` held-out profiles of :data:`TRAVERSE_ENV_KWARGS`."""
    nominal = {**TRAVERSE_ENV_KWARGS, "terrain_split": "test"}
    out: dict[str, Any] = {}
    for label, change in robustness_cases().items():
        report = evaluate(
            "HighSpeedTraverse-v0",
            [name for name in (policy, "dfs_open_loop" if open_loop_dfs else None) if name],
            episodes,
            seed,
            {**nominal, **change},
            progress=progress,
            policy_factories={"dfs_open_loop": _open_loop_dfs(nominal)},
        )
        out[label] = {
            name: {
                "success_rate": entry["metrics"]["success_rate"],
                "success_ci95": [entry["stats"]["success"]["ci95_low"], entry["stats"]["success"]["ci95_high"]],
                "mean_time_s": entry["metrics"]["mean_time_s"],
                "failures": entry["metrics"]["failures"],
            }
            for name, entry in report["policies"].items()
        }
    return out


def _ratio(numerator: float | None, denominator: float | None) -> float | None:
    if numerator is None or not denominator:
        return None
    return numerator / denominator


def targets(srr: dict[str, Any], traverse: dict[str, Any]) -> dict[str, Any]:
    """The issue's targets, measured."""
    s_ppo, s_cg = srr["policies"]["ppo"]["metrics"], srr["policies"]["cg"]["metrics"]
    t_ppo, t_dfs = traverse["policies"]["ppo"]["metrics"], traverse["policies"]["dfs"]["metrics"]
    stability_ratio = _ratio(s_ppo["mean_stability_deg"], s_cg["mean_stability_deg"])
    # Over the profiles that both crossed, so that failing the slow ones cannot flatter a policy.
    pairs = [
        (a["time_s"], b["time_s"])
        for a, b in zip(traverse["policies"]["ppo"]["episodes"], traverse["policies"]["dfs"]["episodes"])
        if a["success"] and b["success"]
    ]
    time_ratio = _ratio(sum(a for a, _ in pairs), sum(b for _, b in pairs)) if pairs else None
    return {
        "srr_stability_ratio": stability_ratio,
        "srr_ppo_tipovers": s_ppo["tipovers"],
        "srr_met": bool(stability_ratio is not None and stability_ratio >= SRR_STABILITY_RATIO)
        and s_ppo["tipovers"] == 0,
        "traverse_success_rate": t_ppo["success_rate"],
        "traverse_time_ratio": time_ratio,
        "traverse_time_pairs": len(pairs),
        "traverse_time_ratio_own_successes": _ratio(t_ppo["mean_time_s"], t_dfs["mean_time_s"]),
        "traverse_met": t_ppo["success_rate"] >= TRAVERSE_SUCCESS
        and time_ratio is not None
        and time_ratio <= TRAVERSE_TIME_RATIO,
    }


def compare(
    episodes: int = 20,
    seed: int = 0,
    plot_dir: str | None = None,
    progress: Any = None,
    robustness_episodes: int | None = None,
) -> dict[str, Any]:
    """Evaluate the shipped PPO agents beside the references on ``episodes`` held-out terrains
    per env (seeds ``seed``, ``seed + 1``, ...), check the targets and test robustness.

    ``plot_dir`` is made (with its parents) before any episode runs; OSError where it cannot be.
    """
    if episodes < 1:
        raise ValueError(f"episodes must be at least 1, got {episodes}")
    if robustness_episodes is not None and robustness_episodes < 1:
        raise ValueError(f"robustness_episodes must be at least 1, got {robustness_episodes}")
    if plot_dir:
        Path(plot_dir).mkdir(parents=True, exist_ok=True)
    tick = progress.update if progress is not None else None
    traces = 2 if plot_dir else 0
    srr = evaluate("SRRReconfig-v0", ["fixed", "cg", "ppo"], episodes, seed, SRR_ENV_KWARGS, tick, traces=traces)
    traverse = evaluate(
        "HighSpeedTraverse-v0",
        ["full_throttle", "speed_hold", "point_mass", "dfs", "ppo"],
        episodes,
        seed,
        TRAVERSE_ENV_KWARGS,
        tick,
        traces=traces,
    )
    result: dict[str, Any] = {
        "episodes": episodes,
        "seed": seed,
        "srr": srr,
        "traverse": traverse,
        "targets": targets(srr, traverse),
        "robustness": robustness(robustness_episodes or episodes, seed, tick),
    }
    if plot_dir:
        from rough_terrain_gym.agents.plots import plot_evaluation, plot_robustness

        plots = plot_evaluation(srr, plot_dir) + plot_evaluation(traverse, plot_dir)
        plots.append(str(Path(plot_dir) / "traverse_robustness.png"))
        plot_robustness(result["robustness"], plots[-1])
        result["plots"] = plots
    for report in (srr, traverse):
        report.pop("traces", None)
    return result


def format_comparison(result: dict[str, Any]) -> str:
    t = result["targets"]
    n = result["episodes"]
    lines = []
    for key, title in (
        ("srr", "SRRReconfig-v0: {n} held-out rough terrains"),
        ("traverse", "HighSpeedTraverse-v0: {n} held-out rough profiles"),
    ):
        lines += [f"## {title.format(n=n)}", "", markdown_table(result[key]), "", stats_table(result[key]), ""]
    lines += [
        "## Targets",
        "",
        "| target | measured | met |",
        "|---|---|---|",
        f"| SRR: PPO mean stability >= {SRR_STABILITY_RATIO:.0%} of CG's, no tipovers | "
        f"{_pct(t['srr_stability_ratio'])} of CG's, {t['srr_ppo_tipovers']} tipovers | {_yes(t['srr_met'])} |",
        f"| Traverse: PPO success >= {TRAVERSE_SUCCESS:.0%}, mean time within "
        f"{TRAVERSE_TIME_RATIO - 1:.0%} of the DFS replay | success {t['traverse_success_rate']:.0%}, time "
        f"{_pct(t['traverse_time_ratio'])} of DFS's on the {t['traverse_time_pairs']} profiles both crossed "
        f"({_pct(t['traverse_time_ratio_own_successes'])} over each one's own successes) | {_yes(t['traverse_met'])} |",
        "",
        "## Robustness (HighSpeedTraverse-v0): PPO against the open-loop DFS replay",
        "",
        "| case | PPO success | PPO time (s) | DFS open-loop success | DFS time (s) | DFS failures |",
        "|---|---|---|---|---|---|",
    ]
    for case, entry in result["robustness"].items():
        p, d = entry["ppo"], entry["dfs_open_loop"]
        fails = ", ".join(f"{k}: {v}" for k, v in sorted(d["failures"].items())) or "none"
        lines.append(
            f"| {case} | {p['success_rate']:.0%} | {_num(p['mean_time_s'])} | {d['success_rate']:.0%} | "
            f"{_num(d['mean_time_s'])} | {fails} |"
        )
    if result.get("plots"):
        lines += ["", "plots: " + ", ".join(result["plots"])]
    return "\n".join(lines)


def _pct(value: float | None) -> str:
    return "-" if value is None else f"{value:.1%}"


def _num(value: float | None) -> str:
    return "-" if value is None else f"{value:.2f}"


def _yes(ok: bool) -> str:
    return "yes" if ok else "**no**"
