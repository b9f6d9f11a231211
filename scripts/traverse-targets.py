"""Issue 14's traverse targets, per training seed, from a sweep's results on traverse-test-v0.

    python scripts/traverse-targets.py sweeps/traverse [--robustness] [--json FILE] [--variant NAME ...] [--by-profile]
        [--together ID --together ID ...]

For each learned variant, per seed, against the DFS planner (the sweep's ``dfs`` reference job,
scored on the same profiles):

* success at each difficulty of the suite's rough profiles >= 95 % of DFS's there;
* success on every library profile that DFS crosses (single_hill, two_ramps, hill_ditch, the
  inclines);
* the mean time to the goal over the profiles both crossed <= 1.10 x DFS's mean over them, and
  the same on single_hill alone;
* with ``--robustness``: success >= 90 % on each perturbed case of ``rtg compare``'s robustness
  test (friction -20 % and +20 %, each wheel's start within +-5 cm; 20 held-out rough profiles of
  difficulty 0.3, the run's last model closed loop), with the open-loop DFS plan beside it.

The interval is a 95 % percentile bootstrap of the mean over seeds (2,000 resamples, seeded).

With ``--by-profile``, also: for each profile DFS crosses, how many of the runs scored cross it
(every seed of every variant named), and how the others end (``failure``), hardest first: which
profiles hold the targets back. With ``--together ID ...`` (two or more episode ids), also how
many of those runs cross all the named profiles, beside the count expected were each run's
crossings independent (the runs times the product of each profile's share crossed): whether
crossing one profile goes with missing another.
"""

from __future__ import annotations

import argparse
import json
from collections import Counter, defaultdict
from pathlib import Path

import numpy as np

from rough_terrain_gym.agents.sweep import latest_records, read_results

SUITE = "traverse-test-v0"
SUCCESS_FRACTION = 0.95
TIME_RATIO = 1.10
ROBUST_SUCCESS = 0.90
ROBUSTNESS_EPISODES = 20


def _interval(values: list[float], seed: int = 0) -> list[float]:
    x = np.asarray(values, dtype=float)
    boot = x[np.random.default_rng(seed).integers(0, x.size, size=(2000, x.size))].mean(axis=1)
    return [float(v) for v in np.percentile(boot, [2.5, 97.5])]


def _group(episode: dict) -> str:
    return f"rough {episode['difficulty']:g}" if episode["feature"] == "rough" else "library"


def _time_ratio(episodes: list[dict], dfs: dict[str, dict], where=lambda e: True) -> float | None:
    """Mean time over the profiles both crossed, over DFS's mean time on them."""
    pairs = [
        (e["time_s"], dfs[e["id"]]["time_s"]) for e in episodes if where(e) and e["success"] and dfs[e["id"]]["success"]
    ]
    return sum(a for a, _ in pairs) / sum(b for _, b in pairs) if pairs else None


def seed_scores(episodes: list[dict], dfs: dict[str, dict]) -> dict:
    """One run's scores: success per group, the library profiles DFS crosses, the time ratios."""
    groups: dict[str, list[bool]] = defaultdict(list)
    for e in episodes:
        groups[_group(e)].append(bool(e["success"]))
    library = {e["id"]: bool(e["success"]) for e in episodes if e["feature"] != "rough" and dfs[e["id"]]["success"]}
    return {
        "success": float(np.mean([e["success"] for e in episodes])),
        "success_by_group": {g: float(np.mean(v)) for g, v in sorted(groups.items())},
        "library_crossed": library,
        "time_ratio": _time_ratio(episodes, dfs),
        "single_hill_time_ratio": _time_ratio(episodes, dfs, lambda e: e["feature"] == "single_hill"),
    }


def _met(scores: dict, dfs_by_group: dict[str, float]) -> dict[str, bool]:
    met = {
        f"success {g} >= {SUCCESS_FRACTION:.0%} of DFS's ({dfs_by_group[g]:.3g})": scores["success_by_group"][g]
        >= SUCCESS_FRACTION * dfs_by_group[g] - 1e-12
        for g in dfs_by_group
        if g != "library"
    }
    met["every library profile DFS crosses"] = all(scores["library_crossed"].values())
    met[f"time <= {TIME_RATIO} x DFS"] = scores["time_ratio"] is not None and scores["time_ratio"] <= TIME_RATIO
    met[f"single_hill time <= {TIME_RATIO} x DFS"] = (
        scores["single_hill_time_ratio"] is not None and scores["single_hill_time_ratio"] <= TIME_RATIO
    )
    for label, rate in scores.get("robustness", {}).items():
        if label != "nominal":
            met[f"robust success >= {ROBUST_SUCCESS:.0%}: {label}"] = rate >= ROBUST_SUCCESS
    return met


def robustness_rates(model: str | Path) -> dict[str, float]:
    """Success per robustness case of the trained bundle ``model`` (a ``.zip``), closed loop."""
    from rough_terrain_gym.agents.compare import robustness

    result = robustness(ROBUSTNESS_EPISODES, 0, policy=f"ppo:{model}", open_loop_dfs=False)
    return {label: next(iter(by_policy.values()))["success_rate"] for label, by_policy in result.items()}


def by_profile(runs: list[list[dict]], dfs: dict[str, dict]) -> list[dict]:
    """Of the profiles DFS crosses, per profile: of ``runs`` (each a run's suite episodes) how
    many cross it and how the rest end, the least crossed first (ties in suite order)."""
    order = [i for i, e in dfs.items() if e["success"]]
    by_id = [{e["id"]: e for e in episodes} for episodes in runs]
    rows = []
    for id_ in order:
        ends = [episodes[id_] for episodes in by_id]
        failures = Counter(str(e["failure"]) for e in ends if not e["success"])
        rows.append({"id": id_, "crossed": sum(bool(e["success"]) for e in ends), "runs": len(ends)})
        rows[-1]["failures"] = dict(failures.most_common())
    return sorted(rows, key=lambda row: row["crossed"])


def together(runs: list[list[dict]], ids: list[str]) -> dict:
    """Of ``runs`` (each a run's suite episodes), how many cross every profile of ``ids``, and
    how many would were the crossings independent: len(runs) x the product of the shares."""
    crossed = [{e["id"]: bool(e["success"]) for e in episodes} for episodes in runs]
    unknown = sorted(set(ids) - set(crossed[0])) if crossed else []
    if len(ids) < 2 or unknown:
        raise ValueError(f"--together needs two or more of the suite's episode ids, got {ids!r}")
    shares = [sum(c[i] for c in crossed) / len(crossed) for i in ids]
    return {
        "ids": list(ids),
        "runs": len(crossed),
        "crossed_all": sum(all(c[i] for i in ids) for c in crossed),
        "expected_if_independent": len(crossed) * float(np.prod(shares)),
    }


def targets(
    outs: list[str],
    with_robustness: bool = False,
    only: list[str] | None = None,
    profiles: bool = False,
    jointly: list[str] | None = None,
) -> dict:
    """The targets of every learned variant in the sweep folders ``outs`` (of those named in
    ``only``, where given), with DFS's from its reference job there; with ``profiles``, also
    :func:`by_profile` over all their runs; with ``jointly``, :func:`together` of those ids."""
    latest = [
        (out, r)
        for out in outs
        for r in latest_records(read_results(out)).values()
        if r.get("status") == "done" and SUITE in r.get("suites", {})
    ]
    dfs_record = next(r for _, r in latest if r["params"]["kind"] == "reference" and r["params"]["algo"] == "dfs")
    dfs = {e["id"]: e for e in dfs_record["suites"][SUITE]["episodes"]}
    dfs_groups: dict[str, list[bool]] = defaultdict(list)
    for e in dfs.values():
        dfs_groups[_group(e)].append(bool(e["success"]))
    dfs_by_group = {g: float(np.mean(v)) for g, v in sorted(dfs_groups.items())}
    result: dict = {"suite": SUITE, "dfs": {"success": float(np.mean([e["success"] for e in dfs.values()]))}}
    result["dfs"]["success_by_group"] = dfs_by_group
    if with_robustness:
        from rough_terrain_gym.agents.compare import robustness

        open_loop = robustness(ROBUSTNESS_EPISODES, 0, policy=None, open_loop_dfs=True)
        result["dfs"]["robustness_open_loop"] = {
            label: by_policy["dfs_open_loop"]["success_rate"] for label, by_policy in open_loop.items()
        }
    variants: dict[str, dict[int, dict]] = defaultdict(dict)
    algos: dict[str, str] = {}
    runs: list[list[dict]] = []
    for out, r in latest:
        p = r["params"]
        if p["kind"] != "train":
            continue
        name = p["variant"] if p["algo"] == "ppo" else f"{p['algo']} ({p['variant']})"
        if only and name not in only:
            continue
        algos[name] = p["algo"]
        runs.append(r["suites"][SUITE]["episodes"])
        scores = seed_scores(runs[-1], dfs)
        scores["wall_time_s"] = r.get("wall_time_s")
        if with_robustness:
            scores["robustness"] = robustness_rates(Path(out) / r["run_dir"] / "model.zip")
        scores["met"] = _met(scores, dfs_by_group)
        variants[name][int(p["seed"])] = scores
    result["variants"] = {
        name: {"algo": algos[name], **summarize(seeds, dfs_by_group)} for name, seeds in sorted(variants.items())
    }
    if profiles:
        result["by_profile"] = by_profile(runs, dfs)
    if jointly:
        result["together"] = together(runs, jointly)
    return result


def summarize(seeds: dict[int, dict], dfs_by_group: dict[str, float]) -> dict:
    """A variant's entry of the result from its seeds' scores (:func:`seed_scores` with ``met``)."""
    order = sorted(seeds)
    targets_met = {t: sum(seeds[s]["met"][t] for s in order) for t in seeds[order[0]]["met"]}
    summary = {
        "seeds": order,
        "per_seed": {s: seeds[s] for s in order},
        "targets_seeds_met": targets_met,
        "every_target_every_seed": all(v == len(order) for v in targets_met.values()),
    }
    for key in ("success", "time_ratio", "single_hill_time_ratio"):
        values = [seeds[s][key] for s in order if seeds[s][key] is not None]
        summary[key] = {"mean": float(np.mean(values)), "ci95": _interval(values)} if values else None
    summary["success_by_group"] = {
        g: {"mean": float(np.mean(v)), "ci95": _interval(v)}
        for g in dfs_by_group
        for v in [[seeds[s]["success_by_group"][g] for s in order]]
    }
    return summary


def _fmt(entry: dict | None, percent: bool = False) -> str:
    if entry is None:
        return "–"
    scale, unit = (100.0, " %") if percent else (1.0, "")
    low, high = entry["ci95"]
    return f"{scale * entry['mean']:.3g}{unit} [{scale * low:.3g}, {scale * high:.3g}]"


def markdown(result: dict) -> str:
    groups = list(result["dfs"]["success_by_group"])
    lines = [
        f"Success on {result['suite']} by part, mean over seeds [95 % interval]; DFS's on the same profiles first.",
        "",
        "| policy | seeds | " + " | ".join(groups) + " | all | time / DFS's | single_hill time / DFS's |",
        "|---|---|" + "---|" * (len(groups) + 3),
        "| dfs | – | "
        + " | ".join(f"{100 * result['dfs']['success_by_group'][g]:.3g} %" for g in groups)
        + f" | {100 * result['dfs']['success']:.3g} % | 1 | 1 |",
    ]
    for name, v in result["variants"].items():
        # Other algorithms' variants are named "td3 (default)" already.
        label = f"ppo ({name})" if v.get("algo", "ppo") == "ppo" else name
        lines.append(
            f"| {label} | {len(v['seeds'])} | "
            + " | ".join(_fmt(v["success_by_group"][g], percent=True) for g in groups)
            + f" | {_fmt(v['success'], percent=True)} | {_fmt(v['time_ratio'])} | {_fmt(v['single_hill_time_ratio'])} |"
        )
    for name, v in result["variants"].items():
        n = len(v["seeds"])
        lines += ["", f"{name}: targets met, seeds of {n}", "", "| target | seeds met |", "|---|---|"]
        lines += [f"| {t} | {k} of {n} |" for t, k in v["targets_seeds_met"].items()]
        missed = {
            s: [i for i, ok in scores["library_crossed"].items() if not ok] for s, scores in v["per_seed"].items()
        }
        lines.append("")
        lines.append("library profiles missed, by seed: " + "; ".join(f"{s}: {m or 'none'}" for s, m in missed.items()))
        if "robustness_open_loop" in result["dfs"]:
            lines += ["", "| robustness case | open-loop DFS | " + " | ".join(f"seed {s}" for s in v["seeds"]) + " |"]
            lines.append("|---|---|" + "---|" * n)
            for label, rate in result["dfs"]["robustness_open_loop"].items():
                row = " | ".join(f"{100 * v['per_seed'][s]['robustness'][label]:.0f} %" for s in v["seeds"])
                lines.append(f"| {label} | {100 * rate:.0f} % | {row} |")
    if "by_profile" in result:
        lines += ["", "| profile DFS crosses | runs crossing | the others' ends |", "|---|---|---|"]
        for row in result["by_profile"]:
            ends = ", ".join(f"{kind} {n}" for kind, n in row["failures"].items()) or "–"
            lines.append(f"| {row['id']} | {row['crossed']} of {row['runs']} | {ends} |")
    if "together" in result:
        t = result["together"]
        lines += [
            "",
            f"{' and '.join(t['ids'])}: crossed together by {t['crossed_all']} of {t['runs']} runs, "
            f"{t['expected_if_independent']:.1f} expected were the crossings independent",
        ]
    return "\n".join(lines)


def sweep_arguments(description: str) -> argparse.ArgumentParser:
    """The command line of a script that scores sweep folders' runs against the targets."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("out", nargs="+", help="sweep folders (rtg sweep --out); DFS's from the first holding it")
    parser.add_argument("--robustness", action="store_true", help="also run the robustness cases per seed")
    parser.add_argument("--json", metavar="FILE", help="write the result as JSON here too")
    parser.add_argument("--variant", action="append", help="only this variant (repeatable; default: all)")
    return parser


def write_json(path: str | None, result: dict) -> None:
    if path:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        Path(path).write_text(json.dumps(result, indent=1, default=str))


def main() -> None:
    parser = sweep_arguments(__doc__.splitlines()[0])
    parser.add_argument("--by-profile", action="store_true", help="also each profile DFS crosses: the runs crossing it")
    parser.add_argument("--together", action="append", metavar="ID", help="an episode id: the runs crossing all named")
    args = parser.parse_args()
    result = targets(args.out, args.robustness, args.variant, args.by_profile, args.together)
    write_json(args.json, result)
    print(markdown(result))


if __name__ == "__main__":
    main()
