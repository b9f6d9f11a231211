"""Learning curves of a sweep's traverse runs on traverse-test-v0, with the DFS planner as lines.

    python scripts/traverse-learning-curves.py sweeps/traverse \
        --plot docs/traverse/learning-curves.png --json docs/traverse/learning-curves.json [--variant NAME ...]

Every checkpoint of every training job (``checkpoints/step_N``, and the last model) is scored on
the whole suite. Per variant the plot shows the mean over seeds against the PPO steps. The JSON
holds every score and, per seed and target (``scripts/traverse-targets.py``'s, robustness
aside), the first step from which the run met it at every later checkpoint.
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

PANELS = {
    "success": "success, whole suite",
    "library": "success, library profiles",
    "rough 0.5": "success, rough profiles at difficulty 0.5",
    "time_ratio": "time / DFS's, profiles both crossed",
}


def _targets_module():
    spec = importlib.util.spec_from_file_location("traverse_targets", Path(__file__).with_name("traverse-targets.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def run_bundles(run_dir: Path) -> list[tuple[int, Path]]:
    """A training run's checkpoints (``checkpoints/step_N.zip``) and its last model, as (PPO
    steps, bundle) in order of steps; the last model only where no checkpoint is at its step."""
    bundles = sorted((run_dir / "checkpoints").glob("step_*.zip"))
    steps = [int(re.fullmatch(r"step_(\d+)", z.stem).group(1)) for z in bundles]
    final = json.loads((run_dir / "model.json").read_text())["num_timesteps"]
    if not steps or steps[-1] != final:
        bundles.append(run_dir / "model.zip")
        steps.append(final)
    return list(zip(steps, bundles))


def curves(out: str, only: list[str] | None = None) -> dict:
    module = _targets_module()
    suite = load_suite(module.SUITE)
    latest = [r for r in latest_records(read_results(out)).values() if r.get("status") == "done"]
    dfs_record = next(r for r in latest if r["params"]["kind"] == "reference" and r["params"]["algo"] == "dfs")
    dfs = {e["id"]: e for e in dfs_record["suites"][module.SUITE]["episodes"]}
    dfs_scores = module.seed_scores(list(dfs.values()), dfs)
    result: dict = {"suite": module.SUITE, "dfs": dfs_scores, "runs": {}, "first_met": {}}
    for r in latest:
        p = r["params"]
        if p["kind"] != "train" or (only and p["variant"] not in only):
            continue
        points = []
        for step, bundle in run_bundles(Path(out) / r["run_dir"]):
            scores = module.seed_scores(run_suite(suite, load_agent(bundle)), dfs)
            scores["met"] = module._met(scores, dfs_scores["success_by_group"])
            points.append({"step": step, **scores})
        result["runs"].setdefault(p["variant"], {})[str(p["seed"])] = points
        result["first_met"].setdefault(p["variant"], {})[str(p["seed"])] = {
            target: next((pt["step"] for k, pt in enumerate(points) if all(q["met"][target] for q in points[k:])), None)
            for target in points[0]["met"]
        }
    return result


def _panel_value(point: dict, panel: str) -> float:
    if panel in point["success_by_group"]:
        return point["success_by_group"][panel]
    value = point[panel]
    return float("nan") if value is None else value


def plot(result: dict, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(11, 7.5), sharex=True)
    colours = dict(zip(sorted(result["runs"]), plt.rcParams["axes.prop_cycle"].by_key()["color"]))
    for ax, (panel, label) in zip(axes.flat, PANELS.items()):
        dfs_value = 1.0 if panel == "time_ratio" else _panel_value(result["dfs"], panel)
        ax.axhline(dfs_value, color="black", linestyle="-", label="dfs")
        if panel == "time_ratio":
            ax.axhline(1.10, color="black", linestyle=":", label="1.10 x dfs (target)")
        for variant, seeds in sorted(result["runs"].items()):
            steps = sorted({p["step"] for points in seeds.values() for p in points})
            for points in seeds.values():
                ax.plot(
                    [p["step"] for p in points],
                    [_panel_value(p, panel) for p in points],
                    color=colours[variant],
                    alpha=0.25,
                )
            mean = [
                np.nanmean([_panel_value(p, panel) for pts in seeds.values() for p in pts if p["step"] == s])
                for s in steps
            ]
            ax.plot(
                steps, mean, color=colours[variant], marker="o", markersize=3, label=f"{variant} (mean of {len(seeds)})"
            )
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("PPO steps")
    axes[0, 0].legend(fontsize=8, loc="lower right")
    axes[1, 1].legend(fontsize=8, loc="upper right")
    fig.suptitle(
        f"HighSpeedTraverse-v0 on {result['suite']}: learning curves per recipe (thin: each seed), DFS as lines"
    )
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", help="a sweep folder (rtg sweep --out)")
    parser.add_argument("--plot", required=True)
    parser.add_argument("--json", required=True)
    parser.add_argument("--replot", action="store_true", help="plot the scores --json holds, scoring nothing")
    parser.add_argument("--variant", action="append", help="only this variant (repeatable; default: all)")
    args = parser.parse_args()
    if args.replot:
        result = json.loads(Path(args.json).read_text())
    else:
        result = curves(args.out, args.variant)
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(result, indent=1) + "\n")
    plot(result, args.plot)
    print(json.dumps(result["first_met"], indent=1))


if __name__ == "__main__":
    main()
