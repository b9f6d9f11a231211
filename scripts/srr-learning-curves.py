"""Learning curves of sweeps' SRR runs on a suite (srr-test-v0), with CG and the fixed pose as lines.

    python scripts/srr-learning-curves.py sweeps/srr-recipes sweeps/srr-ablations \
        --plot docs/srr-recipes/learning-curves.png --json docs/srr-recipes/learning-curves.json
    python scripts/srr-learning-curves.py sweeps/srr-reversals --suite srr-reversals-test-v0 \
        --plot docs/srr-reversals/learning-curves.png --json docs/srr-reversals/learning-curves.json

Every checkpoint of every training job (``checkpoints/step_N``, and the last model) is scored on
the whole suite. Per variant the plot shows the mean over seeds of each metric against the PPO
steps. A run that clones CG first starts from its clone, which no checkpoint holds: where the
same sweep has a ``bc`` run of the same seed (the same clone, kept by PPO at learning rate 0;
its 2,048 steps move only the observation statistics), its score is the run's point at step 0.
The JSON holds every score and, per seed and target (the ones of ``scripts/srr-targets.py``),
the first step from which the run met it at every later point.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import re
from pathlib import Path

import numpy as np

from rough_terrain_gym.agents.suites import load_suite, run_suite
from rough_terrain_gym.agents.sweep import latest_records, read_results
from rough_terrain_gym.agents.training import load_agent

SUITE = "srr-test-v0"
METRICS = ("return", "mean_stability_deg", "episode_min_stability_deg", "mean_joint_change_deg")
LABELS = {
    "return": "return",
    "mean_stability_deg": "mean stability margin (deg)",
    "episode_min_stability_deg": "an episode's minimum margin (deg)",
    "mean_joint_change_deg": "joint change per step (deg)",
}


def _targets_module():
    spec = importlib.util.spec_from_file_location("srr_targets", Path(__file__).with_name("srr-targets.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _scores(records: list[dict]) -> dict[str, float]:
    out = {m: float(np.mean([r[m] for r in records])) for m in METRICS}
    out["tipover"] = float(np.mean([r["tipover"] for r in records]))
    out["failed"] = float(np.mean([r["failure"] is not None for r in records]))
    return out


def _score(suite, policy) -> dict[str, float]:
    return _scores(run_suite(suite, policy))


def curves(outs: list[str], suite_name: str = SUITE) -> dict:
    suite = load_suite(suite_name)
    result: dict = {"suite": suite_name, "references": {}, "runs": {}}
    for out in outs:
        _add_sweep(result, out, suite)
    clones = result["runs"].get("bc", {})
    for variant, seeds in result["runs"].items():
        if variant != "bc" and variant.startswith("bc_"):
            for seed, points in seeds.items():
                if seed in clones and points[0]["step"] != 0:
                    points.insert(0, {**clones[seed][-1], "step": 0})
    result["first_met"] = _first_met(result)
    return result


def _add_sweep(result: dict, out: str, suite) -> None:
    latest = [r for r in latest_records(read_results(out)).values() if r.get("status") == "done"]
    for r in latest:
        p = r["params"]
        if suite.name not in r.get("suites", {}):
            continue  # a job of another env
        episodes = r["suites"][suite.name]["episodes"]
        if p["kind"] == "reference":
            result["references"].setdefault(p["algo"], _scores(episodes))  # deterministic: each sweep's is the same
            continue
        run_dir = Path(out) / r["run_dir"]
        points = []
        for zip_path in sorted((run_dir / "checkpoints").glob("step_*.zip")):
            step = int(re.fullmatch(r"step_(\d+)", zip_path.stem).group(1))
            points.append({"step": step, **_score(suite, load_agent(zip_path))})
        final = json.loads((run_dir / "model.json").read_text())["num_timesteps"]
        if not points or points[-1]["step"] != final:
            points.append({"step": final, **_score(suite, load_agent(run_dir / "model.zip"))})
        result["runs"].setdefault(p["variant"], {})[str(p["seed"])] = points


def _first_met(result: dict) -> dict:
    module = _targets_module()
    targets = module.TARGETS_BY_SUITE[result.get("suite", SUITE)]
    cg = result["references"]["cg"]
    out: dict = {}
    for variant, seeds in result["runs"].items():
        for seed, points in seeds.items():
            for metric, (op, fraction) in targets.items():
                if op == "report":
                    continue
                bar = 0.0 if op == "==0" else fraction * cg[metric]

                def met(value, op=op, bar=bar):
                    return module._meets(op, value, bar)

                first = None
                for k, point in enumerate(points):
                    if all(met(p[metric]) for p in points[k:]):
                        first = point["step"]
                        break
                out.setdefault(variant, {}).setdefault(metric, {})[seed] = first
    return out


def plot(result: dict, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(11, 7.5), sharex=True)
    colours = dict(zip(sorted(result["runs"]), plt.rcParams["axes.prop_cycle"].by_key()["color"]))
    for ax, metric in zip(axes.flat, METRICS):
        for name, style in (("cg", "-"), ("fixed", ":")):
            if name in result["references"]:
                ax.axhline(result["references"][name][metric], color="black", linestyle=style, label=name)
        for variant, seeds in sorted(result["runs"].items()):
            steps = sorted({p["step"] for points in seeds.values() for p in points})
            for points in seeds.values():
                ax.plot([p["step"] for p in points], [p[metric] for p in points], color=colours[variant], alpha=0.25)
            mean = [np.mean([p[metric] for points in seeds.values() for p in points if p["step"] == s]) for s in steps]
            label = f"{variant} (mean of {len(seeds)})"
            ax.plot(steps, mean, color=colours[variant], marker="o", markersize=3, label=label)
        ax.set_ylabel(LABELS[metric])
        if metric == "mean_joint_change_deg":
            ax.set_yscale("log")  # joint targets move ~25 times as much as joint moves
        ax.grid(alpha=0.3, which="both")
    for ax in axes[1]:
        ax.set_xlabel("PPO steps (after behaviour cloning, where the recipe clones)")
    axes[0, 0].legend(fontsize=8, loc="lower right")
    suite = result.get("suite", SUITE)
    fig.suptitle(f"SRRReconfig-v0 on {suite}: learning curves per recipe (thin: each seed), CG and fixed as lines")
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", nargs="+", help="sweep folders (rtg sweep --out)")
    parser.add_argument("--plot", required=True)
    parser.add_argument("--json", required=True)
    parser.add_argument("--replot", action="store_true", help="plot the scores --json holds, scoring nothing")
    parser.add_argument("--suite", default=SUITE, help=f"the suite the runs were scored on (default {SUITE})")
    args = parser.parse_args()
    if args.replot:
        result = json.loads(Path(args.json).read_text())
    else:
        result = curves(args.out, args.suite)
        Path(args.json).write_text(json.dumps(result, indent=1) + "\n")
    plot(result, args.plot)
    print(json.dumps(result["first_met"], indent=1))


if __name__ == "__main__":
    main()
