"""``rtg sweep``: seeds × algorithms × variants, trained and scored on frozen suites, on Ray.

A sweep file (YAML) names what to run::

    name: baselines
    algos: [ppo]                      # the algorithms rtg train has configs for
    seeds: [0, 1, 2, 3, 4]
    variants: {default: {}}           # name: overrides of the algorithm's config for the env
    cpus_per_job: 1
    envs:
      SRRReconfig-v0:
        timesteps: 1000000            # optional: the config's n_timesteps otherwise
        suites: [srr-test-v0]
        references: [cg, fixed]       # scored on the same suites, once each, no training

It expands into independent jobs (:func:`expand`). A training job trains one run with
``rtg train``'s own code (:func:`training.train`: the same run folders, bundles and checksums)
into ``OUT/runs/JOB/`` and then scores its last model on every suite (:func:`suites.run_suite`);
a reference job scores a reference policy. Variant overrides are keys of the algorithm's
config entry for the env (``n_steps: 512``), with rtg's own under ``rtg:``
(``rtg: {env_kwargs: {difficulty: 0.5}}``).

The engine is Ray core tasks: each job is one task that declares ``cpus_per_job`` CPUs and
sets torch to one thread per CPU, so jobs never oversubscribe cores. Tune's trial schedulers
and searchers have nothing to do in a fixed grid, and its trial folders would be a second
layout beside ``rtg train``'s. Without ``address`` a local Ray starts on this machine; with one,
the same sweep runs on that cluster (its workers need this package installed, and ``OUT`` on a
file system they share with the driver: the run folders are written where the job runs).

Results are resumable and exact. The driver alone writes ``OUT/results.jsonl``, one JSON line
per finished job, each time by writing the whole file anew and renaming it into place. A job
whose line says ``done`` with the same parameters (its ``key``) is skipped on a rerun; a failed
or missing one runs again. A task whose worker dies (killed, out of memory) is retried by Ray
up to ``retries`` times, resuming its run from the last checkpoint the dead attempt left; it is
recorded once, when it ends. ``OUT/sweep.lock`` keeps two drivers out of one folder.

Jobs that clone a reference (``rtg: {pretrain: ...}``) and collect alike, the same seed, env
kwargs and collection settings, share one collection, kept in ``OUT/collections/``
(:func:`agents.imitation.shared_collections`): a variant that changes only the fit costs the
fit. The collections are keyed by the package's version, not its code: a sweep rerun after a
code change wants a fresh ``OUT``, as its run folders do.
"""

from __future__ import annotations

import dataclasses
import datetime
import hashlib
import json
import math
import os
import shutil
import sys
import time
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

import yaml

RAY_INSTALL_HINT = "pip install 'rough-terrain-gym[ray]'"
ALGOS = {"ppo": "ppo.yml", "sac": "sac.yml", "td3": "td3.yml"}
"""The algorithms a sweep can train, with their packaged config (``rtg train``'s)."""
RESULTS = "results.jsonl"
COLLECTIONS = "collections"
"""``OUT/collections``: the behaviour-cloning collections the sweep's jobs share
(:func:`agents.imitation.shared_collections`)."""
_SWEEP_KEYS = {"name", "algos", "seeds", "variants", "cpus_per_job", "retries", "envs"}
_ENV_KEYS = {"timesteps", "suites", "references"}


class SweepError(ValueError):
    """A sweep that cannot run as asked (a one-line reason)."""


@dataclasses.dataclass(frozen=True)
class Job:
    """One unit of a sweep: train-and-score (``kind == "train"``) or score a reference."""

    kind: str
    env: str
    algo: str
    variant: str
    seed: int | None
    timesteps: int | None
    overrides: Mapping[str, Any]
    suites: tuple[str, ...]
    cpus: int

    @property
    def id(self) -> str:
        """``ENV/ALGO/VARIANT/seed-N`` or ``ENV/reference/POLICY``: also its run folder's path."""
        if self.kind == "reference":
            return f"{self.env}/reference/{self.algo}"
        return f"{self.env}/{self.algo}/{self.variant}/seed-{self.seed}"

    def params(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "env": self.env,
            "algo": self.algo,
            "variant": self.variant,
            "seed": self.seed,
            "timesteps": self.timesteps,
            "overrides": _plain(self.overrides),
            "suites": list(self.suites),
        }

    @property
    def key(self) -> str:
        """SHA-256 of the parameters, with every suite's own hash: a changed job is a new job."""
        from rough_terrain_gym.agents.suites import SUITES

        payload = {**self.params(), "suite_sha256": {name: SUITES[name] for name in self.suites}}
        return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()


def _plain(value: Any) -> Any:
    return json.loads(json.dumps(value, sort_keys=True))


def _where(path: str | os.PathLike[str], key: str) -> str:
    return f"sweep file {os.fspath(path)}: {key}"


def load_sweep(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Read and check a sweep file; SweepError naming the file and the bad key."""
    from rough_terrain_gym import envs
    from rough_terrain_gym.agents.evaluation import check_policy_name
    from rough_terrain_gym.agents.suites import SUITE_ENVS
    from rough_terrain_gym.envs.params import read_parameter_file

    try:
        text = read_parameter_file(path, "sweep")
    except ValueError as err:
        raise SweepError(str(err)) from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise SweepError(f"sweep file {os.fspath(path)} is not valid YAML: {str(err).splitlines()[0]}") from None
    if not isinstance(data, dict):
        raise SweepError(f"sweep file {os.fspath(path)} must hold a mapping")
    unknown = sorted(set(data) - _SWEEP_KEYS)
    if unknown:
        raise SweepError(f"{_where(path, str(unknown))}: unknown keys (known: {sorted(_SWEEP_KEYS)})")
    name = data.get("name", Path(path).stem)
    if not isinstance(name, str) or not name:
        raise SweepError(f"{_where(path, 'name')} must be a non-empty string, got {name!r}")
    algos = data.get("algos", ["ppo"])
    if not isinstance(algos, list) or not algos or any(a not in ALGOS for a in algos):
        raise SweepError(f"{_where(path, 'algos')} must be a list of {sorted(ALGOS)}, got {algos!r}")
    seeds = data.get("seeds", [0])
    if (
        not isinstance(seeds, list)
        or not seeds
        or any(not isinstance(s, int) or isinstance(s, bool) or not 0 <= s < 2**32 for s in seeds)
        or len(set(seeds)) != len(seeds)
    ):
        raise SweepError(f"{_where(path, 'seeds')} must be distinct integers in [0, 2**32), got {seeds!r}")
    variants = data.get("variants", {"default": {}})
    if not isinstance(variants, dict) or not variants:
        raise SweepError(f"{_where(path, 'variants')} must map names to config overrides, got {variants!r}")
    for variant, overrides in variants.items():
        if not isinstance(variant, str) or not variant.replace("_", "").replace("-", "").isalnum():
            raise SweepError(f"{_where(path, 'variants')}: a variant name is letters, digits, '_-': {variant!r}")
        if not isinstance(overrides, dict) or not isinstance(overrides.get("rtg", {}), dict):
            raise SweepError(f"{_where(path, f'variants.{variant}')} must be a mapping, got {overrides!r}")
    for key, default in (("cpus_per_job", 1), ("retries", 2)):
        value = data.get(key, default)
        if (
            not isinstance(value, int)
            or isinstance(value, bool)
            or not 0 <= value <= 1024
            or (key == "cpus_per_job" and value < 1)
        ):
            raise SweepError(f"{_where(path, key)} must be a whole number (cpus_per_job >= 1), got {value!r}")
    env_specs = data.get("envs")
    if not isinstance(env_specs, dict) or not env_specs:
        raise SweepError(f"{_where(path, 'envs')} must map env ids to their suites, got {env_specs!r}")
    checked_envs = {}
    for env_id, spec in env_specs.items():
        try:
            bare = envs.registered_id(env_id)
        except ValueError as err:
            raise SweepError(f"{_where(path, 'envs')}: {err}") from None
        spec = spec or {}
        if not isinstance(spec, dict) or set(spec) - _ENV_KEYS:
            raise SweepError(f"{_where(path, f'envs.{env_id}')} takes {sorted(_ENV_KEYS)}, got {spec!r}")
        suites = spec.get("suites", [])
        if not isinstance(suites, list) or not suites:
            raise SweepError(f"{_where(path, f'envs.{env_id}.suites')} must name at least one suite")
        for suite in suites:
            if SUITE_ENVS.get(suite) != bare:
                known = sorted(s for s, e in SUITE_ENVS.items() if e == bare)
                raise SweepError(f"{_where(path, f'envs.{env_id}.suites')}: {suite!r} is not a suite of {bare} {known}")
        references = spec.get("references", [])
        if not isinstance(references, list):
            raise SweepError(f"{_where(path, f'envs.{env_id}.references')} must be a list, got {references!r}")
        for policy in references:
            try:
                check_policy_name(policy, bare)
            except ValueError as err:
                raise SweepError(f"{_where(path, f'envs.{env_id}.references')}: {err}") from None
            if str(policy).split(":", 1)[0] in ALGOS:
                raise SweepError(f"{_where(path, f'envs.{env_id}.references')}: {policy!r} is learned, not a reference")
        timesteps = spec.get("timesteps")
        if timesteps is not None and (not isinstance(timesteps, int) or isinstance(timesteps, bool) or timesteps < 1):
            raise SweepError(
                f"{_where(path, f'envs.{env_id}.timesteps')} must be a positive integer, got {timesteps!r}"
            )
        checked_envs[bare] = {"suites": suites, "references": references, "timesteps": timesteps}
    return {
        "name": name,
        "algos": algos,
        "seeds": seeds,
        "variants": variants,
        "cpus_per_job": data.get("cpus_per_job", 1),
        "retries": data.get("retries", 2),
        "envs": checked_envs,
    }


def expand(sweep: Mapping[str, Any]) -> list[Job]:
    """The sweep's jobs: references first (they are quick), then every env × algo × variant × seed."""
    jobs = []
    cpus = sweep["cpus_per_job"]
    for env, spec in sweep["envs"].items():
        for policy in spec["references"]:
            jobs.append(Job("reference", env, policy, "-", None, None, {}, tuple(spec["suites"]), cpus))
    for env, spec in sweep["envs"].items():
        for algo in sweep["algos"]:
            for variant, overrides in sweep["variants"].items():
                for seed in sweep["seeds"]:
                    job = Job(
                        "train", env, algo, variant, seed, spec["timesteps"], overrides, tuple(spec["suites"]), cpus
                    )
                    jobs.append(job)
    return jobs


# ---------------------------------------------------------------------- the results file
def read_results(out: str | os.PathLike[str]) -> list[dict[str, Any]]:
    """The records of ``OUT/results.jsonl`` in order (none if it does not exist)."""
    path = Path(out) / RESULTS
    if not path.exists():
        return []
    records = []
    for number, line in enumerate(path.read_text().splitlines(), 1):
        if not line.strip():
            continue
        try:
            record = json.loads(line)
        except json.JSONDecodeError:
            raise SweepError(f"{path}: line {number} is not JSON (edit or delete it)") from None
        if not isinstance(record, dict) or not isinstance(record.get("job"), str):
            raise SweepError(f"{path}: line {number} is not a sweep record")
        records.append(record)
    return records


def latest_records(records: Iterable[Mapping[str, Any]]) -> dict[str, Mapping[str, Any]]:
    """The last record of each job (a rerun of a failed job appends a newer one)."""
    return {record["job"]: record for record in records}


def _write_results(out: Path, records: list[dict[str, Any]]) -> None:
    from rough_terrain_gym.agents.artifacts import atomic_write_bytes

    text = "".join(json.dumps(record, sort_keys=True, allow_nan=False) + "\n" for record in records)
    atomic_write_bytes(out / RESULTS, text.encode())


def _lock(out: Path) -> int | None:
    from rough_terrain_gym.agents.artifacts import LockHeld, hold_lock

    path = out / "sweep.lock"
    try:
        return hold_lock(path)
    except LockHeld:
        raise SweepError(f"out {out} is in use by another rtg sweep (it holds {path})") from None
    except OSError as err:
        raise SweepError(f"out {out}: cannot write {path.name} there ({err.strerror or err})") from None


# ---------------------------------------------------------------------- one job (on a worker)
def _config_with(job: Job, folder: Path) -> Path | None:
    """The algorithm's config with the variant's overrides for this env, written into the
    job's folder (None: no overrides, the packaged config as it is)."""
    if not job.overrides:
        return None
    from importlib.resources import files

    data = yaml.safe_load(files("rough_terrain_gym.configs").joinpath(ALGOS[job.algo]).read_text())
    entry = dict(data.get(job.env) or data.get("default") or {})
    own = dict(job.overrides)
    rtg_own = own.pop("rtg", {})
    entry.update(own)
    data[job.env] = entry
    data.setdefault("rtg", {})
    data["rtg"][job.env] = {**(data["rtg"].get(job.env) or {}), **rtg_own}
    path = folder / "config.yml"
    path.write_text(yaml.safe_dump(data, sort_keys=True))
    return path


def _train(job: Job, folder: Path) -> Path:
    """Train the job's run in ``folder``: resume the run a dead attempt left there if it has
    a checkpoint, else start afresh (a run with nothing saved is removed first)."""
    from rough_terrain_gym.agents import training

    for previous in sorted(p for p in folder.iterdir() if p.is_dir()):
        try:
            result = training.train(
                job.env, job.timesteps, resume=previous, progress=False, exp=job.algo, algo=job.algo
            )
        except (ValueError, OSError):
            # Nothing saved to resume from. Never a run another process holds: the lock says.
            training._unlock(training._lock_run(previous))
            shutil.rmtree(previous, ignore_errors=True)
            continue
        return _finished(result)
    config = _config_with(job, folder)
    result = training.train(
        job.env, job.timesteps, job.seed, config_path=config, out=folder, exp=job.algo, progress=False, algo=job.algo
    )
    return _finished(result)


def _finished(result: Any) -> Path:
    """The run folder of a run that trained to its end. A run stopped by SIGTERM or Ctrl-C saves
    its model and returns: scored, it would be recorded done, and skipped by every rerun, with
    the scores of a model that stopped part way (or of no clone at all)."""
    if result.interrupted:
        raise SweepError(
            f"training was interrupted at step {result.num_timesteps}: its checkpoints are kept, and a rerun resumes it"
        )
    return result.run_dir


def run_job(job: Job, out: str) -> dict[str, Any]:
    """Run one job in this process (a Ray worker, or the driver itself) and return its record.

    Writes ``OUT/runs/JOB/worker.pid`` first (which process runs it) and appends to
    ``attempts.log`` (each attempt, so a retried job shows its history)."""
    import torch

    from rough_terrain_gym.agents.suites import SUITES, run_suite

    start = time.perf_counter()
    torch.set_num_threads(job.cpus)
    folder = Path(out) / "runs" / job.id
    record: dict[str, Any] = {"job": job.id, "key": job.key, "params": job.params(), "attempts": None}
    try:
        folder.mkdir(parents=True, exist_ok=True)
        (folder / "worker.pid").write_text(f"{os.getpid()}\n")
        with open(folder / "attempts.log", "a") as log:
            log.write(f"{datetime.datetime.now(datetime.timezone.utc).isoformat()} pid {os.getpid()}\n")
        record["attempts"] = len((folder / "attempts.log").read_text().splitlines())
        if job.kind == "train":
            from rough_terrain_gym.agents.imitation import shared_collections

            # The variants that differ only in how they fit a clone share its collections.
            with shared_collections(Path(out) / COLLECTIONS):
                run_dir = _train(job, folder)
            policy = f"{job.algo}:{run_dir}"
            record["run_dir"] = os.path.relpath(run_dir, out)
        else:
            policy = job.algo
            record["run_dir"] = None
        record["suites"] = {name: {"sha256": SUITES[name], "episodes": run_suite(name, policy)} for name in job.suites}
        record["status"] = "done"
        record["error"] = None
    except Exception as err:  # recorded as failed; a rerun of the sweep tries again
        record.update(status="failed", error=f"{type(err).__name__}: {str(err).splitlines()[0] if str(err) else ''}")
        record.setdefault("suites", {})
    record["versions"] = _versions()
    record["wall_time_s"] = round(time.perf_counter() - start, 3)
    record["finished"] = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
    return record


def _versions() -> dict[str, str]:
    from importlib.metadata import version

    out = {"python": sys.version.split()[0]}
    for name in ("rough-terrain-gym", "numpy", "torch", "gymnasium", "stable-baselines3", "pymunk", "ray"):
        try:
            out[name] = version(name)
        except Exception:  # not installed (ray in a job run without it)
            out[name] = None
    return out


def noop_job(job: Job, out: str) -> dict[str, Any]:
    """A job that does nothing (for timing the scheduling itself: ``rtg bench sweep``)."""
    return {"job": job.id, "key": job.key, "params": job.params(), "status": "done", "error": None, "suites": {}}


# ---------------------------------------------------------------------- the driver
def _import_ray() -> Any:
    try:
        import ray
    except ImportError:
        raise SweepError(f"rtg sweep runs on Ray, which is not installed: {RAY_INSTALL_HINT}") from None
    return ray


@dataclasses.dataclass
class SweepSummary:
    """What a sweep run did: jobs done and failed over the whole file, skipped and run now."""

    name: str
    out: Path
    done: int
    failed: int
    skipped: int
    ran: int
    wall_time_s: float
    ray_start_s: float
    dispatch_s: float
    """From the first job's submission to the last record written (the scheduling and the jobs)."""


def run_sweep(
    sweep_path: str | os.PathLike[str],
    out: str | os.PathLike[str],
    address: str | None = None,
    max_parallel: int | None = None,
    say: Callable[[str], None] | None = None,
    progress: bool = False,
    runner: Callable[[Job, str], dict[str, Any]] = run_job,
) -> SweepSummary:
    """Run every job of the sweep file not already done in ``out``; see the module docstring.

    :param address: a Ray cluster's address (``ray://...`` or ``HOST:PORT``); None starts a
        local Ray here (or uses the one this process already started).
    :param max_parallel: most jobs in flight at once (default: as many as the cluster's CPUs
        hold, ``cpus_per_job`` each, counted when the sweep starts).
    :param say: called with each job's start and end line.
    :param progress: an overall tqdm bar on stderr.
    """
    sweep = load_sweep(sweep_path)
    if max_parallel is not None and (not isinstance(max_parallel, int) or max_parallel < 1):
        raise SweepError(f"max_parallel must be a positive integer, got {max_parallel!r}")
    ray = _import_ray()
    out = Path(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise SweepError(f"out {out}: cannot create it ({err.strerror or err})") from None
    say = say or (lambda line: None)
    lock = _lock(out)
    started = time.perf_counter()
    try:
        records = read_results(out)
        latest = latest_records(records)
        jobs = expand(sweep)
        todo = [j for j in jobs if not (latest.get(j.id, {}).get("status") == "done" and latest[j.id]["key"] == j.key)]
        skipped = len(jobs) - len(todo)
        ray_start = time.perf_counter()
        own_ray = not ray.is_initialized()
        if own_ray and todo:
            # Workers inherit this: numba, BLAS and torch must not each take every core.
            env_vars = {"OMP_NUM_THREADS": str(sweep["cpus_per_job"]), "MKL_NUM_THREADS": str(sweep["cpus_per_job"])}
            ray.init(
                address=address,
                include_dashboard=False,
                log_to_driver=False,
                configure_logging=False,
                runtime_env={"env_vars": env_vars},
            )
        ray_start_s = time.perf_counter() - ray_start
        dispatch_start = time.perf_counter()
        try:
            _dispatch(ray, todo, out, sweep, max_parallel, say, progress, runner, records)
            dispatch_s = time.perf_counter() - dispatch_start
        finally:
            if own_ray and todo:
                ray.shutdown()
        latest = latest_records(read_results(out))
        statuses = [latest.get(j.id, {}).get("status") for j in jobs]
        return SweepSummary(
            name=sweep["name"],
            out=out,
            done=statuses.count("done"),
            failed=statuses.count("failed"),
            skipped=skipped,
            ran=len(todo),
            wall_time_s=round(time.perf_counter() - started, 3),
            ray_start_s=round(ray_start_s, 3),
            dispatch_s=round(dispatch_s, 3),
        )
    finally:
        if lock is not None:
            os.close(lock)


def _dispatch(ray, todo, out, sweep, max_parallel, say, progress, runner, records) -> int:
    """Keep up to ``max_parallel`` jobs in flight; record each as it ends. Returns failures."""
    from tqdm import tqdm

    if not todo:
        return 0
    task = ray.remote(_remote_entry).options(
        num_cpus=sweep["cpus_per_job"], max_retries=sweep["retries"], retry_exceptions=False
    )
    # In flight: what the cluster's CPUs hold at once, so that a job's "start" line is when it
    # starts, not when it queues.
    fits = int(ray.cluster_resources().get("CPU", 1)) // sweep["cpus_per_job"]
    limit = max_parallel or max(fits, 1)
    pending = list(todo)
    running: dict[Any, Job] = {}
    failed = 0
    bar = tqdm(total=len(todo), desc="jobs", unit="job", disable=not progress, file=sys.stderr)
    try:
        while pending or running:
            while pending and len(running) < limit:
                job = pending.pop(0)
                running[task.remote(runner, job, str(out))] = job
                say(f"start {job.id}")
            ready, _ = ray.wait(list(running), num_returns=1)
            for ref in ready:
                job = running.pop(ref)
                try:
                    record = ray.get(ref)
                except Exception as err:  # the worker died more often than retries allow
                    record = {
                        "job": job.id,
                        "key": job.key,
                        "params": job.params(),
                        "status": "failed",
                        "error": f"{type(err).__name__}: {_first_line(err)}",
                        "suites": {},
                    }
                record["sweep"] = sweep["name"]
                records.append(record)
                _write_results(out, records)
                failed += record["status"] != "done"
                wall = record.get("wall_time_s")
                tail = f" in {wall:.1f} s" if isinstance(wall, (int, float)) and math.isfinite(wall) else ""
                say(f"{record['status']} {job.id}{tail}" + (f": {record['error']}" if record.get("error") else ""))
                bar.update(1)
                bar.set_postfix(done=bar.n - failed, failed=failed, left=len(pending) + len(running))
    finally:
        bar.close()
    return failed


def _remote_entry(runner: Callable[[Job, str], dict[str, Any]], job: Job, out: str) -> dict[str, Any]:
    return runner(job, out)


def _first_line(err: BaseException) -> str:
    text = str(err).strip()
    return text.splitlines()[-1] if text else type(err).__name__
