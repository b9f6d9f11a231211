"""``rtg report``: a sweep's results across seeds, with the statistics the field uses.

Agarwal et al. (2021), "Deep RL at the Edge of the Statistical Precipice": per group (env,
algorithm, variant, suite) the interquartile mean over runs × episodes with a stratified-
bootstrap 95 % interval (the episodes are the strata, the training seeds are resampled), the
performance profile, and the probability that a learned policy beats each reference policy on
an episode (:mod:`agents.stats`).

Per-episode metrics: ``return`` everywhere; for the SRR ``mean_stability_deg``,
``episode_min_stability_deg``, ``tipovers`` (1 for an episode that tipped over) and
``mean_joint_change_deg`` (how far the joints move in a step, deg: lower is smoother); for the
traverse ``success_rate`` (1 for a success), ``time_to_goal_s``, ``time_ratio_to_dfs`` (time
over the DFS plan's, paired per profile) and ``time_ratio_to_best`` (over the suite's best-known
time, :mod:`agents.best_known`). The times exist only where the episode was crossed, so their
interval is over runs, of each run's mean over the episodes it crossed.
``return_normalized`` maps each suite's returns to 0 at the weak reference's IQM (``fixed`` on
the SRR, ``zero`` on the traverse) and 1 at the planner's (``cg``, ``dfs``), where both ran.
The rates (``success_rate``, ``tipovers``: 0 or 1 per episode) are aggregated by their mean,
and their interval is the mean's; every other metric's is the IQM's (``statistic`` says which).
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from rough_terrain_gym.agents import stats
from rough_terrain_gym.agents.sweep import SweepError, latest_records, read_results

METRICS = {
    "SRRReconfig-v0": (
        "return",
        "mean_stability_deg",
        "episode_min_stability_deg",
        "tipovers",
        "mean_joint_change_deg",
    ),
    "HighSpeedTraverse-v0": ("return", "success_rate", "time_to_goal_s", "time_ratio_to_dfs", "time_ratio_to_best"),
}
"""The metrics reported per env, each a per-episode value (or None where it does not exist)."""
NORMALIZERS = {"SRRReconfig-v0": ("fixed", "cg"), "HighSpeedTraverse-v0": ("zero", "dfs")}
"""Per env the references whose mean returns are 0 and 1 of ``return_normalized``."""
_FIELDS = {
    "return": "return",
    "mean_stability_deg": "mean_stability_deg",
    "episode_min_stability_deg": "episode_min_stability_deg",
    "tipovers": "tipover",
    "mean_joint_change_deg": "mean_joint_change_deg",
    "success_rate": "success",
    "time_to_goal_s": "time_s",
    "time_ratio_to_dfs": "time_ratio_to_dfs",
    "time_ratio_to_best": "time_ratio_to_best",
}


def _values(episodes: Sequence[Mapping[str, Any]], metric: str) -> list[float | None]:
    field = _FIELDS[metric]
    out: list[float | None] = []
    for episode in episodes:
        value = episode.get(field)
        out.append(None if value is None else float(value))
    return out


def _matrix(runs: Sequence[list[float | None]]) -> np.ndarray | None:
    """Runs × episodes where every value exists; else runs × 1 of each run's mean over what
    exists (runs with nothing dropped); None if nothing exists."""
    if all(v is not None for run in runs for v in run):
        return np.array(runs, dtype=np.float64)
    means = [[float(np.mean([v for v in run if v is not None]))] for run in runs if any(v is not None for v in run)]
    return np.array(means, dtype=np.float64) if means else None


RATES = ("tipovers", "success_rate")
"""Metrics that are 0 or 1 per episode: their statistic is the mean (a rate); the IQM of 0/1
values says only whether the middle half succeeded."""


def _summary(matrix: np.ndarray | None, reps: int, seed: int, statistic: str = "iqm") -> dict[str, Any] | None:
    """``{"iqm", "mean", "ci95", "statistic", "n"}``: ``ci95`` is the stratified-bootstrap
    interval of ``statistic`` (the IQM, or the mean for a rate)."""
    if matrix is None:
        return None
    function = stats.iqm if statistic == "iqm" else stats.mean
    low, high = stats.stratified_bootstrap_ci(matrix, function, reps=reps, seed=seed)
    return {
        "iqm": stats.iqm(matrix),
        "ci95": [low, high],
        "mean": stats.mean(matrix),
        "statistic": statistic,
        "n": int(matrix.size),
    }


Outs = str | os.PathLike[str] | Sequence[str | os.PathLike[str]]
"""One sweep's output folder, or several, reported as one."""


def _folders(outs: Outs) -> list[Path]:
    return [Path(outs)] if isinstance(outs, (str, os.PathLike)) else [Path(o) for o in outs]


def merged_records(outs: Outs) -> dict[str, Mapping[str, Any]]:
    """The last record of each job over the sweeps in ``outs``, so that a report can set one
    sweep's runs beside another's (PPO's and SAC's, say). A job two sweeps both ran is taken
    from the first that has it when it ran with the same parameters and scored the same
    episodes (a reference, a shared run); one that differs in either is refused: its name alone
    cannot tell the two apart in a table."""
    merged: dict[str, Mapping[str, Any]] = {}
    where: dict[str, Path] = {}
    for folder in _folders(outs):
        records = read_results(folder)
        if not records:
            raise SweepError(f"{folder / 'results.jsonl'}: no results (run rtg sweep first)")
        for job, record in latest_records(records).items():
            if job not in merged:
                merged[job], where[job] = record, folder
                continue
            first = merged[job]
            same = first.get("key") == record.get("key") and _episodes(first) == _episodes(record)
            if not same:
                raise SweepError(
                    f"job {job} is in both {where[job]} and {folder} with other parameters or scores: "
                    "report them apart, or rename one sweep's variant"
                )
    return merged


def _episodes(record: Mapping[str, Any]) -> dict[str, Any]:
    return {suite: result.get("episodes") for suite, result in record.get("suites", {}).items()}


def build_report(out: Outs, reps: int = 2000, seed: int = 0) -> dict[str, Any]:
    """The report of the sweep in ``out`` (its ``results.jsonl``), or of several sweeps' as one,
    as ``rtg report --json`` prints it."""
    latest = merged_records(out)
    done = [r for r in latest.values() if r.get("status") == "done"]
    failed = [r for r in latest.values() if r.get("status") != "done"]
    names = sorted({str(r.get("sweep")) for r in latest.values() if r.get("sweep")})
    references: dict[tuple[str, str, str], list[dict[str, Any]]] = {}
    learned: dict[tuple[str, str, str, str], dict[int, list[dict[str, Any]]]] = {}
    best: dict[str, dict[str, float]] = {}
    for record in done:
        params = record["params"]
        for suite, result in record.get("suites", {}).items():
            if suite not in best:
                best[suite] = _best_times(suite)
            episodes = [_with_best_ratio(e, best[suite]) for e in result["episodes"]]
            if params["kind"] == "reference":
                references[(params["env"], suite, params["algo"])] = episodes
            else:
                key = (params["env"], params["algo"], params["variant"], suite)
                learned.setdefault(key, {})[int(params["seed"])] = episodes
    groups = []
    for (env, suite, policy), episodes in sorted(references.items()):
        groups.append(_group(env, "reference", policy, suite, {0: episodes}, references, reps, seed, learned=False))
    for (env, algo, variant, suite), by_seed in sorted(learned.items()):
        groups.append(_group(env, algo, variant, suite, by_seed, references, reps, seed, learned=True))
    return {
        "sweep": ", ".join(names) if names else ", ".join(f.name for f in _folders(out)),
        "jobs": {"done": len(done), "failed": len(failed)},
        "groups": groups,
    }


def _best_times(suite: str) -> dict[str, float]:
    """The suite's best-known times (none for a suite without them)."""
    from rough_terrain_gym.agents.best_known import best_times
    from rough_terrain_gym.agents.suites import SUITE_ENVS

    return best_times(suite) if SUITE_ENVS.get(suite) == "HighSpeedTraverse-v0" else {}


def _with_best_ratio(episode: Mapping[str, Any], best: Mapping[str, float]) -> dict[str, Any]:
    """The episode's record with its time over the best-known time, where both exist."""
    out = dict(episode)
    if best:
        time_s, known = episode.get("time_s"), best.get(str(episode.get("id")))
        out["time_ratio_to_best"] = None if time_s is None or known is None else float(time_s) / known
    return out


def _group(env, algo, variant, suite, by_seed, references, reps, seed, learned) -> dict[str, Any]:
    seeds = sorted(by_seed)
    runs = [by_seed[s] for s in seeds]
    ids = [e["id"] for e in runs[0]]
    for s, episodes in zip(seeds, runs):
        if [e["id"] for e in episodes] != ids:
            raise SweepError(f"{env} {algo}/{variant} seed {s}: its {suite} episodes differ from seed {seeds[0]}'s")
    metrics: dict[str, Any] = {}
    for metric in METRICS.get(env, ("return",)):
        statistic = "mean" if metric in RATES else "iqm"
        summary = _summary(_matrix([_values(r, metric) for r in runs]), reps, seed, statistic)
        if summary is not None:  # a metric with no value in any run (no crossing) is left out
            metrics[metric] = summary
    returns = np.array([_values(r, "return") for r in runs], dtype=np.float64)
    low_name, high_name = NORMALIZERS.get(env, (None, None))
    low, high = references.get((env, suite, low_name)), references.get((env, suite, high_name))
    if low is not None and high is not None:
        # By the references' IQMs: the IQM is affine, so theirs come out as exactly 0 and 1.
        low_iqm, high_iqm = stats.iqm(_values(low, "return")), stats.iqm(_values(high, "return"))
        if high_iqm != low_iqm:
            metrics["return_normalized"] = _summary(stats.normalized(returns, low_iqm, high_iqm), reps, seed)
    group: dict[str, Any] = {
        "env": env,
        "algo": algo,
        "variant": variant,
        "seeds": seeds if learned else [],
        "suite": suite,
        "episodes": len(ids),
        "metrics": metrics,
        "p_improvement": {},
    }
    if learned:
        for (ref_env, ref_suite, policy), episodes in sorted(references.items()):
            if (ref_env, ref_suite) != (env, suite):
                continue
            theirs = np.array([_values(episodes, "return")], dtype=np.float64)
            result = stats.probability_of_improvement(returns, theirs, reps=reps, seed=seed)
            group["p_improvement"][policy] = {"p": result["p"], "ci95": list(result["ci95"])}
    return group


def _cell(summary: Mapping[str, Any] | None) -> str:
    if summary is None:
        return "–"
    low, high = summary["ci95"]
    return f"{_number(summary[summary.get('statistic', 'iqm')])} [{_number(low)}, {_number(high)}]"


def _number(value: float) -> str:
    if not math.isfinite(value):
        return str(value)
    if abs(value) < 1e-9:  # a reference normalized to 0 by a subtraction
        return "0"
    return f"{value:.3g}" if abs(value) < 1000 else f"{value:,.0f}"


def markdown(report: Mapping[str, Any]) -> str:
    """One table per env and suite: each group's IQM [95 % interval] per metric, and its
    probability of improvement over each reference."""
    lines = [f"sweep {report['sweep']}: {report['jobs']['done']} jobs done, {report['jobs']['failed']} failed"]
    by_table: dict[tuple[str, str], list[Mapping[str, Any]]] = {}
    for group in report["groups"]:
        by_table.setdefault((group["env"], group["suite"]), []).append(group)
    for (env, suite), groups in by_table.items():
        metric_names = [m for m in (*METRICS.get(env, ("return",)), "return_normalized")]
        metric_names = [m for m in metric_names if any(m in g["metrics"] for g in groups)]
        refs = sorted({name for g in groups for name in g["p_improvement"]})
        header = ["policy", "seeds", *metric_names, *(f"P(better than {r})" for r in refs)]
        lines += ["", f"{env} on {suite}: IQM [95 % stratified-bootstrap interval]; rates: mean [interval]", ""]
        lines += ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        for g in groups:
            name = g["variant"] if g["algo"] == "reference" else f"{g['algo']} ({g['variant']})"
            row = [name, str(len(g["seeds"])) if g["seeds"] else "–"]
            row += [_cell(g["metrics"].get(m)) for m in metric_names]
            for r in refs:
                p = g["p_improvement"].get(r)
                row.append("–" if p is None else f"{p['p']:.2f} [{p['ci95'][0]:.2f}, {p['ci95'][1]:.2f}]")
            lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines)


def plot_report(out: Outs, report: Mapping[str, Any], plot_dir: str | os.PathLike[str]) -> list[str]:
    """Per env and suite: the performance profile of the (normalized, where possible) return
    with 95 % bands, and each metric's IQM with its interval. Returns the PNG paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plot_dir = Path(plot_dir)
    plot_dir.mkdir(parents=True, exist_ok=True)
    latest = merged_records(out)
    paths = []
    tables: dict[tuple[str, str], list[Mapping[str, Any]]] = {}
    for group in report["groups"]:
        tables.setdefault((group["env"], group["suite"]), []).append(group)
    for (env, suite), groups in tables.items():
        scores = _scores_by_group(latest, env, suite)
        low_name, high_name = NORMALIZERS.get(env, (None, None))
        low, high = scores.get(("reference", low_name)), scores.get(("reference", high_name))
        normalize = low is not None and high is not None and stats.iqm(high) != stats.iqm(low)
        fig, (profile_ax, iqm_ax) = plt.subplots(1, 2, figsize=(12, 4.5))
        every = np.concatenate([m.ravel() for m in scores.values()])
        if normalize:
            lo_mean, hi_mean = stats.iqm(low), stats.iqm(high)
            every = (every - lo_mean) / (hi_mean - lo_mean)
        taus = np.linspace(float(every.min()), float(every.max()), 101)
        labels = []
        colors: dict[str, str] = {}  # one colour per policy in both panels
        for (algo, variant), matrix in scores.items():
            values = stats.normalized(matrix, lo_mean, hi_mean) if normalize else matrix
            profile, band_low, band_high = stats.performance_profile_ci(values, taus, reps=1000)
            label = variant if algo == "reference" else f"{algo} ({variant})"
            labels.append(label)
            (line,) = profile_ax.plot(taus, profile, label=label)
            colors[label] = line.get_color()
            profile_ax.fill_between(taus, band_low, band_high, color=line.get_color(), alpha=0.2)
        profile_ax.set_xlabel(f"normalized return τ (0: {low_name}, 1: {high_name})" if normalize else "return τ")
        profile_ax.set_ylabel("fraction of runs × episodes with score > τ")
        profile_ax.set_title(f"{env} on {suite}: performance profile")
        profile_ax.legend(fontsize=8)
        metric = "return_normalized" if normalize else "return"
        rows = [(g, g["metrics"].get(metric)) for g in groups if g["metrics"].get(metric)]
        for k, (row_group, summary) in enumerate(rows):
            low_ci, high_ci = summary["ci95"]
            label = (
                row_group["variant"]
                if row_group["algo"] == "reference"
                else f"{row_group['algo']} ({row_group['variant']})"
            )
            iqm_ax.errorbar(
                summary["iqm"],
                k,
                xerr=[[summary["iqm"] - low_ci], [high_ci - summary["iqm"]]],
                fmt="o",
                capsize=4,
                color=colors.get(label),
            )
        iqm_ax.set_yticks(range(len(rows)))
        iqm_ax.set_yticklabels(
            [g["variant"] if g["algo"] == "reference" else f"{g['algo']} ({g['variant']})" for g, _ in rows]
        )
        iqm_ax.set_xlabel(f"IQM of {metric}, 95 % interval")
        iqm_ax.set_title("interquartile mean")
        fig.tight_layout()
        path = plot_dir / f"{env}__{suite}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(str(path))
    return paths


def _scores_by_group(
    latest: Mapping[str, Mapping[str, Any]], env: str, suite: str
) -> dict[tuple[str, str], np.ndarray]:
    """Return matrices (runs × episodes) per ``(algo, variant)`` (references as
    ``("reference", policy)``)."""
    runs: dict[tuple[str, str], dict[int, list[float]]] = {}
    for record in latest.values():
        params = record["params"]
        if record.get("status") != "done" or params["env"] != env or suite not in record.get("suites", {}):
            continue
        values = [float(e["return"]) for e in record["suites"][suite]["episodes"]]
        if params["kind"] == "reference":
            runs.setdefault(("reference", params["algo"]), {})[0] = values
        else:
            runs.setdefault((params["algo"], params["variant"]), {})[int(params["seed"])] = values
    return {key: np.array([by_seed[s] for s in sorted(by_seed)]) for key, by_seed in sorted(runs.items())}
