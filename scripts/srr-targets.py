"""Issue 14's SRR targets, per training seed, from a sweep's results.

    python scripts/srr-targets.py sweeps/srr-recipes [sweeps/srr-ablations ...] [--json]
    python scripts/srr-targets.py sweeps/srr-reversals --suite srr-reversals-test-v0

For each learned variant: per seed, the mean over the suite's episodes of each metric, against
CG's (the reference job of the first sweep), and whether every seed meets each target. On
srr-test-v0 (the default task): mean stability >= CG's; the mean of the episodes' minimum
margins >= 95 % of CG's; no tipover; return >= 98 % of CG's; mean joint change per step <= CG's.
On srr-reversals-test-v0 (the task where sequence matters): tipovers, and failures of any
kind, <= half of CG's; the mean of the episodes' minimum margins > CG's; return > CG's. The
interval is a 95 % percentile bootstrap of the mean over seeds (2,000 resamples, seeded).
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from rough_terrain_gym.agents.sweep import latest_records, read_results

SUITE = "srr-test-v0"
TARGETS = {
    # metric: (comparison, fraction of CG's value)
    "mean_stability_deg": (">=", 1.0),
    "episode_min_stability_deg": (">=", 0.95),
    "tipover": ("==0", None),
    "return": (">=", 0.98),
    "mean_joint_change_deg": ("<=", 1.0),
}
TARGETS_BY_SUITE = {
    SUITE: TARGETS,
    "srr-reversals-test-v0": {
        "tipover": ("<=", 0.5),
        "failed": ("<=", 0.5),
        "episode_min_stability_deg": (">", 1.0),
        "return": (">", 1.0),
        "mean_joint_change_deg": ("report", None),
    },
}


def _value(episode: dict, metric: str) -> float:
    return float(episode["failure"] is not None) if metric == "failed" else float(episode[metric])


def _means(episodes: list[dict], targets: dict = TARGETS) -> dict[str, float]:
    return {m: float(np.mean([_value(e, m) for e in episodes])) for m in targets}


def _meets(op: str, value: float, bar: float) -> bool:
    return {
        "==0": value == 0.0,
        ">=": value >= bar,
        ">": value > bar,
        "<=": value <= bar,
        "report": True,
    }[op]


def _interval(values: list[float], seed: int = 0) -> list[float]:
    x = np.asarray(values)
    rng = np.random.default_rng(seed)
    boot = x[rng.integers(0, x.size, size=(2000, x.size))].mean(axis=1)
    return [float(v) for v in np.percentile(boot, [2.5, 97.5])]


def targets(outs: list[str], suite: str = SUITE) -> dict:
    wanted = TARGETS_BY_SUITE[suite]
    latest = [
        r
        for out in outs
        for r in latest_records(read_results(out)).values()
        if r.get("status") == "done" and suite in r.get("suites", {})  # a sweep may score other envs too
    ]
    cg = next(r for r in latest if r["params"]["kind"] == "reference" and r["params"]["algo"] == "cg")
    reference = _means(cg["suites"][suite]["episodes"], wanted)
    variants: dict[str, dict[int, dict[str, float]]] = {}
    for r in latest:
        p = r["params"]
        if p["kind"] == "train":
            name = p["variant"] if p["algo"] == "ppo" else f"{p['algo']} ({p['variant']})"
            variants.setdefault(name, {})[int(p["seed"])] = _means(r["suites"][suite]["episodes"], wanted)
    out_json = {"suite": suite, "cg": reference, "variants": {}}
    for variant, seeds in sorted(variants.items()):
        rows = {}
        for metric, (op, fraction) in wanted.items():
            values = [seeds[s][metric] for s in sorted(seeds)]
            bar = 0.0 if op in ("==0", "report") else fraction * reference[metric]
            ok = [_meets(op, v, bar) for v in values]
            rows[metric] = {
                "target": op if op in ("==0", "report") else f"{op} {bar:.4g}",
                "per_seed": dict(zip(sorted(seeds), values)),
                "mean": float(np.mean(values)),
                "ci95": _interval(values),
                "ratio_to_cg": float(np.mean(values)) / reference[metric] if reference[metric] > 0 else None,
                "seeds_met": int(sum(ok)),
                "every_seed": all(ok),
            }
        out_json["variants"][variant] = {"seeds": sorted(seeds), "targets": rows}
    return out_json


def markdown(result: dict) -> str:
    lines = []
    for variant, data in result["variants"].items():
        n = len(data["seeds"])
        lines.append(f"{variant} ({n} seeds): per-seed means over {result['suite']}, CG's beside them")
        lines.append("")
        header = "| target | CG | mean over seeds [95 % interval] | of CG's | lowest / highest seed | seeds met |"
        lines.append(header)
        lines.append("|---|---|---|---|---|---|")
        for metric, row in data["targets"].items():
            values = list(row["per_seed"].values())
            ratio = "–" if row["ratio_to_cg"] is None else f"{100 * row['ratio_to_cg']:.2f} %"
            lines.append(
                f"| {metric} {row['target']} | {result['cg'][metric]:.4g} | {row['mean']:.4g} "
                f"[{row['ci95'][0]:.4g}, {row['ci95'][1]:.4g}] | {ratio} | {min(values):.4g} / {max(values):.4g} "
                f"| {row['seeds_met']} of {n} |"
            )
        lines.append("")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", nargs="+", help="sweep folders (rtg sweep --out); CG's from the first")
    parser.add_argument("--suite", default=SUITE, choices=sorted(TARGETS_BY_SUITE))
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    result = targets(args.out, args.suite)
    print(json.dumps(result, indent=2) if args.json else markdown(result))


if __name__ == "__main__":
    main()
