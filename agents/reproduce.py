"""The main job: the thesis's Chapter 2 results (§2.7) reproduced on our terrain suite.

* Fig 17: shoulder and arm reconfiguration (CG) against the fixed configuration on the
  hillside and on held-out rough terrain: average stability gain and minimum margin.
* Fig 18: arm-only reconfiguration against the fixed configuration.
* Fig 19: the steepening forward descent: the fixed rover tips over, the reconfiguring one
  survives with its shoulders open and its arm back and low.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from rough_terrain_gym import envs  # noqa: F401  (registers the ids)
from rough_terrain_gym.agents.evaluation import make_policy

SUITE_DIFFICULTY = 0.8
"""Difficulty of the held-out random terrains of the suite: the fixed rover comes within a few
degrees of tipover on them, as on the thesis's representative terrain."""


def trace(env_kwargs: dict[str, Any], policy: str, seed: int = 0) -> dict[str, Any]:
    """One episode's per-step record: x, minimum stability (deg), joints (deg); and its end."""
    env = gym.make("SRRReconfig-v0", **env_kwargs)
    pol = make_policy(policy, env)
    obs, info = env.reset(seed=seed)
    xs, stab, joints = [], [], []
    while True:
        obs, _r, terminated, truncated, info = env.step(pol.predict(obs, deterministic=True)[0])
        xs.append(info["x"])
        stab.append(info["min_stability_deg"])
        joints.append(np.degrees(info["joints"]))
        if terminated or truncated:
            break
    env.close()
    return {"x": xs, "min_stability_deg": stab, "joints_deg": np.array(joints).tolist(), "failure": info["failure"]}


def _compare(traces: dict[str, list[dict[str, Any]]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for name, runs in traces.items():
        out[name] = {
            "mean_stability_deg": float(np.mean([np.mean(r["min_stability_deg"]) for r in runs])),
            "min_stability_deg": float(np.min([np.min(r["min_stability_deg"]) for r in runs])),
            "tipovers": sum(r["failure"] == "tipover" for r in runs),
            "failures": sum(r["failure"] is not None for r in runs),
        }
    out["gain_percent"] = 100.0 * (out["cg"]["mean_stability_deg"] / out["fixed"]["mean_stability_deg"] - 1.0)
    return out


def reproduce_srr(
    episodes: int = 20, plot_dir: str | None = None, progress: Any = None, difficulty: float = SUITE_DIFFICULTY
) -> dict[str, Any]:
    """Run every comparison; returns the numbers behind the README's SRR table.

    ``difficulty`` is that of the held-out random terrains (the scenarios have none): the
    suite's 0.8 by default; the env's own default is 0.7.
    ``plot_dir`` is made (with its parents) before any episode runs; OSError where it cannot be.
    """
    if episodes < 1:
        raise ValueError(f"episodes must be at least 1, got {episodes}")
    if not (isinstance(difficulty, (int, float)) and 0.0 <= difficulty <= 1.0):
        raise ValueError(f"difficulty must lie in [0, 1], got {difficulty!r}")
    difficulty = float(difficulty)
    if plot_dir is not None:
        Path(plot_dir).mkdir(parents=True, exist_ok=True)
    cases = {
        "hillside, shoulders+arm": ({"terrain": "hillside", "reconfigure": "both"}, [0]),
        "hillside, shoulders only": ({"terrain": "hillside", "reconfigure": "shoulders"}, [0]),
        "hillside, arm only": ({"terrain": "hillside", "reconfigure": "arm"}, [0]),
        "ditch then hill, shoulders+arm": ({"terrain": "ditch_hill", "reconfigure": "both"}, [0]),
        "rough (held out), shoulders+arm": (
            {"difficulty": difficulty, "terrain_split": "test", "reconfigure": "both"},
            list(range(episodes)),
        ),
        "rough (held out), arm only": (
            {"difficulty": difficulty, "terrain_split": "test", "reconfigure": "arm"},
            list(range(episodes)),
        ),
        "forward descent, shoulders+arm": ({"terrain": "forward_descent", "reconfigure": "both"}, [0]),
    }
    if progress is not None:
        progress.total = sum(2 * len(seeds) for _kw, seeds in cases.values())
        progress.refresh()
    result: dict[str, Any] = {"episodes": episodes, "suite_difficulty": difficulty, "cases": {}}
    kept: dict[str, dict[str, list[dict[str, Any]]]] = {}
    for label, (kwargs, seeds) in cases.items():
        traces: dict[str, list[dict[str, Any]]] = {"fixed": [], "cg": []}
        for policy in traces:
            for seed in seeds:
                traces[policy].append(trace(kwargs, policy, seed))
                if progress is not None:
                    progress.update(1)
        entry = _compare(traces)
        entry["env_kwargs"] = kwargs
        if label.startswith("forward descent"):
            final = traces["cg"][0]["joints_deg"][-1]
            entry["cg_final_joints_deg"] = [round(v, 1) + 0.0 for v in final]  # + 0.0: no "-0"
        result["cases"][label] = entry
        kept[label] = traces
    if plot_dir is not None:
        result["plots"] = _plots(kept, Path(plot_dir))
    return result


def _plots(kept: dict[str, dict[str, list[dict[str, Any]]]], out: Path) -> list[str]:
    from rough_terrain_gym.agents.plots import plot_srr_stability

    out.mkdir(parents=True, exist_ok=True)
    return [plot_srr_stability(kept, str(out / "srr_stability.png"))]


def format_reproduction(result: dict[str, Any]) -> str:
    lines = [
        "| case | fixed mean (deg) | CG mean (deg) | gain | fixed min (deg) | CG min (deg) | tipovers fixed / CG |",
        "|---|---|---|---|---|---|---|",
    ]
    for label, e in result["cases"].items():
        f, c = e["fixed"], e["cg"]
        lines.append(
            f"| {label} | {f['mean_stability_deg']:.1f} | {c['mean_stability_deg']:.1f} | {e['gain_percent']:+.1f}% | "
            f"{f['min_stability_deg']:.1f} | {c['min_stability_deg']:.1f} | {f['tipovers']} / {c['tipovers']} |"
        )
    descent = result["cases"].get("forward descent, shoulders+arm")
    if descent is not None:
        j = descent["cg_final_joints_deg"]
        lines.append("")
        lines.append(
            f"Forward descent, CG's final joints: shoulders {j[0]:.0f} / {j[1]:.0f} deg (nominal 67.5), "
            f"arm yaw {j[2]:.0f}, shoulder {j[3]:.0f}, elbow {j[4]:.0f} deg (nominal 0 / 90 / 90)."
        )
    return "\n".join(lines)
