"""Early stopping on a validation suite: each traverse run's checkpoint chosen on
``traverse-val-v0``, then scored on ``traverse-test-v0`` against issue 14's targets.

    python scripts/traverse-select.py sweeps/traverse-ledges-long [--robustness] [--json FILE] [--variant NAME ...]

Per training job, every checkpoint (``checkpoints/step_N``) and the last model are run on the
validation suite (held-out rough profiles at difficulty 0.1-0.7 and ledges profiles, none of the
test suite's). The one chosen is the one that meets the most of the targets there, read the
test suite's way (success in each group >= 95 % of DFS's on the same profiles, the mean time
over the profiles both crossed <= 1.10 x DFS's), then the one nearest DFS's success over the
groups, then the fastest; on a tie, the later. Only the chosen one is run on the test suite, so
the choice never sees a scored profile. The result has ``scripts/traverse-targets.py``'s form
(``--robustness`` runs its cases on the chosen bundle), with each seed's chosen step and
validation scores beside it; for comparison, the last model's test scores from the sweep and
those of the run's ``best.*`` (the EvalCallback's choice: the best mean return on its own 10
episodes of the training distribution, at each evaluation).
"""

from __future__ import annotations

import importlib.util
import json
from collections import defaultdict
from pathlib import Path

import numpy as np

from rough_terrain_gym.agents.suites import Suite, load_suite, run_suite
from rough_terrain_gym.agents.sweep import latest_records, read_results
from rough_terrain_gym.agents.training import load_agent

VALIDATION = "traverse-val-v0"


def _script(name: str):
    spec = importlib.util.spec_from_file_location(name.replace("-", "_"), Path(__file__).with_name(f"{name}.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _group(episode: dict) -> str:
    return f"{episode['feature']} {episode['difficulty']:g}"


def validation_scores(records: list[dict], suite: Suite, success_fraction: float, time_ratio: float) -> dict:
    """One bundle's scores on the validation suite and the rank that chooses among a run's:
    (targets met, mean over groups of success over DFS's capped at 1, minus the time ratio)."""
    dfs = {ep.id: ep.dfs for ep in suite.episodes}
    groups: dict[str, list[bool]] = defaultdict(list)
    dfs_groups: dict[str, list[bool]] = defaultdict(list)
    for r in records:
        groups[_group(r)].append(bool(r["success"]))
        dfs_groups[_group(r)].append(dfs[r["id"]].feasible)
    success = {g: float(np.mean(v)) for g, v in sorted(groups.items())}
    dfs_success = {g: float(np.mean(v)) for g, v in sorted(dfs_groups.items())}
    pairs = [(r["time_s"], dfs[r["id"]].time_s) for r in records if r["success"] and dfs[r["id"]].feasible]
    ratio = sum(a for a, _ in pairs) / sum(b for _, b in pairs) if pairs else None
    met = {g: success[g] >= success_fraction * dfs_success[g] - 1e-12 for g in success}
    met["time"] = ratio is not None and ratio <= time_ratio
    closeness = float(np.mean([min(1.0, success[g] / dfs_success[g]) for g in success if dfs_success[g] > 0]))
    return {
        "success_by_group": success,
        "time_ratio": ratio,
        "targets_met": int(sum(met.values())),
        "rank": [int(sum(met.values())), closeness, -(ratio if ratio is not None else float("inf"))],
    }


def choose(points: list[dict]) -> dict:
    """The point (``step``, ``validation``) of the best rank; on a tie, the later step."""
    return max(points, key=lambda p: (p["validation"]["rank"], p["step"]))


def select(outs: list[str], with_robustness: bool = False, only: list[str] | None = None) -> dict:
    targets = _script("traverse-targets")
    curves = _script("traverse-learning-curves")
    validation, test = load_suite(VALIDATION), load_suite(targets.SUITE)
    latest = [
        (out, r)
        for out in outs
        for r in latest_records(read_results(out)).values()
        if r.get("status") == "done" and targets.SUITE in r.get("suites", {})
    ]
    dfs_record = next(r for _, r in latest if r["params"]["kind"] == "reference" and r["params"]["algo"] == "dfs")
    dfs = {e["id"]: e for e in dfs_record["suites"][targets.SUITE]["episodes"]}
    dfs_scores = targets.seed_scores(list(dfs.values()), dfs)
    dfs_by_group = dfs_scores["success_by_group"]
    val_dfs: dict[str, list[bool]] = defaultdict(list)
    for ep in validation.episodes:
        val_dfs[_group({"feature": ep.feature, "difficulty": ep.difficulty})].append(ep.dfs.feasible)
    result: dict = {
        "suite": targets.SUITE,
        "validation_suite": VALIDATION,
        "dfs": {"success": dfs_scores["success"], "success_by_group": dfs_by_group},
        "validation_dfs": {g: float(np.mean(v)) for g, v in sorted(val_dfs.items())},
    }
    chosen_by_variant: dict[str, dict[int, dict]] = defaultdict(dict)
    last_by_variant: dict[str, dict[int, dict]] = defaultdict(dict)
    callback_by_variant: dict[str, dict[int, dict]] = defaultdict(dict)
    for out, r in latest:
        p = r["params"]
        if p["kind"] != "train" or (only and p["variant"] not in only):
            continue
        points = []
        for step, bundle in curves.run_bundles(Path(out) / r["run_dir"]):
            records = run_suite(validation, load_agent(bundle))
            scores = validation_scores(records, validation, targets.SUCCESS_FRACTION, targets.TIME_RATIO)
            points.append({"step": step, "bundle": str(bundle), "validation": scores})
        chosen = choose(points)
        scores = targets.seed_scores(run_suite(test, load_agent(Path(chosen["bundle"]))), dfs)
        if with_robustness:
            scores["robustness"] = targets.robustness_rates(chosen["bundle"])
        scores["met"] = targets._met(scores, dfs_by_group)
        scores["chosen_step"] = chosen["step"]
        scores["validation"] = [{"step": q["step"], **q["validation"]} for q in points]
        chosen_by_variant[p["variant"]][int(p["seed"])] = scores
        last = targets.seed_scores(r["suites"][targets.SUITE]["episodes"], dfs)
        last["met"] = targets._met(last, dfs_by_group)
        last_by_variant[p["variant"]][int(p["seed"])] = last
        best = Path(out) / r["run_dir"] / "best.zip"
        if best.is_file():
            callback = targets.seed_scores(run_suite(test, load_agent(best)), dfs)
            callback["met"] = targets._met(callback, dfs_by_group)
            callback_by_variant[p["variant"]][int(p["seed"])] = callback
    result["variants"] = {
        name: {
            **targets.summarize(seeds, dfs_by_group),
            "last_model": targets.summarize(last_by_variant[name], dfs_by_group),
            **(
                {"eval_callback_best": targets.summarize(callback_by_variant[name], dfs_by_group)}
                if sorted(callback_by_variant[name]) == sorted(seeds)
                else {}
            ),
        }
        for name, seeds in sorted(chosen_by_variant.items())
    }
    return result


def markdown(result: dict) -> str:
    targets = _script("traverse-targets")
    lines = [targets.markdown(result), ""]
    for name, v in result["variants"].items():
        steps = ", ".join(f"seed {s}: {v['per_seed'][s]['chosen_step']:,}" for s in v["seeds"])
        lines.append(f"{name}: chosen on {result['validation_suite']} at {steps}")
        others = [("the last model's", v["last_model"])]
        if "eval_callback_best" in v:
            others.append(("the EvalCallback's best.*", v["eval_callback_best"]))
        lines.append("targets met, seeds of the chosen against " + " and ".join(label for label, _ in others) + ":")
        for target, k in v["targets_seeds_met"].items():
            against = " and ".join(str(o["targets_seeds_met"].get(target, "–")) for _, o in others)
            lines.append(f"  {target}: {k} against {against}")
        success = " and ".join(f"{100 * o['success']['mean']:.3g} %" for _, o in others)
        lines.append(f"  whole suite: {100 * v['success']['mean']:.3g} % against {success}")
    return "\n".join(lines)


def main() -> None:
    targets = _script("traverse-targets")
    parser = targets.sweep_arguments(__doc__.splitlines()[0])
    parser.add_argument("--replot", action="store_true", help="print the result --json holds, running nothing")
    args = parser.parse_args()
    if args.replot:
        result = json.loads(Path(args.json).read_text())
        for v in result["variants"].values():  # JSON keys are strings; the seeds are ints
            for summary in (v, v["last_model"], v.get("eval_callback_best", {"per_seed": {}})):
                summary["per_seed"] = {int(seed): scores for seed, scores in summary["per_seed"].items()}
        print(markdown(result))
        return
    result = select(args.out, args.robustness, args.variant)
    targets.write_json(args.json, result)
    print(markdown(result))


if __name__ == "__main__":
    main()
