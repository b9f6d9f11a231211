"""``rtg``: the one command line of rough-terrain-gym.

Every subcommand has ``--help``; long work shows a progress bar on stderr; ``--json`` prints
exactly one JSON object on stdout. Bad input ends with a one-line error ``rtg: error: ...`` on
stderr and exit status 2, never a traceback, and every value and output location is checked
before any work starts: a run does not die at its end because its plot cannot be written.

Output locations: a ``--plot-dir`` or ``--video`` folder that does not exist is created with its
parents; one that is a file, lies under a file, or cannot be written in is refused. A ``--plot``
file's folder is treated the same; the file must be a ``.png``, ``.pdf`` or ``.svg`` name (a name
without an extension gets ``.png``, as matplotlib does) and the path reported is the one
written. Seeds are ints in [0, 2**32 - 1].
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any


class CLIError(Exception):
    """A user error: printed as one line, exit status 2."""


class _Parser(argparse.ArgumentParser):
    """argparse's own errors (a missing argument, ``--seed abc``) as one line too, not usage and error."""

    def error(self, message: str):  # type: ignore[override]
        raise CLIError(f"{message} (see {self.prog} --help)")


class _ListFormatter(argparse.HelpFormatter):
    """argparse's help, but text laid out in lines by hand (an epilog's list) is kept as written;
    a one-line description is wrapped to the terminal as usual."""

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        if "\n" in text:
            return "".join(indent + line for line in text.splitlines(keepends=True))
        return super()._fill_text(text, width, indent)


class _Subcommands(argparse._SubParsersAction):
    """Subcommands whose own ``--help`` opens with the line that ``rtg --help`` lists them by
    (argparse leaves a subcommand's description empty unless it is given)."""

    def add_parser(self, name: str, **kwargs: Any) -> argparse.ArgumentParser:
        summary = kwargs.get("help")
        if summary and kwargs.get("description") is None:
            kwargs["description"] = summary[0].upper() + summary[1:] + "."
        return super().add_parser(name, **kwargs)


SEED_MAX = 2**32 - 1
"""The largest seed: Gymnasium's ``reset`` takes any int >= 0, but NumPy's legacy seeding and
stable-baselines3's ``set_random_seed``, which a training run's seed goes through, stop at
2**32 - 1; one range for every seed flag."""
MAX_SEGMENTS = 100_000
"""``rtg plan --segments`` at most (the default is 600; the planner keeps a state per segment)."""
MAX_TORQUES = 10_000
"""``rtg plan --torques`` at most (the default is 80)."""
MAX_SCAN_SPEEDS = 1000
"""Take-off speeds of one ``rtg plan --island-scan`` at most (the default scan has 43)."""
MAX_SUSPENSION_STATES = 100
"""``rtg plan --suspension-states`` at most: each is a full maximum-trajectory search."""
MAX_BODY_SPEEDS = 100
"""Speeds of one ``rtg plan --body-speeds`` at most: each is a full maximum-trajectory search."""
MAX_BODY_SPEED = 60.0
"""``rtg plan --body-speeds`` values at most, m/s: three times the Table 1 car's top speed over
single_hill (21 m/s); far faster, the first step is a launch, not a drive."""
MAX_BETWEEN = 200
"""``rtg plan --between`` at most: each profile is a full simulation of the traverse."""
MAX_POSES = 100_000
"""``rtg bench reconfig --poses`` at most (the default is 1024; each pose is an env step)."""
MAX_VECTOR_ENVS = 16_384
"""``rtg bench reconfig --vector-sizes`` at most: each env holds its own 0.73 MB terrain."""
MAX_VECTOR_STEPS = 10_000_000
"""``rtg bench reconfig --vector-steps`` at most."""
MAX_TRACE_EPISODES = 50
"""``rtg evaluate --plot-traces`` at most: one panel an episode, stacked (matplotlib's Agg refuses
an image over 2**16 pixels a side, which 186 panels of the traverse's traces pass)."""


def _first_line(err: BaseException) -> str:
    text = str(err).strip()
    return text.splitlines()[0] if text else type(err).__name__


def _check_int(flag: str, value: int, low: int, high: int | None = None) -> None:
    """Refuse ``value`` outside [low, high]."""
    if value < low:
        raise CLIError(f"{flag} must be at least {low}, got {value}")
    if high is not None and value > high:
        raise CLIError(f"{flag} must be at most {high}, got {value}")


def _check_seed(flag: str, value: int) -> None:
    """Every seed flag (but ``rtg train``'s): an int in [0, 2**32 - 1]."""
    if not 0 <= value <= SEED_MAX:
        raise CLIError(f"{flag} must be an int in [0, 2**32 - 1 = {SEED_MAX}], got {value}")


def _check_finite(flag: str, value: float) -> None:
    if not math.isfinite(value):
        raise CLIError(f"{flag} must be a finite number, got {value}")


def _probe_write(flag: str, folder: Path) -> None:
    """Create and remove a file in ``folder``: the only test that holds for root too (root ignores
    permission bits, so ``os.access`` says yes where a read-only mount says no)."""
    try:
        fd, name = tempfile.mkstemp(prefix=".rtg-write-test-", dir=folder)
    except OSError as err:
        raise CLIError(f"{flag}: cannot write in {folder}: {err.strerror or _first_line(err)}") from None
    os.close(fd)
    os.unlink(name)


def _output_dir(flag: str, path: str) -> str:
    """Check, before any work, that the folder ``path`` can be written in: create it (with its
    parents) if it does not exist; refuse a file, a path under a file, or a folder that cannot be
    written in. Returns ``path``."""
    if not path:
        raise CLIError(f"{flag} must not be empty")
    folder = Path(path)
    if folder.exists() and not folder.is_dir():
        raise CLIError(f"{flag}: {path} is a file, not a directory")
    for above in folder.parents:  # the nearest existing folder above must be one
        if above.exists():
            if not above.is_dir():
                raise CLIError(f"{flag}: cannot create {path}: {above} is a file, not a directory")
            break
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise CLIError(f"{flag}: cannot create directory {path}: {err.strerror or _first_line(err)}") from None
    _probe_write(flag, folder)
    return path


def _output_file(flag: str, path: str) -> str:
    """Check, before any work, that the plot file ``path`` can be written (its folder as
    :func:`_output_dir`). Returns the path that the plot will be written to: ``path``, or
    ``path.png`` where ``path`` has no extension."""
    from rough_terrain_gym.agents.plots import PLOT_FORMATS, plot_path

    if not path:
        raise CLIError(f"{flag} must not be empty")
    if path.endswith(("/", os.sep)) or Path(path).is_dir():
        raise CLIError(f"{flag} takes a file name, got the directory {path}; e.g. {flag} {Path(path) / 'plot.png'}")
    written = plot_path(path)
    extension = os.path.splitext(written)[1][1:].lower()
    if extension not in PLOT_FORMATS:
        kinds = ", ".join(f".{k}" for k in PLOT_FORMATS)
        raise CLIError(f"{flag}: cannot write a {extension!r} file; give a name ending in {kinds}, got {path}")
    target = Path(written)
    if target.is_dir():
        raise CLIError(f"{flag}: {written} is a directory")
    _output_dir(flag, str(target.parent))
    if target.exists():
        try:  # append mode: opening changes nothing
            with open(target, "ab"):
                pass
        except OSError as err:
            raise CLIError(f"{flag}: cannot write {written}: {err.strerror or _first_line(err)}") from None
    return written


def _needs_matplotlib(flag: str) -> None:
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        raise CLIError(f"{flag} needs matplotlib: pip install 'rough-terrain-gym[plot]'") from None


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


def _check_env_id(env_id: str) -> str:
    """The registry's name of an id given as ``rough_terrain_gym:ID`` or ``ID``."""
    from rough_terrain_gym import envs

    try:
        return envs.registered_id(env_id)
    except ValueError as err:
        raise CLIError(str(err)) from None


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
    from rough_terrain_gym.agents.checks import check_all, format_check_table, import_locations

    where = import_locations()
    if where["elsewhere"]:
        raise CLIError(
            f"rough_terrain_gym at {where['package']} resolves {', '.join(where['elsewhere'])} elsewhere "
            f"({where['parts']}): another install or a folder on sys.path shadows it"
        )
    rows = check_all(progress=lambda total: _progress(total, "check_env", not args.json))
    failed = [r for r in rows if not r["ok"]]
    text = f"rough_terrain_gym imported from {where['package']}\n\n" + format_check_table(rows)
    _emit(args, {"ok": not failed, "imported_from": where, "results": rows}, text)
    return 1 if failed else 0


# ---------------------------------------------------------------------- evaluate
EVALUATE_EPISODES = 10
"""``rtg evaluate --episodes`` by default."""


def _evaluate_policies(args: argparse.Namespace, env_id: str) -> list[str]:
    """``--policy`` (default: every policy of ``env_id``), each name checked and each ALGO:PATH
    model read as loading reads it, before any work starts."""
    from rough_terrain_gym.agents.evaluation import POLICIES_BY_ENV, check_policy_name, learned_prefix

    policies = args.policy or list(POLICIES_BY_ENV.get(env_id, ()))
    for name in policies:
        try:
            check_policy_name(name, env_id)
            prefix = learned_prefix(name)
            if prefix is not None:  # a bad model file is refused before any work starts
                from rough_terrain_gym.agents.artifacts import read_bundle

                path = Path(name[len(prefix) + 1 :])
                read_bundle(path / "model.zip" if path.is_dir() else path)
        except ValueError as err:
            raise CLIError(str(err)) from None
    return policies


def _evaluate_suite(args: argparse.Namespace) -> int:
    """``rtg evaluate --suite NAME``: the suite's frozen episodes instead of seeds."""
    from rough_terrain_gym.agents.suites import evaluate_suite, load_suite, suite_tables

    try:
        suite = load_suite(args.suite)
    except ValueError as err:
        raise CLIError(_first_line(err)) from None
    if args.env_id is not None and _check_env_id(args.env_id) != suite.env:
        raise CLIError(f"--suite {suite.name} is a suite of {suite.env}, not of {args.env_id}; leave ENV_ID out")
    fixed = {
        "--episodes": args.episodes,
        "--seed": args.seed,
        "--env-kwargs": args.env_kwargs,
        "--plot-dir": args.plot_dir,
        "--video": args.video,
    }
    for flag, value in fixed.items():
        if value is not None:
            raise CLIError(f"--suite fixes the episodes and the env kwargs, and draws no plots or videos: drop {flag}")
    policies = _evaluate_policies(args, suite.env)
    with _progress(len(suite.episodes) * len(policies), "episodes", not args.json) as bar:
        try:
            report = evaluate_suite(suite, policies, progress=bar.update)
        except (TypeError, ValueError) as err:
            raise CLIError(_first_line(err)) from None
    _emit(args, report, suite_tables(report))
    return 0


def cmd_evaluate(args: argparse.Namespace) -> int:
    from rough_terrain_gym.agents.evaluation import check_video_support, evaluate, markdown_table, stats_table

    if args.suite is not None:
        return _evaluate_suite(args)
    if args.env_id is None:
        raise CLIError("evaluate needs an ENV_ID or --suite NAME")
    args.env_id = _check_env_id(args.env_id)
    policies = _evaluate_policies(args, args.env_id)
    args.episodes = EVALUATE_EPISODES if args.episodes is None else args.episodes
    args.seed = 0 if args.seed is None else args.seed
    _check_int("--episodes", args.episodes, 1)
    _check_seed("--seed", args.seed)
    _check_int("--plot-traces", args.plot_traces, 0, MAX_TRACE_EPISODES)
    _check_int("--video-episodes", args.video_episodes, 1)
    kwargs = _parse_env_kwargs(args.env_kwargs)
    if args.video is not None:
        if kwargs.get("render_mode", "rgb_array") != "rgb_array":
            raise CLIError(
                f"--video records rgb_array frames: drop render_mode {kwargs['render_mode']!r} from --env-kwargs"
            )
        try:
            check_video_support("--video")
        except ImportError as err:
            raise CLIError(str(err)) from None
    if args.plot_dir is not None:  # last: they create the folders
        _needs_matplotlib("--plot-dir")
        _output_dir("--plot-dir", args.plot_dir)
    if args.video is not None:
        _output_dir("--video", args.video)
    traces = args.plot_traces if args.plot_dir is not None else 0
    with _progress(args.episodes * len(policies), "episodes", not args.json) as bar:
        try:
            report = evaluate(
                args.env_id,
                policies,
                args.episodes,
                args.seed,
                kwargs,
                progress=bar.update,
                traces=traces,
                video_dir=args.video,
                video_episodes=args.video_episodes,
            )
        except (TypeError, ValueError) as err:
            raise CLIError(str(err).splitlines()[0]) from None
        except OSError as err:  # a video that could not be written (a full disk, ffmpeg failing)
            raise CLIError(_first_line(err)) from None
    if args.plot_dir is not None:
        from rough_terrain_gym.agents.plots import plot_evaluation

        report["plots"] = plot_evaluation(report, args.plot_dir)
    report.pop("traces", None)
    text = markdown_table(report) + "\n\n" + stats_table(report)
    if report.get("plots"):
        text += "\n\nplots: " + ", ".join(report["plots"])
    if report.get("videos"):
        text += "\n\nvideos: " + ", ".join(v for paths in report["videos"].values() for v in paths)
    _emit(args, report, text)
    return 0


# ---------------------------------------------------------------------- train
def cmd_train(args: argparse.Namespace) -> int:
    from rough_terrain_gym.agents.artifacts import ModelFileError
    from rough_terrain_gym.agents.training import train

    args.env_id = _check_env_id(args.env_id)
    try:  # train() checks every argument, file and output folder before it starts work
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
            start_method=args.start_method,
            threads=args.threads,
            algo=args.algo,
            progress=not args.json,
            command=["rtg", *sys.argv[1:]],
        )
    except (ModelFileError, ValueError) as err:
        raise CLIError(str(err).splitlines()[0]) from None
    except ConnectionError as err:  # a --vec-env subproc worker died; it printed its own error
        raise CLIError(f"a subprocess worker stopped ({err}); its error is printed above") from None
    except OSError as err:  # a full disk or a lost mount mid-run (TrainingStopped), said in one line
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
def _vector_sizes(text: str) -> tuple[int, ...]:
    """``--vector-sizes``: comma-separated numbers of envs, or ``none``."""
    if text.strip().lower() == "none":
        return ()
    try:
        sizes = tuple(int(part) for part in text.split(","))
    except ValueError:
        raise CLIError(f"--vector-sizes must be numbers of envs joined by commas or 'none', got {text!r:.80}") from None
    for size in sizes:
        _check_int("--vector-sizes", size, 1, MAX_VECTOR_ENVS)
    return sizes


def cmd_bench(args: argparse.Namespace) -> int:
    from rough_terrain_gym.agents import bench

    _check_int("--poses", args.poses, 1, MAX_POSES)  # every target: a bad flag is refused, never ignored
    sizes = _vector_sizes(args.vector_sizes)
    _check_int("--vector-steps", args.vector_steps, 1, MAX_VECTOR_STEPS)
    if args.target == "reconfig":
        result = bench.bench_reconfig(mode=args.mode, poses=args.poses)
        if sizes:
            from rough_terrain_gym.agents.bench_vector import bench_vector

            result["vector_env"] = bench_vector(sizes, env_steps=args.vector_steps)
    elif args.target == "traverse":
        result = bench.bench_traverse()
    elif args.target == "plan":
        result = bench.bench_plan()
    elif args.target == "train":
        result = bench.bench_train()
    elif args.target == "sweep":
        result = bench.bench_sweep()
    elif args.target == "refined-dfs":
        result = bench.bench_refined_dfs()
    else:  # argparse restricts the choices
        raise CLIError(f"unknown benchmark {args.target!r}")
    text = "\n".join(f"{k}: {v}" for k, v in result.items())
    _emit(args, result, text)
    return 0


# ---------------------------------------------------------------------- plan
def _scan_speeds(args: argparse.Namespace) -> Any:
    """The take-off speeds of ``--island-scan``, checked (every plan mode checks them)."""
    import numpy as np

    for flag in ("--scan-from", "--scan-to", "--scan-step"):
        _check_finite(flag, getattr(args, flag[2:].replace("-", "_")))
    low, high, step = args.scan_from, args.scan_to, args.scan_step
    if low < 0:
        raise CLIError(f"--scan-from must be at least 0 m/s, got {low}")
    if step <= 0:
        raise CLIError(f"--scan-step must be positive, got {step}")
    if low > high:
        raise CLIError(f"--scan-from {low} must not exceed --scan-to {high}")
    stop = high + 1e-9  # the scan includes --scan-to
    if not (stop - low) / step <= MAX_SCAN_SPEEDS:
        raise CLIError(
            f"--scan-step {step} makes more than {MAX_SCAN_SPEEDS} take-off speeds from {low} to {high} m/s; "
            f"use a step of at least {(high - low) / (MAX_SCAN_SPEEDS - 1):.3g}"
        )
    return np.arange(low, stop, step)


SUSPENSION_RATE_PER_M = 15.0
"""``--suspension-states``: each state's wheel velocity against the body, 1/s times its offset."""


def suspension_offsets(params: Any, count: int) -> list[float]:
    """``count`` wheel offsets against the body, m (up positive), for ``--suspension-states``:
    from the spring's unloaded length (the static sag, down: where the wheels hang in flight)
    to the wheel centre at its mount (up: the suspension's whole travel), through 0 (nominal),
    spread over each side in proportion to its travel."""
    sag = 0.5 * params.body_mass * params.gravity / params.suspension_k_y
    bump = params.suspension_length - sag
    if count <= 1:
        return [0.0][:count]
    below = round((count - 1) * sag / params.suspension_length)
    above = count - 1 - below
    return [-sag * k / below for k in range(below, 0, -1)] + [0.0] + [bump * k / above for k in range(1, above + 1)]


def _body_speeds(args: argparse.Namespace) -> list[float] | None:
    """The initial body speeds of ``--body-speeds v1,v2,...``, m/s, checked; None without it."""
    if args.body_speeds is None:
        return None
    items = args.body_speeds.split(",")
    if len(items) > MAX_BODY_SPEEDS:
        raise CLIError(f"--body-speeds takes at most {MAX_BODY_SPEEDS} speeds, got {len(items)}")
    speeds = []
    for item in items:
        try:
            value = float(item)
        except ValueError:
            raise CLIError(f"--body-speeds: {item.strip()!r} is not a number (give m/s, e.g. 0,4,8)") from None
        if not math.isfinite(value):
            raise CLIError(f"--body-speeds: {item.strip()!r} is not a finite speed")
        if not 0.0 <= value <= MAX_BODY_SPEED:
            raise CLIError(f"--body-speeds: {item.strip()} m/s is outside 0 to {MAX_BODY_SPEED:g} m/s")
        speeds.append(value)
    return speeds


def _check_plan_options(args: argparse.Namespace) -> Any:
    """Every option of ``rtg plan``, whatever the mode, before any work; returns the scan's speeds."""
    _check_int("--segments", args.segments, 1, MAX_SEGMENTS)
    _check_int("--torques", args.torques, 2, MAX_TORQUES)
    _check_int("--suspension-states", args.suspension_states, 0, MAX_SUSPENSION_STATES)
    speeds = _scan_speeds(args)
    body_speeds = _body_speeds(args)
    _check_int("--between", args.between, 0, MAX_BETWEEN)
    if args.com_paths is not None and not args.between:
        raise CLIError("--com-paths needs --between K (K >= 1)")
    modes = [
        flag
        for flag, chosen in (
            ("--suspension-states", args.suspension_states > 0),
            ("--body-speeds", body_speeds is not None),
            ("--between", args.between > 0),
            ("--island-scan", args.island_scan),
            ("--model point-mass", args.model == "point-mass"),
        )
        if chosen
    ]
    if len(modes) > 1:
        raise CLIError(f"{modes[0]} and {modes[1]} are different kinds of run: give one of them")
    if args.compare_constrained and args.model != "point-mass":
        raise CLIError("--compare-constrained needs --model point-mass")
    if args.suspension_states and args.plot is None:
        raise CLIError("--suspension-states needs --plot FILE.png")
    if body_speeds is not None and args.plot is None:
        raise CLIError("--body-speeds needs --plot FILE.png")
    refined = [
        f"{flag} {value}"
        for flag, value, default in (
            ("--flight-torque", args.flight_torque, "thesis"),
            ("--rescue", args.rescue, "full"),
        )
        if value != default
    ]
    # --compare-constrained plans with and without the constraint itself; --between tracks with slip allowed.
    clash = [
        flag
        for flag, on in (
            ("--island-scan", args.island_scan),
            ("--model point-mass", args.model == "point-mass"),
            ("--between", args.between > 0),
        )
        if on
    ]
    if args.no_slip and clash:
        raise CLIError(f"--no-slip constrains the planned trajectories only, and cannot be given with {clash[0]}")
    if refined and (args.island_scan or (args.model == "point-mass" and not args.compare_constrained)):
        mode = "--island-scan" if args.island_scan else "--model point-mass without --compare-constrained"
        raise CLIError(f"{refined[0]} refines the depth-first search, which {mode} does not run")
    return speeds


def cmd_plan(args: argparse.Namespace) -> int:
    import time

    import numpy as np
    import yaml

    from rough_terrain_gym.envs.traverse.terrain import make_profile
    from rough_terrain_gym.envs.traverse.vehicle import VehicleParams
    from rough_terrain_gym.planners.dfs import plan_both

    speeds = _check_plan_options(args)
    refinements = {"flight_torque": args.flight_torque, "rescue": args.rescue, "no_slip": args.no_slip}  # every DFS
    try:
        profile = make_profile(args.terrain)
    except (OSError, ValueError) as err:
        raise CLIError(_first_line(err)) from None
    try:
        params = VehicleParams.load(args.vehicle_set)
    except (OSError, TypeError, ValueError, yaml.YAMLError) as err:
        why = _first_line(err)
        mark = getattr(err, "problem_mark", None)
        if isinstance(err, yaml.MarkedYAMLError) and mark is not None:  # its text spans lines
            why = f"not valid YAML: {err.problem} at line {mark.line + 1}, column {mark.column + 1}"
        raise CLIError(f"--vehicle-set {args.vehicle_set}: {why}") from None
    if not profile.goal_x > 0.0:  # every mode starts at x = 0
        goal = f"the goal (x = {profile.goal_x:g} m)"
        raise CLIError(f"terrain {args.terrain}: {goal} must lie beyond the start at x = 0")
    plot = None
    if args.plot is not None:  # last: it creates the plot's folder
        _needs_matplotlib("--plot")
        plot = _output_file("--plot", args.plot)
    com_paths = None
    if args.com_paths is not None:
        _needs_matplotlib("--com-paths")
        com_paths = _output_file("--com-paths", args.com_paths)
    if args.suspension_states:
        from rough_terrain_gym.agents.plots import plot_suspension_states
        from rough_terrain_gym.envs.traverse.vehicle import WHEEL_VY, WHEEL_Y
        from rough_terrain_gym.planners.dfs import DepthFirstPlanner

        # The same body state for every run, moving: at speed the suspension's state matters.
        base = DepthFirstPlanner(params, profile, args.segments, args.torques, start_speed=8.0)
        runs = []
        for offset in suspension_offsets(params, args.suspension_states):  # wheel offsets, m
            state = base.initial_state.copy()
            state[list(WHEEL_Y)] += offset  # both wheels, relative to an unchanged body...
            # ...and moving: -2.1 to +6.0 m/s for the Table 1 car, inside the -3.4 to +7.5 m/s
            # of its landings on the library's terrains.
            state[list(WHEEL_VY)] += SUSPENSION_RATE_PER_M * offset
            traj = DepthFirstPlanner(
                params, profile, args.segments, args.torques, initial_state=state, **refinements
            ).plan("max")
            runs.append((float(offset), traj))
        written = plot_suspension_states(args.terrain, runs, plot)
        payload = {
            "terrain": args.terrain,
            "plot": written,
            "runs": [{"wheel_offset_m": o, **t.as_json()} for o, t in runs],
        }
        _emit(args, payload, f"{args.terrain}: {len(runs)} maximum trajectories written to {written}")
        return 0
    body_speeds = _body_speeds(args)
    if body_speeds is not None:
        from rough_terrain_gym.agents.plots import plot_body_speeds
        from rough_terrain_gym.planners.dfs import DepthFirstPlanner

        # One suspension state (the static sag, placed moving) and several body speeds (Fig 29).
        runs = []
        for v in body_speeds:
            planner = DepthFirstPlanner(params, profile, args.segments, args.torques, start_speed=v, **refinements)
            runs.append((v, planner.plan("max")))
        written = plot_body_speeds(args.terrain, runs, plot)
        ends = [t.v[-1] for _v, t in runs if t.ok]
        payload = {
            "terrain": args.terrain,
            "plot": written,
            "runs": [{"start_speed_m_s": v, **t.as_json()} for v, t in runs],
        }
        text = (
            f"{args.terrain}: {len(runs)} maximum trajectories from {min(body_speeds):g} to {max(body_speeds):g} m/s, "
            f"{len(ends)} reached the goal"
            + (f", at {min(ends):.2f} to {max(ends):.2f} m/s" if ends else "")
            + f"\nplot: {written}"
        )
        _emit(args, payload, text)
        return 0 if len(ends) == len(runs) else 1
    if args.island_scan:
        from rough_terrain_gym.planners.dfs import island_scan

        with _progress(1, "island scan", not args.json):
            scan = island_scan(params, profile, speeds)
        payload = {"terrain": args.terrain, **scan}
        if plot is not None:
            from rough_terrain_gym.agents.plots import plot_island_scan

            payload["plot"] = plot_island_scan(args.terrain, scan, plot)
        bands = "; ".join(f"{b['from']:.1f}-{b['to']:.1f} m/s ({', '.join(b['failures'])})" for b in scan["islands"])
        text = (
            f"{args.terrain}: {sum(scan['ok'])}/{len(speeds)} take-off speeds succeed; "
            f"islands of inadmissibility: {bands or 'none'}"
        )
        _emit(args, payload, text + (f"\nplot: {payload['plot']}" if plot is not None else ""))
        return 0
    if args.model == "point-mass":
        from rough_terrain_gym.planners.point_mass import time_optimal_profile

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
            from rough_terrain_gym.planners.dfs import DepthFirstPlanner

            for label, constrained in (
                ("nine-DOF maximum, no slip and constant contact", True),
                ("nine-DOF maximum, slip and flight allowed", False),
            ):
                traj = DepthFirstPlanner(
                    params,
                    profile,
                    args.segments,
                    args.torques,
                    no_flight=constrained,
                    **(refinements | {"no_slip": constrained}),
                ).plan("max")
                overlays[label] = traj
                payload.setdefault("nine_dof", {})[label] = traj.as_json()
        if plot is not None:
            from rough_terrain_gym.agents.plots import plot_point_mass

            payload["plot"] = plot_point_mass(profile, result, plot, overlays)
        text = (
            f"{args.terrain}: point-mass time-optimal profile, {result.t[-1]:.2f} s to the goal, "
            f"top speed {result.v.max():.2f} m/s; slowest point of the MVC {result.mvc.min():.2f} m/s "
            f"at x = {result.x[int(np.argmin(result.mvc))]:.1f} m"
        )
        _emit(args, payload, text + (f"\nplot: {payload['plot']}" if plot is not None else ""))
        return 0
    with _progress(2 * args.segments, "segments", not args.json) as bar:
        result = plan_both(params, profile, args.segments, args.torques, progress=bar.update, **refinements)
    payload = {
        "terrain": args.terrain,
        "segments": args.segments,
        "torques": args.torques,
        "no_slip": args.no_slip,
        "wall_time_s": round(result["wall_time_s"], 3),
        "segment_sims": result["segment_sims"],
        "physics_steps": result["physics_steps"],
        "max": result["max"].as_json(),
        "min": result["min"].as_json(),
    }
    if args.between:
        return _plan_between(args, params, profile, result, payload, plot, com_paths)
    if plot is not None:
        from rough_terrain_gym.agents.plots import plot_trajectories

        payload["plot"] = plot_trajectories(profile, result["max"], result["min"], plot)
    lines = [
        f"{args.terrain}: n = {args.segments} segments, m = {args.torques} torque levels"
        + (f", flight torque {args.flight_torque}" if args.flight_torque != "thesis" else "")
        + (f", {args.rescue} rescue" if args.rescue != "full" else "")
        + (", no slip" if args.no_slip else "")
        + f" (planned in {payload['wall_time_s']:.2f} s)"
    ]
    for kind in ("max", "min"):
        tr = result[kind]
        where = "" if tr.ok else f" — stopped at segment {tr.failed_segment}, x = {tr.failed_x:.2f} m: {tr.failure}"
        lines.append(
            f"{kind}: {'reached the goal' if tr.ok else 'failed'}{where}; top speed {max(tr.v):.2f} m/s, "
            f"{sum(tr.airborne)} segments with a wheel off the ground"
        )
    if plot is not None:
        lines.append(f"plot: {payload['plot']}")
    _emit(args, payload, "\n".join(lines))
    return 0 if result["max"].ok and result["min"].ok else 1


def _plan_between(args: argparse.Namespace, params: Any, profile: Any, result: dict, payload: dict, plot, com_paths):
    """``rtg plan --between K``: the K profiles between the two trajectories just planned."""
    from rough_terrain_gym.planners.between import between_profiles
    from rough_terrain_gym.planners.dfs import DepthFirstPlanner

    for kind in ("max", "min"):
        if not result[kind].ok:
            tr = result[kind]
            raise CLIError(
                f"terrain {args.terrain}: the {kind} trajectory stopped at x = {tr.failed_x:.2f} m ({tr.failure}), "
                "so there is no band between the trajectories to sample"
            )
    start = DepthFirstPlanner(params, profile, args.segments, args.torques)  # the start both planned from
    with _progress(args.between + 2, "profiles", not args.json) as bar:
        between = between_profiles(
            params,
            profile,
            result["max"],
            result["min"],
            start.boundaries,
            start.initial_state,
            args.between,
            flight_torque=args.flight_torque,
            progress=bar.update,
        )
    payload["between"] = between.as_json()
    if plot is not None:
        from rough_terrain_gym.agents.plots import plot_between

        payload["plot"] = plot_between(profile, result["max"], result["min"], between, plot)
    if com_paths is not None:
        from rough_terrain_gym.agents.plots import plot_com_paths

        payload["com_paths"] = plot_com_paths(profile, between, com_paths)
    lines = [
        f"{args.terrain}: {between.as_json()['survivors']}/{len(between.runs)} profiles between the maximum and "
        f"minimum trajectories reach the goal (simulated in {between.wall_time_s:.2f} s)"
    ]
    for run in [between.min_run, *between.runs, between.max_run]:
        name = {0.0: " (minimum replayed)", 1.0: " (maximum replayed)"}.get(run.weight, "")
        if run.ok:
            outcome = f"reaches the goal in {run.time_s:.2f} s"
        else:
            outcome = f"fails: {run.failure} at x = {run.failed_x:.2f} m"
            if run.rear_landing_flip:
                outcome += " (landed on the rear wheel only, then pitched over)"
        lines.append(f"  w = {run.weight:.3f}{name}: {outcome}")
    bands = "; ".join(f"w = {b['from']:.3f}-{b['to']:.3f} ({', '.join(b['failures'])})" for b in between.islands)
    lines.append(f"islands of inadmissibility: {bands or 'none'}")
    for key, name in (("plot", "plot"), ("com_paths", "centre-of-mass paths")):
        if key in payload:
            lines.append(f"{name}: {payload[key]}")
    _emit(args, payload, "\n".join(lines))
    return 0


# ---------------------------------------------------------------------- reproduce
def cmd_reproduce(args: argparse.Namespace) -> int:
    from rough_terrain_gym.agents.reproduce import format_reproduction, reproduce_srr

    _check_int("--episodes", args.episodes, 1)
    _check_finite("--difficulty", args.difficulty)
    if not 0.0 <= args.difficulty <= 1.0:
        raise CLIError(f"--difficulty must lie in [0, 1], got {args.difficulty}")
    if args.plot_dir is not None:
        _needs_matplotlib("--plot-dir")
        _output_dir("--plot-dir", args.plot_dir)
    with _progress(1, "reproduce", not args.json) as bar:
        result = reproduce_srr(episodes=args.episodes, plot_dir=args.plot_dir, progress=bar, difficulty=args.difficulty)
    _emit(args, result, format_reproduction(result))
    return 0


# ---------------------------------------------------------------------- compare
def cmd_compare(args: argparse.Namespace) -> int:
    from rough_terrain_gym.agents.compare import compare, format_comparison

    _check_int("--episodes", args.episodes, 1)
    if args.robustness_episodes is not None:
        _check_int("--robustness-episodes", args.robustness_episodes, 1)
    _check_seed("--seed", args.seed)
    if args.plot_dir is not None:  # before the minutes of episodes, not after them
        _needs_matplotlib("--plot-dir")
        _output_dir("--plot-dir", args.plot_dir)
    total = args.episodes * (3 + 5) + 4 * 2 * (args.robustness_episodes or args.episodes)
    with _progress(total, "episodes", not args.json) as bar:
        try:
            result = compare(args.episodes, args.seed, args.plot_dir, bar, args.robustness_episodes)
        except ValueError as err:
            raise CLIError(str(err).splitlines()[0]) from None
    _emit(args, result, format_comparison(result))
    return 0


# ---------------------------------------------------------------------- warmup
def cmd_warmup(args: argparse.Namespace) -> int:
    from rough_terrain_gym.agents.warmup import warm_up

    if not args.json:
        print("rtg: compiling the numba kernels (once after an install)...", file=sys.stderr)
    result = warm_up()
    text = (
        f"{result['kernels']} kernels ready; {result['compiled']} compiled now, in {result['wall_time_s']:.1f} s"
        if result["compiled"]
        else f"{result['kernels']} kernels were compiled already ({result['wall_time_s']:.1f} s to load them)"
    )
    _emit(args, {**result, "wall_time_s": round(result["wall_time_s"], 3)}, text)
    return 0


# ---------------------------------------------------------------------- sweep and report
def cmd_sweep(args: argparse.Namespace) -> int:
    from rough_terrain_gym.agents.sweep import SweepError, run_sweep

    if args.max_parallel is not None:
        _check_int("--max-parallel", args.max_parallel, 1)
    say = (lambda line: print(f"rtg sweep: {line}", file=sys.stderr, flush=True)) if not args.json else None
    try:
        summary = run_sweep(
            args.sweep, args.out, address=args.address, max_parallel=args.max_parallel, say=say, progress=not args.json
        )
    except SweepError as err:
        raise CLIError(str(err)) from None
    payload = {
        "sweep": summary.name,
        "out": str(summary.out),
        "jobs": {"done": summary.done, "failed": summary.failed, "skipped": summary.skipped, "ran": summary.ran},
        "wall_time_s": summary.wall_time_s,
        "ray_start_s": summary.ray_start_s,
    }
    text = (
        f"sweep {summary.name}: {summary.done} jobs done, {summary.failed} failed "
        f"({summary.ran} run now, {summary.skipped} done before) in {summary.wall_time_s:.1f} s; "
        f"results in {summary.out / 'results.jsonl'}"
    )
    _emit(args, payload, text)
    return 1 if summary.failed else 0


def cmd_report(args: argparse.Namespace) -> int:
    from rough_terrain_gym.agents.report import build_report, markdown, plot_report
    from rough_terrain_gym.agents.sweep import SweepError

    for out in args.out:
        if not Path(out).is_dir():
            raise CLIError(f"{out} is not a sweep's output folder")
    if args.plot_dir is not None:
        _needs_matplotlib("--plot-dir")
        _output_dir("--plot-dir", args.plot_dir)
    try:
        report = build_report(args.out)
    except SweepError as err:
        raise CLIError(str(err)) from None
    if args.plot_dir is not None:
        report["plots"] = plot_report(args.out, report, args.plot_dir)
    _emit(args, report, markdown(report))
    return 0


def cmd_suite(args: argparse.Namespace) -> int:
    from rough_terrain_gym.agents.best_known import IMPROVERS, improve, load_best_known
    from rough_terrain_gym.agents.evaluation import check_policy_name
    from rough_terrain_gym.agents.suites import SUITE_ENVS, SUITES

    if args.name not in SUITES:
        raise CLIError(f"unknown suite {args.name!r}; the suites: {sorted(SUITES)}")
    if SUITE_ENVS[args.name] != "HighSpeedTraverse-v0":
        raise CLIError(f"best-known times are kept for traverse suites; {args.name} is of {SUITE_ENVS[args.name]}")
    _check_seed("--seed", args.seed)
    _check_int("--workers", args.workers, 1, 256)
    say = (lambda line: print(f"rtg suite: {line}", file=sys.stderr, flush=True)) if not args.json else None
    try:
        before = load_best_known(args.name)["episodes"]
        policies = args.policy or IMPROVERS
        for name in policies:
            check_policy_name(name, SUITE_ENVS[args.name])  # the oracle is one of the env's (opt-in)
        result = improve(args.name, policies, args.seed, args.workers, args.episode, progress=say)
    except ValueError as err:
        raise CLIError(str(err)) from None
    after = load_best_known(args.name)["episodes"]
    gains = {
        k: {"before_s": before[k]["time_s"] if k in before else None, "after_s": after[k]["time_s"]}
        for k in result["improved"]
    }
    text = (
        f"suite {args.name}: {len(result['improved'])} best-known times improved in {result['tried']} tries; "
        f"{result['file']}"
    )
    _emit(args, {**result, "gains": gains}, text)
    return 0


def _say_if_compiling() -> None:
    """A fresh install compiles its kernels inside the first episode, for about a minute on two
    cores: say so to a person watching, or the first progress bar looks frozen (a log or a
    pipe reads stderr as the command's one error line)."""
    if not sys.stderr.isatty():
        return
    from rough_terrain_gym.agents.warmup import cold_kernels

    cold = cold_kernels()
    if cold:
        print(
            f"rtg: compiling {cold} numba kernels first, once after an install (about a minute on two cores; "
            "'rtg warmup' does it ahead)",
            file=sys.stderr,
        )


# ---------------------------------------------------------------------- export
def cmd_export(args: argparse.Namespace) -> int:
    from rough_terrain_gym.agents.artifacts import ModelFileError
    from rough_terrain_gym.agents.export import describe, export_model

    if args.env is not None:
        args.env = _check_env_id(args.env)
    try:  # the model is checked as loading checks it, and OUT, before anything is written
        result = export_model(args.model, args.out, args.env)
    except (ModelFileError, ValueError) as err:
        raise CLIError(_first_line(err)) from None
    except OSError as err:  # a write that failed midway (a full disk); what was written is removed
        raise CLIError(f"could not write the export: {err.strerror or _first_line(err)} ({err.filename})") from None
    _emit(args, result.as_json(), describe(result))
    return 0


def build_parser() -> argparse.ArgumentParser:
    from rough_terrain_gym.agents.evaluation import POLICIES_BY_ENV
    from rough_terrain_gym.agents.suites import suite_names

    parser = _Parser(
        prog="rtg",
        description="rtg: the one command line of rough-terrain-gym. Start with 'rtg compare', the main job. "
        "Every subcommand has --help; --json prints one JSON object on stdout; bad input ends with one line "
        "'rtg: error: ...' and exit status 2.",
    )
    sub = parser.add_subparsers(dest="command", required=True, action=_Subcommands)

    p = sub.add_parser("check", help="run Gymnasium's and stable-baselines3's check_env on every id and variant")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_check)

    policy_lines = "\n".join(f"  {env_id}: {', '.join(names)}" for env_id, names in POLICIES_BY_ENV.items())
    suite_lines = "\n".join(
        f"  {env_id}: {', '.join(suite_names(env_id))}" for env_id in POLICIES_BY_ENV if suite_names(env_id)
    )
    p = sub.add_parser(
        "evaluate",
        help="score policies on held-out terrains: the references, the shipped PPO agent or a model of rtg train",
        formatter_class=_ListFormatter,
        epilog=f"policies (--policy NAME, repeat for several; default: every policy of the env):\n{policy_lines}\n"
        "  ppo is the env's shipped PPO agent; ppo:PATH loads a model that rtg train\n"
        "  wrote for the env (a model zip, a checkpoint's zip or a run folder).\n"
        f"suites (--suite NAME; frozen held-out episodes, hash-checked):\n{suite_lines}",
    )
    p.add_argument(
        "env_id",
        nargs="?",
        help="SRRReconfig-v0 or HighSpeedTraverse-v0 (a rough_terrain_gym: prefix may be given); "
        "optional with --suite, which names its env",
    )
    p.add_argument(
        "--policy", action="append", metavar="NAME", help="a policy (repeat for several; the names are listed below)"
    )
    p.add_argument(
        "--suite",
        metavar="NAME",
        help="score on this frozen evaluation suite's episodes instead of --episodes seeds (the suites are listed "
        "below); per policy a success, time and DFS table (traverse) or a stability table (SRR)",
    )
    p.add_argument("--episodes", type=int, help=f"episodes per policy (default {EVALUATE_EPISODES})")
    p.add_argument("--seed", type=int, help="first episode seed, in [0, 2**32 - 1] (default 0)")
    p.add_argument(
        "--env-kwargs",
        metavar="JSON",
        help='keyword arguments for gymnasium.make, as a JSON object, e.g. \'{"terrain": "hillside"}\'',
    )
    p.add_argument(
        "--plot-dir",
        metavar="DIR",
        help="write a bar chart with the intervals and per-step traces in this folder (made if missing)",
    )
    p.add_argument(
        "--plot-traces",
        type=int,
        default=3,
        metavar="N",
        help=f"episodes per policy drawn in the trace plot, 0 to {MAX_TRACE_EPISODES} (default 3)",
    )
    p.add_argument(
        "--video",
        metavar="DIR",
        help="record episodes as mp4 videos, DIR/POLICY/POLICY-episode-K.mp4 for episode K (seed --seed + K); "
        "DIR is made if missing; needs pygame and moviepy",
    )
    p.add_argument(
        "--video-episodes",
        type=int,
        default=1,
        metavar="N",
        help="with --video: record the first N episodes of each policy, one video each (default 1)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_evaluate)

    p = sub.add_parser(
        "train",
        help="train PPO (SAC, TD3) with the hyperparameters of configs/ppo.yml (sac.yml, td3.yml)",
        description="Train PPO with the hyperparameters of configs/ppo.yml, or with --algo SAC or TD3 with those of "
        "configs/sac.yml or configs/td3.yml. The progress bar on stderr shows, "
        "as they come, the latest held-out evaluation (eval MEAN @ STEP: its mean return and the step it was made "
        "at) and the mean return of the latest training episodes (train MEAN, over the last 100 by default: "
        "stable-baselines3's rollout/ep_rew_mean). Evaluations "
        "and checkpoints fall on multiples of the config's eval_freq and checkpoint_freq, counted from the run's "
        "start, also after --resume.",
    )
    p.add_argument("env_id", help="SRRReconfig-v0 or HighSpeedTraverse-v0 (a rough_terrain_gym: prefix may be given)")
    p.add_argument("--timesteps", type=int, metavar="N", help="total steps (default: the config's n_timesteps)")
    p.add_argument("--seed", type=int, default=0, help="seed of the run, in [0, 2**32 - 1] (default 0)")
    p.add_argument(
        "--config",
        metavar="FILE",
        help="config in rl-baselines3-zoo's format, its rtg algo the algorithm (default: configs/ALGO.yml)",
    )
    p.add_argument(
        "--algo",
        choices=["ppo", "sac", "td3"],
        help="the algorithm; a --config or --resume run must be of it (default: the config's, ppo for the packaged)",
    )
    p.add_argument("--n-envs", type=int, metavar="N", help="parallel envs (default: the config's n_envs)")
    p.add_argument("--out", default="runs", metavar="DIR", help="folder of run folders (default runs/)")
    p.add_argument("--resume", metavar="PATH", help="a checkpoint (zip) or run folder to continue, with its step count")
    p.add_argument(
        "--exp", metavar="NAME", help="experiment name in the run folder's name (default: the algorithm's name)"
    )
    p.add_argument(
        "--vec-env",
        default="dummy",
        choices=["dummy", "subproc", "native"],
        help="dummy: the envs step in this process; subproc: one worker process each; native: the env's own "
        "vector env steps them all in one call, the same steps as dummy (SRRReconfig-v0 only) (default dummy)",
    )
    p.add_argument(
        "--start-method",
        choices=["fork", "forkserver", "spawn"],
        help="how --vec-env subproc starts its workers (default: stable-baselines3's, forkserver where available)",
    )
    p.add_argument(
        "--threads", type=int, default=1, metavar="N", help="torch threads (default 1: fastest for small nets)"
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_train)

    p = sub.add_parser("bench", help="time the CG reconfiguration, the traverse's physics and env, or the DFS planner")
    p.add_argument(
        "target",
        choices=["reconfig", "traverse", "plan", "train", "sweep", "refined-dfs"],
        help="reconfig: the SRR's CG pose optimizer and env; traverse: the vehicle's physics step and env; "
        "plan: both DFS trajectories of single_hill (n = 600, m = 80); train: PPO's training rate on "
        "Pendulum-v1 and both envs beside each env's own rate (8 envs, n_steps 256, 5 epochs, one torch thread); "
        "sweep: 20 no-op jobs of rtg sweep on a local Ray (the scheduling beyond Ray's start); refined-dfs: DFS "
        "with and without its refinements on traverse-test-v0's DFS-feasible difficulty-0.5 profiles",
    )
    p.add_argument(
        "--mode", default="both", choices=["shoulders", "arm", "both"], help="with reconfig: the joints it moves"
    )
    p.add_argument(
        "--poses",
        type=int,
        default=1024,
        help=f"with reconfig: measured poses to optimize, 1 to {MAX_POSES} (default 1024)",
    )
    p.add_argument(
        "--vector-sizes",
        default="1,64,256,1024,4096",
        help="with reconfig: numbers of envs of the native vector env, timed beside Gymnasium's CartPole vector "
        "env at each, or 'none' (default 1,64,256,1024,4096)",
    )
    p.add_argument(
        "--vector-steps",
        type=int,
        default=40_000,
        help=f"with reconfig: env steps timed at each vector size, 1 to {MAX_VECTOR_STEPS} (default 40000)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_bench)

    p = sub.add_parser(
        "plan",
        help="plan the traverse's maximum- and minimum-velocity trajectories by depth-first search (thesis Ch. 3), "
        "or a point-mass profile, or scan take-off speeds for islands of inadmissibility",
    )
    p.add_argument("terrain", help="a library name (e.g. single_hill) or a CSV path with columns x,y")
    p.add_argument("--segments", type=int, default=600, help=f"terrain segments n, 1 to {MAX_SEGMENTS} (default 600)")
    p.add_argument("--torques", type=int, default=80, help=f"torque levels m, 2 to {MAX_TORQUES} (default 80)")
    p.add_argument(
        "--vehicle-set", default="passenger", help="passenger, mars_rover or a YAML path (default passenger)"
    )
    p.add_argument(
        "--model",
        default="nine-dof",
        choices=["nine-dof", "point-mass"],
        help="nine-dof: the depth-first search (default); point-mass: Shiller and Gwo's time-optimal profile",
    )
    p.add_argument(
        "--plot",
        metavar="FILE",
        help="write the plot to this .png (or .pdf, .svg) file, its folder made if missing; "
        "a name without an extension gets .png",
    )
    p.add_argument(
        "--compare-constrained",
        action="store_true",
        help="with --model point-mass: also plan the nine-DOF maximum with and without no-slip/contact "
        "(thesis Fig. 45)",
    )
    p.add_argument(
        "--suspension-states",
        type=int,
        default=0,
        help=f"plot this many (at most {MAX_SUSPENSION_STATES}) maximum trajectories from different initial "
        "suspension states, spanning the suspension's travel (thesis Fig. 28; needs --plot; default 0: none)",
    )
    p.add_argument(
        "--body-speeds",
        metavar="V1,V2,...",
        help=f"plot the maximum trajectories from one suspension state and these initial body speeds, m/s, "
        f"0 to {MAX_BODY_SPEED:g}, at most {MAX_BODY_SPEEDS} (thesis Fig. 29; needs --plot)",
    )
    p.add_argument(
        "--island-scan",
        action="store_true",
        help="scan take-off speeds for islands of inadmissibility instead of planning",
    )
    p.add_argument(
        "--scan-from", type=float, default=4.0, help="lowest take-off speed of the scan, m/s, >= 0 (default 4)"
    )
    p.add_argument("--scan-to", type=float, default=25.0, help="highest take-off speed of the scan, m/s (default 25)")
    p.add_argument(
        "--scan-step",
        type=float,
        default=0.5,
        help=f"speed step of the scan, m/s, > 0 (default 0.5; at most {MAX_SCAN_SPEEDS} speeds a scan)",
    )
    p.add_argument(
        "--flight-torque",
        default="thesis",
        choices=["thesis", "level"],
        help="torque with both wheels off the ground: thesis, the bearing-cancelling torque (section 3.3.2, "
        "default); level, the segment's chosen level (full torque on the maximum), never less",
    )
    p.add_argument(
        "--rescue",
        default="full",
        choices=["full", "graded"],
        help="where no level crosses a segment: full, full effort from the latest segment that works (default); "
        "graded, full effort over only part of the stretch first, the search resuming after it",
    )
    p.add_argument(
        "--no-slip",
        action="store_true",
        help="plan with the no-slip constraint of Figs 44-45 as an extra failure (a contact point slipping over "
        "0.05 m/s); the thesis's rules allow slip (default)",
    )
    p.add_argument(
        "--between",
        type=int,
        default=0,
        metavar="K",
        help=f"also simulate K (1 to {MAX_BETWEEN}) speed profiles between the maximum and minimum trajectories, "
        "v_min + w (v_max - v_min) for w = k/(K+1), tracked by a speed controller (thesis Figs 31-34; "
        "default 0: none); --plot then draws them",
    )
    p.add_argument(
        "--com-paths",
        metavar="FILE",
        help="with --between: write the centre-of-mass paths of the maximum, the minimum and a failing "
        "profile between them over the terrain (thesis Figs 32-33) to this .png (or .pdf, .svg) file",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_plan)

    p = sub.add_parser(
        "compare",
        help="the main job: score the shipped PPO agents against the reference policies on held-out terrains "
        "and check the targets",
    )
    p.add_argument("--episodes", type=int, default=20, help="held-out terrains per env (default 20)")
    p.add_argument("--seed", type=int, default=0, help="first episode seed, in [0, 2**32 - 1] (default 0)")
    p.add_argument(
        "--robustness-episodes", type=int, metavar="N", help="episodes per robustness case (default: --episodes)"
    )
    p.add_argument(
        "--plot-dir",
        metavar="DIR",
        help="write the bar charts, traces and robustness plot in this folder (made if missing)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_compare)

    p = sub.add_parser(
        "reproduce",
        help="reproduce the thesis's section 2.7 results (the SRR's kinematic reconfiguration against its fixed "
        "configuration) on our terrain suite",
    )
    p.add_argument("--episodes", type=int, default=20, help="held-out random terrains (default 20)")
    p.add_argument(
        "--difficulty",
        type=float,
        default=0.8,
        help="difficulty of the held-out random terrains, 0 to 1 (default 0.8, the suite's; the env's default is 0.7)",
    )
    p.add_argument(
        "--plot-dir",
        metavar="DIR",
        help="write stability-against-distance plots in this folder (made if missing; needs matplotlib)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_reproduce)

    p = sub.add_parser(
        "export",
        help="write a model in rl-baselines3-zoo's layout, for the zoo's enjoy and plain stable-baselines3",
        description="Check a model as loading does, then write it under OUT/ALGO/ENV_N/ (ALGO: ppo, sac or td3) "
        "as rl-baselines3-zoo "
        "lays out a run: ENV.zip (stable-baselines3's model file, copied byte for byte), ENV/vecnormalize.pkl "
        "(a VecNormalize with the model's statistics), ENV/config.yml and ENV/args.yml (what rl_zoo3.enjoy "
        "reads, env kwargs included). N is the next free experiment id, 1 in a new folder. In plain "
        "stable-baselines3, PPO.load (SAC.load, TD3.load) the zip with custom_objects for learning_rate and "
        "lr_schedule, as the "
        "zoo's enjoy does (see the README). These are "
        "stable-baselines3's and the zoo's pickle-based formats: loading them executes code, so load them only "
        "where you trust the model. rtg itself never loads them.",
    )
    p.add_argument(
        "model",
        metavar="MODEL",
        help="ppo (the shipped model of --env), or ALGO:PATH (ppo:, sac:, td3:: the bundle must be of it) or "
        "PATH: a bundle's zip or sidecar, or a run folder",
    )
    p.add_argument("out", metavar="OUT", help="the zoo's log folder to write ALGO/ENV_N/ in (made if missing)")
    p.add_argument("--env", help="the env id: which shipped model; for a PATH, the env the model must be of")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_export)

    p = sub.add_parser(
        "sweep",
        help="train seeds × algorithms × variants and score them on frozen suites, on a local Ray or a cluster",
    )
    p.add_argument("sweep", help="the sweep file (YAML; e.g. configs/sweeps/baselines.yml)")
    p.add_argument("--out", default="sweeps/out", help="results.jsonl and the run folders go here (default sweeps/out)")
    p.add_argument("--address", help="an existing Ray cluster's address; default: start a local Ray on this machine")
    p.add_argument("--max-parallel", type=int, metavar="N", help="most jobs at once (default: as many as the CPUs fit)")
    p.add_argument("--json", action="store_true", help="print one JSON object (no progress lines)")
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser("suite", help="improve a traverse suite's best-known times (the oracle and the references)")
    p.add_argument("action", choices=["improve"], help="improve: try again, record only faster safe traversals")
    p.add_argument("name", help="the suite, e.g. traverse-test-v0")
    p.add_argument(
        "--policy",
        action="append",
        help="what to try (repeatable; default: oracle, dfs, dfs_refined, full_throttle, speed_hold)",
    )
    p.add_argument("--episode", action="append", help="only these episode ids (repeatable; default: all)")
    p.add_argument("--seed", type=int, default=0, help="the oracle's sampling seed (default 0)")
    p.add_argument("--workers", type=int, default=1, help="processes, one episode each at a time (default 1)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_suite)

    p = sub.add_parser("report", help="aggregate a sweep's results across seeds: IQM, 95 %% intervals, P(improvement)")
    p.add_argument(
        "out",
        nargs="+",
        help="a sweep's output folder (it holds results.jsonl); several are reported as one, "
        "a job they share taken once (refused where its runs differ)",
    )
    p.add_argument("--plot-dir", help="write performance profiles and IQM plots here (needs the 'plot' extra)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_report, compiles=False)

    p = sub.add_parser("warmup", help="compile every numba kernel now, once after an install (about a minute)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_warmup, compiles=False)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        if getattr(args, "compiles", True):
            _say_if_compiling()
        return int(args.func(args) or 0)
    except CLIError as err:
        print(f"rtg: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("rtg: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader went away (rtg plan ... --json | head): no traceback
        try:  # and none at exit, when Python flushes what is left into the closed pipe
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        except (AttributeError, OSError, ValueError):  # a stdout without a file (pytest's capture)
            pass
        return 141  # 128 + SIGPIPE, as a shell reports a program that a closed pipe stopped


if __name__ == "__main__":
    sys.exit(main())
