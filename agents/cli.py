"""``rtg``: the one command line of rough-terrain-gym.

Every subcommand has ``--help``; long work shows a progress bar on stderr; ``--json`` prints
exactly one JSON object on stdout. Bad input ends with a one-line error and exit status 2.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any


class CLIError(Exception):
    """A user error: printed as one line, exit status 2."""


def _progress(total: int, desc: str, enabled: bool = True):
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, file=sys.stderr, disable=not enabled, leave=False)


def _parse_env_kwargs(text: str | None) -> dict[str, Any]:
    if not text:
        return {}
    try:
        value = json.loads(text)
    except json.JSONDecodeError as err:
        raise CLIError(f"--env-kwargs is not valid JSON: {err.msg} at column {err.colno}") from None
    if not isinstance(value, dict):
        raise CLIError('--env-kwargs must be a JSON object, e.g. \'{"reconfigure": "arm"}\'')
    return value


def _check_env_id(env_id: str) -> None:
    import envs

    if env_id not in envs.ENV_IDS:
        raise CLIError(f"unknown environment id {env_id!r}; choose from {list(envs.ENV_IDS)}")


def _emit(args: argparse.Namespace, payload: dict[str, Any], text: str) -> None:
    if args.json:
        print(json.dumps(payload, default=_json_default))
    else:
        print(text)


def _json_default(value: Any) -> Any:
    import numpy as np

    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"not JSON serializable: {type(value).__name__}")


# ---------------------------------------------------------------------- check
def cmd_check(args: argparse.Namespace) -> int:
    from agents.checks import check_all, format_check_table

    rows = check_all(progress=lambda total: _progress(total, "check_env", not args.json))
    failed = [r for r in rows if not r["ok"]]
    _emit(args, {"ok": not failed, "results": rows}, format_check_table(rows))
    return 1 if failed else 0


# ---------------------------------------------------------------------- evaluate
def cmd_evaluate(args: argparse.Namespace) -> int:
    from agents.evaluation import POLICIES_BY_ENV, check_policy_name, evaluate, markdown_table, stats_table

    _check_env_id(args.env_id)
    policies = args.policy or list(POLICIES_BY_ENV.get(args.env_id, ()))
    for name in policies:
        try:
            check_policy_name(name, args.env_id)
            if name.startswith("ppo:"):  # a bad model file is refused before any work starts
                from agents.artifacts import read_bundle

                path = Path(name[4:])
                read_bundle(path / "model.zip" if path.is_dir() else path)
        except ValueError as err:
            raise CLIError(str(err)) from None
    if args.episodes < 1:
        raise CLIError(f"--episodes must be at least 1, got {args.episodes}")
    kwargs = _parse_env_kwargs(args.env_kwargs)
    with _progress(args.episodes * len(policies), "episodes", not args.json) as bar:
        try:
            report = evaluate(
                args.env_id, policies, args.episodes, args.seed, kwargs, progress=bar.update, traces=args.plot_traces
            )
        except (TypeError, ValueError) as err:
            raise CLIError(str(err).splitlines()[0]) from None
    if args.plot_dir:
        from agents.plots import plot_evaluation

        report["plots"] = plot_evaluation(report, args.plot_dir)
    report.pop("traces", None)
    text = markdown_table(report) + "\n\n" + stats_table(report)
    if report.get("plots"):
        text += "\n\nplots: " + ", ".join(report["plots"])
    _emit(args, report, text)
    return 0


# ---------------------------------------------------------------------- train
def cmd_train(args: argparse.Namespace) -> int:
    from agents.artifacts import ModelFileError
    from agents.training import train

    _check_env_id(args.env_id)
    for flag, value in (("--timesteps", args.timesteps), ("--n-envs", args.n_envs), ("--threads", args.threads)):
        if value is not None and value < 1:
            raise CLIError(f"{flag} must be at least 1, got {value}")
    if args.resume is not None and not __import__("os").path.exists(args.resume):
        raise CLIError(f"--resume: {args.resume} does not exist")
    try:
        result = train(
            args.env_id,
            timesteps=args.timesteps,
            seed=args.seed,
            config_path=args.config,
            n_envs=args.n_envs,
            out=args.out,
            resume=args.resume,
            exp=args.exp,
            vec_env=args.vec_env,
            threads=args.threads,
            progress=not args.json,
            command=["rtg", *sys.argv[1:]],
        )
    except (ModelFileError, ValueError) as err:
        raise CLIError(str(err).splitlines()[0]) from None
    payload = {
        "run_dir": str(result.run_dir),
        "model": str(result.model),
        "num_timesteps": result.num_timesteps,
        "interrupted": result.interrupted,
    }
    if result.interrupted:
        text = (
            f"interrupted at {result.num_timesteps} steps; saved {result.model}\n"
            f"continue with: rtg train {args.env_id} --resume {result.run_dir}"
        )
    else:
        text = f"trained {result.num_timesteps} steps; model {result.model}"
    _emit(args, payload, text)
    return 130 if result.interrupted else 0


# ---------------------------------------------------------------------- bench
def cmd_bench(args: argparse.Namespace) -> int:
    from agents import bench

    if args.target == "reconfig":
        result = bench.bench_reconfig(mode=args.mode, poses=args.poses)
    elif args.target == "traverse":
        result = bench.bench_traverse()
    elif args.target == "plan":
        result = bench.bench_plan()
    else:  # argparse restricts the choices
        raise CLIError(f"unknown benchmark {args.target!r}")
    text = "\n".join(f"{k}: {v}" for k, v in result.items())
    _emit(args, result, text)
    return 0


# ---------------------------------------------------------------------- plan
def cmd_plan(args: argparse.Namespace) -> int:
    import time

    import numpy as np

    from envs.traverse.terrain import make_profile
    from envs.traverse.vehicle import VehicleParams
    from planners.dfs import plan_both

    try:
        profile = make_profile(args.terrain)
        params = VehicleParams.load(args.vehicle_set)
    except ValueError as err:
        raise CLIError(str(err)) from None
    if args.suspension_states:
        from agents.plots import plot_suspension_states
        from planners.dfs import DepthFirstPlanner

        if not args.plot:
            raise CLIError("--suspension-states needs --plot FILE.png")
        # The same body state for every run, moving: at speed the suspension's state matters.
        base = DepthFirstPlanner(params, profile, args.segments, args.torques, start_speed=8.0)
        runs = []
        for offset in np.linspace(-0.03, 0.03, args.suspension_states):  # wheel offsets, m
            state = base.initial_state.copy()
            state[[7, 13]] += offset  # both wheels, relative to an unchanged body...
            state[[10, 16]] += 30.0 * offset  # ...and moving: +-0.9 m/s at the extremes
            traj = DepthFirstPlanner(params, profile, args.segments, args.torques, initial_state=state).plan("max")
            runs.append((float(offset), traj))
        plot_suspension_states(args.terrain, runs, args.plot)
        payload = {
            "terrain": args.terrain,
            "plot": args.plot,
            "runs": [{"wheel_offset_m": o, **t.as_json()} for o, t in runs],
        }
        _emit(args, payload, f"{args.terrain}: {len(runs)} maximum trajectories written to {args.plot}")
        return 0
    if args.island_scan:
        from planners.dfs import island_scan

        speeds = np.arange(args.scan_from, args.scan_to + 1e-9, args.scan_step)
        with _progress(1, "island scan", not args.json):
            scan = island_scan(params, profile, speeds)
        payload = {"terrain": args.terrain, **scan}
        if args.plot:
            from agents.plots import plot_island_scan

            plot_island_scan(args.terrain, scan, args.plot)
            payload["plot"] = args.plot
        bands = "; ".join(f"{b['from']:.1f}-{b['to']:.1f} m/s ({', '.join(b['failures'])})" for b in scan["islands"])
        _emit(
            args,
            payload,
            f"{args.terrain}: {sum(scan['ok'])}/{len(speeds)} take-off speeds succeed; "
            f"islands of inadmissibility: {bands or 'none'}",
        )
        return 0
    if args.model == "point-mass":
        from planners.point_mass import time_optimal_profile

        start = time.perf_counter()
        result = time_optimal_profile(params, profile)
        payload = {
            "terrain": args.terrain,
            "model": "point-mass",
            "wall_time_s": round(time.perf_counter() - start, 3),
            **result.as_json(),
        }
        overlays = {}
        if args.compare_constrained:
            from planners.dfs import DepthFirstPlanner

            for label, constrained in (
                ("nine-DOF maximum, no slip and constant contact", True),
                ("nine-DOF maximum, slip and flight allowed", False),
            ):
                traj = DepthFirstPlanner(
                    params, profile, args.segments, args.torques, no_slip=constrained, no_flight=constrained
                ).plan("max")
                overlays[label] = traj
                payload.setdefault("nine_dof", {})[label] = traj.as_json()
        if args.plot:
            from agents.plots import plot_point_mass

            plot_point_mass(profile, result, args.plot, overlays)
            payload["plot"] = args.plot
        text = (
            f"{args.terrain}: point-mass time-optimal profile, {result.t[-1]:.2f} s to the goal, "
            f"top speed {result.v.max():.2f} m/s; slowest point of the MVC {result.mvc.min():.2f} m/s "
            f"at x = {result.x[int(np.argmin(result.mvc))]:.1f} m"
        )
        _emit(args, payload, text)
        return 0
    if args.segments < 1 or args.torques < 2:
        raise CLIError(f"--segments must be >= 1 and --torques >= 2, got {args.segments} and {args.torques}")
    with _progress(2 * args.segments, "segments", not args.json) as bar:
        result = plan_both(params, profile, args.segments, args.torques, progress=bar.update)
    payload = {
        "terrain": args.terrain,
        "segments": args.segments,
        "torques": args.torques,
        "wall_time_s": round(result["wall_time_s"], 3),
        "segment_sims": result["segment_sims"],
        "physics_steps": result["physics_steps"],
        "max": result["max"].as_json(),
        "min": result["min"].as_json(),
    }
    if args.plot:
        from agents.plots import plot_trajectories

        plot_trajectories(profile, result["max"], result["min"], args.plot)
        payload["plot"] = args.plot
    lines = [f"{args.terrain}: n = {args.segments}, m = {args.torques}, {payload['wall_time_s']:.2f} s"]
    for kind in ("max", "min"):
        tr = result[kind]
        where = "" if tr.ok else f" — stopped at segment {tr.failed_segment}, x = {tr.failed_x:.2f} m: {tr.failure}"
        lines.append(
            f"{kind}: {'reached the goal' if tr.ok else 'failed'}{where}; top speed {max(tr.v):.2f} m/s, "
            f"{sum(tr.airborne)} segments with a wheel off the ground"
        )
    _emit(args, payload, "\n".join(lines))
    return 0 if result["max"].ok and result["min"].ok else 1


# ---------------------------------------------------------------------- reproduce
def cmd_reproduce(args: argparse.Namespace) -> int:
    from agents.reproduce import format_reproduction, reproduce_srr

    with _progress(1, "reproduce", not args.json) as bar:
        result = reproduce_srr(episodes=args.episodes, plot_dir=args.plot_dir, progress=bar)
    _emit(args, result, format_reproduction(result))
    return 0


# ---------------------------------------------------------------------- compare
def cmd_compare(args: argparse.Namespace) -> int:
    from agents.compare import compare, format_comparison

    if args.episodes < 1:
        raise CLIError(f"--episodes must be at least 1, got {args.episodes}")
    total = args.episodes * (3 + 5) + 4 * 2 * (args.robustness_episodes or args.episodes)
    with _progress(total, "episodes", not args.json) as bar:
        try:
            result = compare(args.episodes, args.seed, args.plot_dir, bar, args.robustness_episodes)
        except ValueError as err:
            raise CLIError(str(err).splitlines()[0]) from None
    _emit(args, result, format_comparison(result))
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="rtg", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("check", help="run Gymnasium's and stable-baselines3's check_env on every id and variant")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_check)

    p = sub.add_parser("evaluate", help="evaluate policies on held-out terrain")
    p.add_argument("env_id", help="e.g. SRRReconfig-v0")
    p.add_argument("--policy", action="append", help="policy name (repeat); default: all references of the env")
    p.add_argument("--episodes", type=int, default=10, help="episodes per policy (default 10)")
    p.add_argument("--seed", type=int, default=0, help="first episode seed (default 0)")
    p.add_argument("--env-kwargs", help="JSON object of keyword arguments for gymnasium.make")
    p.add_argument("--plot-dir", help="write a bar chart with the intervals and per-step traces here")
    p.add_argument("--plot-traces", type=int, default=3, help="episodes per policy drawn in the trace plot")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_evaluate)

    p = sub.add_parser("train", help="train PPO with the hyperparameters of configs/ppo.yml")
    p.add_argument("env_id", help="e.g. SRRReconfig-v0")
    p.add_argument("--timesteps", type=int, help="total steps (default: the config's n_timesteps)")
    p.add_argument("--seed", type=int, default=0, help="seed of the run (default 0)")
    p.add_argument("--config", help="PPO config in rl-baselines3-zoo's format (default: configs/ppo.yml)")
    p.add_argument("--n-envs", type=int, help="parallel envs (default: the config's n_envs)")
    p.add_argument("--out", default="runs", help="folder of run folders (default runs/)")
    p.add_argument("--resume", help="a checkpoint (zip) or run folder to continue, with its step count")
    p.add_argument("--exp", default="ppo", help="experiment name in the run folder's name (default ppo)")
    p.add_argument("--vec-env", default="dummy", choices=["dummy", "subproc"], help="vector env class")
    p.add_argument("--threads", type=int, default=1, help="torch threads (default 1: fastest for small nets)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_train)

    p = sub.add_parser("bench", help="speed benchmarks")
    p.add_argument("target", choices=["reconfig", "traverse", "plan"], help="what to time")
    p.add_argument("--mode", default="both", choices=["shoulders", "arm", "both"], help="CG reconfiguration mode")
    p.add_argument("--poses", type=int, default=1024, help="measured poses to optimize (default 1024)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_bench)

    p = sub.add_parser("plan", help="maximum- and minimum-velocity trajectories by depth-first search")
    p.add_argument("terrain", help="a library name (e.g. single_hill) or a CSV path with columns x,y")
    p.add_argument("--segments", type=int, default=600, help="terrain segments n (default 600)")
    p.add_argument("--torques", type=int, default=80, help="torque levels m (default 80)")
    p.add_argument("--vehicle-set", default="passenger", help="passenger, mars_rover or a YAML path")
    p.add_argument(
        "--model",
        default="nine-dof",
        choices=["nine-dof", "point-mass"],
        help="nine-dof: the depth-first search; point-mass: Shiller and Gwo's time-optimal profile",
    )
    p.add_argument("--plot", help="write velocity-against-x and actuation plots to this PNG")
    p.add_argument(
        "--compare-constrained",
        action="store_true",
        help="with --model point-mass: also plan the nine-DOF maximum with and without no-slip/contact (Fig 45)",
    )
    p.add_argument(
        "--suspension-states",
        type=int,
        default=0,
        help="plot this many maximum trajectories from different initial suspension states (Fig 28)",
    )
    p.add_argument(
        "--island-scan",
        action="store_true",
        help="scan take-off speeds for islands of inadmissibility instead of planning",
    )
    p.add_argument("--scan-from", type=float, default=4.0, help="lowest take-off speed of the scan, m/s")
    p.add_argument("--scan-to", type=float, default=25.0, help="highest take-off speed of the scan, m/s")
    p.add_argument("--scan-step", type=float, default=0.5, help="speed step of the scan, m/s")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_plan)

    p = sub.add_parser("compare", help="the main job: shipped PPO agents against the reference policies")
    p.add_argument("--episodes", type=int, default=20, help="held-out terrains per env (default 20)")
    p.add_argument("--seed", type=int, default=0, help="first episode seed (default 0)")
    p.add_argument("--robustness-episodes", type=int, help="episodes per robustness case (default --episodes)")
    p.add_argument("--plot-dir", help="write the bar charts, traces and robustness plot here")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_compare)

    p = sub.add_parser("reproduce", help="the main job: the thesis's SRR results on our terrain suite")
    p.add_argument("--episodes", type=int, default=20, help="held-out random terrains (default 20)")
    p.add_argument("--plot-dir", help="write stability-against-distance plots here (needs matplotlib)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_reproduce)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except CLIError as err:
        print(f"rtg: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("rtg: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
