"""Issue 14's SRR default-task targets, per training seed, from a sweep's results.

    python scripts/srr-targets.py sweeps/srr-recipes [sweeps/srr-ablations ...] [--json]

For each learned variant: per seed, the mean over srr-test-v0's episodes of each metric, against
CG's (the reference job of the same sweep), and whether every seed meets each target:
mean stability >= CG's; the mean of the episodes' minimum margins >= 95 % of CG's; no tipover;
return >= 98 % of CG's; mean joint change per step <= CG's. The interval is a 95 % percentile
bootstrap of the mean over seeds (2,000 resamples, seeded).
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


def _means(episodes: list[dict]) -> dict[str, float]:
    return {m: float(np.mean([float(e[m]) for e in episodes])) for m in TARGETS}


def _interval(values: list[float], seed: int = 0) -> list[float]:
    x = np.asarray(values)
    rng = np.random.default_rng(seed)
    boot = x[rng.integers(0, x.size, size=(2000, x.size))].mean(axis=1)
    return [float(v) for v in np.percentile(boot, [2.5, 97.5])]


def targets(outs: list[str]) -> dict:
    latest = [r for out in outs for r in latest_records(read_results(out)).values() if r.get("status") == "done"]
    cg = next(r for r in latest if r["params"]["kind"] == "reference" and r["params"]["algo"] == "cg")
    reference = _means(cg["suites"][SUITE]["episodes"])
    variants: dict[str, dict[int, dict[str, float]]] = {}
    for r in latest:
        p = r["params"]
        if p["kind"] == "train":
            variants.setdefault(p["variant"], {})[int(p["seed"])] = _means(r["suites"][SUITE]["episodes"])
    out_json = {"cg": reference, "variants": {}}
    for variant, seeds in sorted(variants.items()):
        rows = {}
        for metric, (op, fraction) in TARGETS.items():
            values = [seeds[s][metric] for s in sorted(seeds)]
            bar = 0.0 if op == "==0" else fraction * reference[metric]
            ok = [v == 0.0 if op == "==0" else (v >= bar if op == ">=" else v <= bar) for v in values]
            rows[metric] = {
                "target": op if op == "==0" else f"{op} {bar:.4g}",
                "per_seed": dict(zip(sorted(seeds), values)),
                "mean": float(np.mean(values)),
                "ci95": _interval(values),
                "ratio_to_cg": None if op == "==0" else float(np.mean(values)) / reference[metric],
                "seeds_met": int(sum(ok)),
                "every_seed": all(ok),
            }
        out_json["variants"][variant] = {"seeds": sorted(seeds), "targets": rows}
    return out_json


def markdown(result: dict) -> str:
    lines = []
    for variant, data in result["variants"].items():
        n = len(data["seeds"])
        lines.append(f"{variant} ({n} seeds): per-seed means over {SUITE}, CG's beside them")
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
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    result = targets(args.out)
    print(json.dumps(result, indent=2) if args.json else markdown(result))


if __name__ == "__main__":
    main()
