"""Behaviour cloning from a reference policy, as ``rtg train``'s optional pre-training step.

A config asks for it under ``rtg: {ENV_ID: {pretrain: {...}}}``:

* ``reference``: the policy to imitate: ``cg``, the thesis's pose optimizer (SRR), or ``dfs``, the
  thesis's depth-first maximum-velocity plan of each episode's profile, replayed (traverse);
* ``samples``: how many labelled states to collect (env steps, over ``envs`` envs at once);
* ``noise``: the standard deviation of the noise added to the executed action, in the policy's
  action units; each env draws its own scale uniformly from [0, ``noise``]. The label is
  always the reference's action in the state reached, so the data covers the states a learner's
  errors lead to, and how the reference recovers from them (Laskey et al. 2017, "DART");
* ``replan_every`` (``dfs`` only): the steps between plans made afresh from the state the noisy
  car is in (``DFSReplayPolicy.plan_from_here``), so that the labels say how the planner would go
  on from there rather than replay a plan the car has left; 0 plans once an episode;
* ``dagger`` (``dfs`` only): rounds of DAgger (Ross et al. 2011) after the first fit: the clone
  drives (its deterministic action, with the same noise), the planner labels the states it
  reaches, and the policy is fitted again on everything collected so far; each round collects
  ``samples`` states more;
* ``balance`` (``dfs`` only): how far the regression evens out the torques it is taught, from 0
  (plain mean squared error, every state alike) to 1 (every tenth of the torque range, [-1, -0.8)
  to [0.8, 1], weighs as much as any other in all): a state's weight is its bin's count to the
  power ``-balance`` (a bin of under 1 % of the states counts as 1 %). DFS drives at full
  torque in most states, and the braking before a jump, rare in the data, is what keeps the car
  upright on landing: plain regression fits the common case there (:func:`label_weights`);
* ``loss``: ``mse`` (the default), squared error, whose fit in a state taught several actions is
  their (weighted) mean; or ``l1``, absolute error, whose fit is their (weighted) median, per
  action component. Where DFS in like states holds full torque in some and brakes in others,
  the mean is a torque neither uses (0.4 for 70 % full, 30 % braking), too slow for a ramp and
  too fast for the landing; the median is one of the two, the one with more weight, so that with
  ``balance`` the braking wins where its weighted share passes a half;
* ``critic_warmup``: steps of the run after the fit in which the learner updates its critic
  alone (:func:`agents.training.critic_warmup`): the actor, and PPO's exploration, stay the
  clone's while the critic learns the clone's returns, so that the first policy updates follow
  a fitted critic rather than a random one; 0 (the default) trains both from the start;
* ``freeze_normalization``: true holds the observation normalization's statistics, set from
  the collected states, for the rest of the run (:func:`agents.training.frozen_observation_normalization`).
  By default (false) VecNormalize goes on updating them from the learner's own rollouts, and
  the clone's inputs move under it: 400,000 steps of PPO at learning rate 0, weights untouched,
  took the traverse clone's rough 0.3 profiles from 6 of 6 to 2 (README, *The traverse recipe*);
* ``anchor_steps``, ``anchor_learning_rate``: after the fit, the clone as an anchor for the
  learner (in the manner of Rajeswaran et al. 2018's demo-augmented policy gradient): before
  each rollout past ``critic_warmup``, ``anchor_steps`` minibatches (of ``batch_size``) of the
  same weighted regression on the collected states, at a learning rate falling linearly from
  ``anchor_learning_rate`` (the default 1e-4) at the run's start to 0 at its end, or at
  ``anchor_until`` steps where that is set (then the anchor stops and PPO goes on alone)
  (:func:`clone_anchor`). PPO alone would trade the clone's braking for speed in its first few
  hundred thousand steps; the anchor pulls the actor back toward the reference's actions
  while the returns move it. 0 (the default): no anchor. The anchor fits the first
  collection's states, not DAgger's;
* ``reference_weights`` (``cg`` only): eq 12's weights for the teacher's objective in place of
  the rover's, a mapping of ``stability_weights`` (K_1..K_4), ``shoulder_weight`` (K_5, K_6) and
  ``arm_weight``. The env's reward, and the ``cg`` reference it is scored beside, keep the
  rover's. CG minimizes its index, which prices clearance as well as stability, so a clone of
  it ties CG's mean stability and wins or loses it by a hair seed to seed; a teacher that
  prices the shoulders' clearance a little lower and the arm's higher holds more margin and
  moves its joints less, at a small cost in return (README, *The SRR recipe*);
* ``env_kwargs``: the collecting envs' own kwargs, merged over the run's (``rtg.env_kwargs``):
  clone on one distribution and train on another. They may not change what the policy senses
  (:data:`envs.SENSING_KWARGS`) or its actions (``per_wheel_torque``);
* ``epochs``, ``batch_size``, ``learning_rate``: the regression of the policy's mean action on
  the labels (Adam, on ``loss``).

The labels are in the policy's own action coordinates: through a config's ``env_wrapper``
(:mod:`agents.wrappers`) the reference's target becomes the joint move that reaches it.
Observation normalization starts from the collected states' mean and variance, so the learner
(PPO, SAC or TD3), which goes on from the cloned policy, sees the inputs it was cloned on. The
off-policy learners' critics start untrained: cloning sets the actor only.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

PRETRAIN_KEYS = {
    "reference",
    "samples",
    "envs",
    "noise",
    "epochs",
    "batch_size",
    "learning_rate",
    "replan_every",
    "dagger",
    "env_kwargs",
    "balance",
    "loss",
    "critic_warmup",
    "freeze_normalization",
    "anchor_steps",
    "anchor_learning_rate",
    "anchor_until",
    "reference_weights",
}
PLANNED_ONLY = ("replan_every", "dagger", "balance")
"""The keys of the ``dfs`` reference alone."""
REFERENCE_WEIGHTS = ("stability_weights", "shoulder_weight", "arm_weight")
"""The rover parameters that ``reference_weights`` may set for the ``cg`` teacher: eq 12's
weights, which say what the optimizer trades for what, never the rover's geometry or mass."""
REFERENCES = {"SRRReconfig-v0": ("cg",), "HighSpeedTraverse-v0": ("dfs",)}
"""The references each env id can clone."""
MAX_SAMPLES = 5_000_000
"""The most states one pre-training collects: the data and its float64 copies take about
1 kB a state (31 observations and 5 labels), so 5e6 needs some 5 GB, and more would fail for
memory after the run's folder exists."""
DEFAULTS = {
    "envs": 64,
    "noise": 0.3,
    "epochs": 20,
    "batch_size": 256,
    "learning_rate": 1e-3,
    "replan_every": 0,
    "dagger": 0,
    "balance": 0.0,
    "loss": "mse",
    "critic_warmup": 0,
    "freeze_normalization": False,
    "anchor_steps": 0,
    "anchor_learning_rate": 1e-4,
    "anchor_until": 0,
}
LOSSES = ("mse", "l1")
"""The regression losses a clone is fitted with: squared and absolute error."""
BALANCE_BINS = 10
"""The equal bins over the torque range [-1, 1] that ``balance`` evens out."""
MIN_BIN_SHARE = 0.01
"""The least share of the states a bin is counted as by ``balance``."""
COLLECT_SEED_OFFSET = 20_000
"""The collection envs are seeded ``seed + 20,000``: their terrains are training terrains, and
none is the first of a training env's episodes."""


def check_pretrain(env_id: str, value: Any) -> None:
    """A config's ``pretrain`` mapping (or null); ValueError naming the bad key or value."""
    if value is None:
        return
    where = f"{env_id}: rtg.pretrain"
    if not isinstance(value, dict):
        raise ValueError(f"{where} must be a mapping, got {value!r:.80}")
    unknown = sorted(set(value) - PRETRAIN_KEYS, key=str)
    if unknown:
        raise ValueError(f"{where}: unknown key {unknown[0]!r}; choose from {sorted(PRETRAIN_KEYS)}")
    from rough_terrain_gym.envs import registered_id

    allowed = REFERENCES.get(registered_id(env_id), ())
    if value.get("reference") not in allowed:
        got = value.get("reference")
        raise ValueError(f"{where}.reference must be one of {list(allowed)} for {env_id}, got {got!r:.80}")
    if "env_kwargs" in value:
        from rough_terrain_gym.agents.training import check_env_kwargs
        from rough_terrain_gym.envs import SENSING_KWARGS

        check_env_kwargs(env_id, value["env_kwargs"], f"{where}.env_kwargs")
        shared = {"per_wheel_torque", *SENSING_KWARGS.get(registered_id(env_id), ())}
        fixed = sorted(set(value["env_kwargs"]) & shared)
        if fixed:
            raise ValueError(
                f"{where}.env_kwargs may not set {fixed[0]!r}: the clone must sense and act as the learner does "
                "(set it in rtg.env_kwargs, for both)"
            )
    for key in PLANNED_ONLY:
        if key in value and value["reference"] != "dfs":
            raise ValueError(f"{where}.{key} is for reference 'dfs' only, not {value['reference']!r}")
    if "reference_weights" in value:
        _check_reference_weights(where, value)
    wholes = (("samples", 1, MAX_SAMPLES), ("envs", 1, 4096), ("epochs", 1, 10**4), ("batch_size", 1, 2**20))
    ranges = (
        ("replan_every", 0, 10**6),
        ("dagger", 0, 20),
        ("critic_warmup", 0, 10**12),
        ("anchor_steps", 0, 10**4),
        ("anchor_until", 0, 10**12),
    )
    for key, low, high in (*wholes, *ranges):
        if key == "samples" or key in value:
            number = value.get(key)
            if isinstance(number, float) and number.is_integer():  # YAML's !!float 2e5, as n_timesteps may be
                number = int(number)
            if isinstance(number, bool) or not isinstance(number, int) or not low <= number <= high:
                raise ValueError(f"{where}.{key} must be a whole number from {low} to {high:g}, got {number!r:.80}")
    until, warmup = value.get("anchor_until", 0), value.get("critic_warmup", 0)
    if until and not value.get("anchor_steps"):
        raise ValueError(f"{where}.anchor_until ends an anchor: set anchor_steps too, got anchor_until {until}")
    if until and until <= warmup:
        raise ValueError(
            f"{where}.anchor_until must be past critic_warmup ({warmup}), when the anchor starts, got {until}"
        )
    if "freeze_normalization" in value and not isinstance(value["freeze_normalization"], bool):
        got = value["freeze_normalization"]
        raise ValueError(f"{where}.freeze_normalization must be true or false, got {got!r:.80}")
    if "loss" in value and value["loss"] not in LOSSES:
        raise ValueError(f"{where}.loss must be one of {list(LOSSES)}, got {value['loss']!r:.80}")
    rates = (("learning_rate", 1e-8, 1.0), ("anchor_learning_rate", 1e-8, 1.0))
    for key, low, high in (("noise", 0.0, 2.0), *rates, ("balance", 0.0, 1.0)):
        if key in value:
            number = value[key]
            if isinstance(number, bool) or not isinstance(number, (int, float)) or not low <= number <= high:
                raise ValueError(f"{where}.{key} must be a number from {low:g} to {high:g}, got {number!r:.80}")


def _check_reference_weights(where: str, value: dict[str, Any]) -> None:
    weights = value["reference_weights"]
    if value["reference"] != "cg":
        raise ValueError(f"{where}.reference_weights is for reference 'cg' only, not {value['reference']!r}")
    if not isinstance(weights, dict) or not weights:
        raise ValueError(f"{where}.reference_weights must be a non-empty mapping, got {weights!r:.80}")
    unknown = sorted(set(weights) - set(REFERENCE_WEIGHTS), key=str)
    if unknown:
        raise ValueError(
            f"{where}.reference_weights: unknown key {unknown[0]!r}; choose from {list(REFERENCE_WEIGHTS)}"
        )
    from rough_terrain_gym.envs.srr.rover import RoverParams

    try:
        _teacher_params(RoverParams(), weights)
    except (TypeError, ValueError) as error:
        raise ValueError(f"{where}.reference_weights: {error}") from None


def _teacher_params(params: Any, weights: dict[str, Any]) -> Any:
    """``params`` with eq 12's weights replaced by ``weights`` (validated as rover parameters)."""
    import dataclasses

    values = dict(weights)
    if "stability_weights" in values:
        stability = values["stability_weights"]
        if isinstance(stability, (str, bytes)) or not hasattr(stability, "__len__"):
            raise ValueError(f"rover parameter 'stability_weights' must be 4 numbers, got {stability!r:.80}")
        values["stability_weights"] = tuple(stability)
    for name in ("shoulder_weight", "arm_weight"):
        if isinstance(values.get(name), bool):  # a YAML yes/no is not a weight
            raise ValueError(f"rover parameter {name!r} must be a non-negative number, got {values[name]!r}")
    return dataclasses.replace(params, **values)


def settings(value: dict[str, Any]) -> dict[str, Any]:
    """The pre-training settings with their defaults filled in."""
    return {**DEFAULTS, **value}


def reference_policy(options: dict[str, Any], env: Any) -> Any:
    """The teacher: the named reference, for ``cg`` with ``reference_weights`` in its objective."""
    from rough_terrain_gym.agents.evaluation import make_policy

    weights = options.get("reference_weights")
    if not weights:
        return make_policy(options["reference"], env)
    from rough_terrain_gym.planners.policies import CGReconfigPolicy

    return CGReconfigPolicy.from_env(env, _teacher_params(env.unwrapped.params, weights))


COLLECTION_KEYS = ("reference", "samples", "envs", "noise", "replan_every")
"""The pre-training settings a collection depends on; the others (``epochs``, ``balance``,
``loss``, ...) change only the fit."""
_shared_folder: Path | None = None


@contextlib.contextmanager
def shared_collections(folder: str | os.PathLike[str]) -> Iterator[Path]:
    """Within it, :func:`collect` keeps each collection in ``folder`` under a key of all it
    depends on, and loads it where another collect asks for the same (a sweep's variants that
    differ only in how they fit share their seeds' collections: a DFS collection of 200,000
    states takes some 15 minutes, its fit two). The key holds the package's version, not its
    code: after changing the code, use a fresh folder."""
    global _shared_folder
    previous, _shared_folder = _shared_folder, Path(folder)
    try:
        yield _shared_folder
    finally:
        _shared_folder = previous


def collection_key(
    env_id: str, env_kwargs: dict[str, Any], options: dict[str, Any], seed: int, env_wrapper: str | None
) -> str:
    """SHA-256 of what a collection depends on: the env, its kwargs, :data:`COLLECTION_KEYS`,
    the seed, the action wrapper and this package's version."""
    from importlib.metadata import version

    collected = {key: settings(options).get(key) for key in COLLECTION_KEYS}
    if options.get("reference_weights"):  # only where set, so that the keys made before it stay
        collected["reference_weights"] = options["reference_weights"]
    payload = {
        "env_id": env_id,
        "env_kwargs": env_kwargs,
        "options": collected,
        "seed": seed,
        "env_wrapper": env_wrapper,
        "version": version("rough-terrain-gym"),
    }
    return hashlib.sha256(json.dumps(payload, sort_keys=True, default=repr).encode()).hexdigest()


def collect(
    env_id: str, env_kwargs: dict[str, Any], options: dict[str, Any], seed: int, env_wrapper: str | None
) -> tuple[np.ndarray, np.ndarray]:
    """``options["samples"]`` states visited by the noisy reference, with the reference's
    action in each, in the policy's coordinates: (observations (n, obs), labels (n, act)).
    Inside :func:`shared_collections`, loaded from its folder where collected before."""
    if _shared_folder is None:
        return _collect_fresh(env_id, env_kwargs, options, seed, env_wrapper)
    path = _shared_folder / f"{collection_key(env_id, env_kwargs, options, seed, env_wrapper)}.npz"
    if path.exists():
        with np.load(path) as data:
            return data["observations"], data["labels"]
    observations, labels = _collect_fresh(env_id, env_kwargs, options, seed, env_wrapper)
    _shared_folder.mkdir(parents=True, exist_ok=True)
    # Written whole, then renamed: a job killed mid-write, or one beside it collecting the
    # same, never leaves a torn file for another to load.
    partial = path.with_name(f"{path.stem}.{os.getpid()}.partial.npz")
    np.savez(partial, observations=observations, labels=labels)
    os.replace(partial, path)
    return observations, labels


def _collect_fresh(
    env_id: str, env_kwargs: dict[str, Any], options: dict[str, Any], seed: int, env_wrapper: str | None
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`collect`, always collecting."""
    from rough_terrain_gym.agents.training import make_env, make_vec_env, native_vec_env_ids
    from rough_terrain_gym.agents.wrappers import action_map
    from rough_terrain_gym.envs import registered_id

    if options["reference"] == "dfs":
        if env_wrapper is not None:
            raise ValueError(f"cloning dfs labels the env's own actions: env_wrapper {env_wrapper!r} is not supported")
        return _collect_planned(env_id, env_kwargs, options, seed)
    n_envs = min(int(options["envs"]), int(options["samples"]))
    one = make_env(env_id, env_kwargs)
    try:
        reference = reference_policy(options, one)
        mapping = action_map(env_wrapper, one)
    finally:
        one.close()
    native = registered_id(env_id) in native_vec_env_ids()
    venv = make_vec_env(env_id, n_envs, seed + COLLECT_SEED_OFFSET, env_kwargs, "native" if native else "dummy")
    rng = np.random.default_rng(seed + COLLECT_SEED_OFFSET)
    scale = rng.uniform(0.0, float(options["noise"]), size=(n_envs, 1))
    samples = int(options["samples"])
    observations, labels = [], []
    try:
        obs = venv.reset()
        taken = 0
        while taken < samples:
            target, _ = reference.predict(obs, deterministic=True)
            label = target if mapping is None else mapping.moves(obs, target)
            keep = min(n_envs, samples - taken)
            observations.append(obs[:keep].copy())
            labels.append(label[:keep].astype(np.float32))
            taken += keep
            executed = np.clip(label + scale * rng.standard_normal(label.shape), -1.0, 1.0)
            action = executed if mapping is None else mapping.targets(obs, executed)
            obs, _, _, _ = venv.step(action.astype(np.float32))
    finally:
        venv.close()
    return np.concatenate(observations), np.concatenate(labels)


def _collect_planned(
    env_id: str,
    env_kwargs: dict[str, Any],
    options: dict[str, Any],
    seed: int,
    driver: Callable[[np.ndarray], np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`collect` for ``dfs``: each env plans its episode's profile at every reset (and
    afresh from where the car is every ``replan_every`` steps), one env at a time, since the
    planner needs each env's own simulation. The envs are seeded as :func:`collect`'s.

    :param driver: the action executed (before the noise) in an observation, where it is not
        the label: DAgger's learner."""
    from rough_terrain_gym.agents.training import make_env
    from rough_terrain_gym.planners.traverse_policies import DFSReplayPolicy

    n_envs = min(int(options["envs"]), int(options["samples"]))
    samples, replan_every = int(options["samples"]), int(options["replan_every"])
    rng = np.random.default_rng(seed + COLLECT_SEED_OFFSET)
    scale = rng.uniform(0.0, float(options["noise"]), size=n_envs)
    envs = [make_env(env_id, env_kwargs) for _ in range(n_envs)]
    observations, labels = [], []
    try:
        obs = [env.reset(seed=seed + COLLECT_SEED_OFFSET + i)[0] for i, env in enumerate(envs)]
        plans = [_episode_plan(env, obs, i) for i, env in enumerate(envs)]
        steps = [0] * n_envs
        while len(labels) < samples:
            for i, env in enumerate(envs):
                if len(labels) == samples:
                    break
                if replan_every and steps[i] and steps[i] % replan_every == 0:
                    # Where the car is lost (no torque crosses the next segment), the old plan's
                    # label stands: the episode is ending in a failure whatever is done.
                    plans[i] = DFSReplayPolicy.plan_from_here(env) or plans[i]
                label, _ = plans[i].predict(obs[i])
                observations.append(obs[i])
                labels.append(label)
                driven = label if driver is None else driver(obs[i])
                executed = np.clip(driven + scale[i] * rng.standard_normal(label.shape), -1.0, 1.0)
                obs[i], _, terminated, truncated, _ = env.step(executed.astype(np.float32))
                steps[i] += 1
                if terminated or truncated:
                    obs[i], _ = env.reset()
                    plans[i], steps[i] = _episode_plan(env, obs, i), 0
    finally:
        for env in envs:
            env.close()
    return np.asarray(observations, dtype=np.float32), np.asarray(labels, dtype=np.float32)


def _episode_plan(env: Any, obs: list[np.ndarray], i: int) -> Any:
    """The DFS plan of the episode env ``i`` has just been reset into; an episode whose plan
    crosses not even its first segment has nothing to teach, and the env moves on to the next
    (``obs[i]`` becomes its first observation)."""
    from rough_terrain_gym.planners.traverse_policies import DFSReplayPolicy

    for _ in range(100):
        plan = DFSReplayPolicy.plan_for(env)
        if plan.torques.size:
            return plan
        obs[i], _ = env.reset()
    raise ValueError("cloning dfs: 100 profiles in a row where the plan crosses no segment: nothing to clone")


def torque_bins(torques: np.ndarray) -> np.ndarray:
    """Each torque's bin, 0 to :data:`BALANCE_BINS` - 1, of equal bins over [-1, 1] (1 in the last)."""
    level = np.clip(np.asarray(torques, dtype=np.float64), -1.0, 1.0)
    return np.minimum(((level + 1.0) / 2.0 * BALANCE_BINS).astype(int), BALANCE_BINS - 1)


def label_weights(labels: np.ndarray, balance: float) -> np.ndarray:
    """Each state's weight in the regression, with mean 1: its label's bin (of
    :data:`BALANCE_BINS` over [-1, 1], by the mean of the action's components) counted, to the
    power ``-balance``, a bin counting as at least :data:`MIN_BIN_SHARE` of the states. At 0
    every state weighs 1; at 1 every bin of at least that share weighs the same in all."""
    bins = torque_bins(np.asarray(labels, dtype=np.float64).reshape(len(labels), -1).mean(axis=1))
    counts = np.bincount(bins, minlength=BALANCE_BINS).astype(np.float64)
    # A bin of a handful of states would give each of them the weight of thousands, and one
    # batch's gradient to match: a bin counts as at least MIN_BIN_SHARE of the states.
    counts = np.maximum(counts, MIN_BIN_SHARE * len(bins))
    weights = counts[bins] ** -float(balance)
    return weights / weights.mean()


def clone(model: Any, observations: np.ndarray, labels: np.ndarray, options: dict[str, Any], seed: int) -> list[float]:
    """Fit ``model``'s deterministic action (PPO's policy mean, SAC's and TD3's actor) to
    ``labels`` on ``observations`` (raw: normalized here with the model's VecNormalize, whose
    statistics are set to the data's first), each state weighted by :func:`label_weights`, on
    ``options["loss"]``. Returns the (unweighted) mean squared error of each epoch."""
    import torch

    from rough_terrain_gym.agents.algorithms import (
        actor_action,
        actor_parameters,
        after_cloning,
        labels_in_policy_units,
    )

    venv = model.get_vec_normalize_env()
    if venv is not None and venv.norm_obs:
        venv.obs_rms.mean = observations.mean(axis=0).astype(np.float64)
        venv.obs_rms.var = observations.var(axis=0).astype(np.float64)
        venv.obs_rms.count = float(len(observations))
        inputs = venv.normalize_obs(observations)
    else:
        inputs = observations
    algo = _algo_of(model)
    policy = model.policy
    x = torch.as_tensor(np.asarray(inputs, dtype=np.float32))
    y = torch.as_tensor(np.asarray(labels_in_policy_units(algo, policy, labels), dtype=np.float32))
    balance = float(options.get("balance", 0.0))
    w = torch.as_tensor(label_weights(labels, balance), dtype=torch.float32)
    absolute = options.get("loss", "mse") == "l1"
    optimizer = torch.optim.Adam(actor_parameters(algo, policy), lr=float(options["learning_rate"]))
    generator = torch.Generator().manual_seed(seed)
    batch = int(options["batch_size"])
    losses = []
    policy.set_training_mode(True)
    for _ in range(int(options["epochs"])):
        order = torch.randperm(len(x), generator=generator)
        total = 0.0
        for start in range(0, len(x), batch):
            index = order[start : start + batch]
            action = actor_action(algo, policy, x[index])
            loss = _regression_loss(action, y[index], w[index], absolute, balance)
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            total += torch.nn.functional.mse_loss(action.detach(), y[index], reduction="sum").item() / y.shape[1]
        losses.append(total / len(x))
    policy.set_training_mode(False)
    after_cloning(algo, policy)
    return losses


def _regression_loss(action: Any, label: Any, weight: Any, absolute: bool, balance: float) -> Any:
    """The clone's loss on a minibatch: squared (or, ``absolute``, absolute) error, each state
    weighted by ``weight`` where ``balance`` or ``absolute`` asks for weights."""
    import torch

    if absolute or balance:
        error = (action - label).abs() if absolute else (action - label).pow(2)
        return (weight * error.mean(dim=1)).mean()
    # As it always was, so that the recipes before ``balance`` refit bit for bit.
    return torch.nn.functional.mse_loss(action, label)


def clone_anchor(
    model: Any, observations: np.ndarray, labels: np.ndarray, options: dict[str, Any], seed: int, total: int
) -> Any:
    """A callback that, before each rollout of a run of ``total`` steps once the run is past
    ``options["critic_warmup"]`` steps (counted from its start, so a resumed run keeps the
    schedule), fits the model's deterministic action to ``labels`` on ``observations`` (raw:
    normalized with the model's VecNormalize at each call) for ``options["anchor_steps"]``
    minibatches of the clone's weighted loss, at ``anchor_learning_rate`` x the share left of the
    run, or of its first ``options["anchor_until"]`` steps where that is set (none after them):
    ``pretrain.anchor_steps``. Before a rollout, so that PPO's rollout and its update are
    both of the anchored policy: it stays on-policy."""
    import torch
    from stable_baselines3.common.callbacks import BaseCallback

    from rough_terrain_gym.agents.algorithms import actor_action, actor_parameters, labels_in_policy_units

    options = settings(options)
    algo = _algo_of(model)
    steps, start = int(options["anchor_steps"]), int(options["critic_warmup"])
    balance, absolute = float(options["balance"]), options["loss"] == "l1"
    batch, rate = int(options["batch_size"]), float(options["anchor_learning_rate"])
    end = min(int(options["anchor_until"]) or total, total)
    y = torch.as_tensor(np.asarray(labels_in_policy_units(algo, model.policy, labels), dtype=np.float32))
    w = torch.as_tensor(label_weights(labels, balance), dtype=torch.float32)
    generator = torch.Generator().manual_seed(seed)

    class CloneAnchor(BaseCallback):
        def _on_training_start(self) -> None:
            self.optimizer = torch.optim.Adam(actor_parameters(algo, self.model.policy), lr=rate)

        def _on_rollout_start(self) -> None:
            done = self.model.num_timesteps
            if not steps or done <= start or done >= end:
                return
            venv = self.model.get_vec_normalize_env()
            inputs = venv.normalize_obs(observations) if venv is not None and venv.norm_obs else observations
            x = torch.as_tensor(np.asarray(inputs, dtype=np.float32))
            for group in self.optimizer.param_groups:
                group["lr"] = rate * (1.0 - done / end)
            policy = self.model.policy
            policy.set_training_mode(True)
            for _ in range(steps):
                index = torch.randint(len(x), (batch,), generator=generator)
                loss = _regression_loss(actor_action(algo, policy, x[index]), y[index], w[index], absolute, balance)
                self.optimizer.zero_grad()
                loss.backward()
                self.optimizer.step()
            policy.set_training_mode(False)
            self.logger.record("train/anchor_loss", loss.item())

        def _on_step(self) -> bool:
            return True

    return CloneAnchor()


def _algo_of(model: Any) -> str:
    from rough_terrain_gym.agents.algorithms import ALGOS

    name = type(model).__name__.lower()
    if name not in ALGOS:
        raise ValueError(f"behaviour cloning fits models of {list(ALGOS)}, not {type(model).__name__}")
    return name


def pretrain(model: Any, config: Any, seed: int) -> tuple[dict[str, Any], tuple[np.ndarray, np.ndarray]]:
    """Behaviour cloning of ``config.rtg["pretrain"]``'s reference into ``model``: what it did,
    and the first collection's (observations, labels), which :func:`clone_anchor` fits."""
    options = settings(config.rtg["pretrain"])
    env_kwargs = _collecting_env_kwargs(config, options)
    observations, labels = first = collected(config, seed)
    losses = clone(model, observations, labels, options, seed)
    done = {"reference": options["reference"], "samples": len(labels), "mse_first": losses[0], "mse_last": losses[-1]}
    if options.get("reference_weights"):
        done["reference_weights"] = dict(options["reference_weights"])
    for round_ in range(1, int(options["dagger"]) + 1):
        # Each round's envs start on other training terrains: seed + round * the env count.
        more = _collect_planned(
            config.env_id, env_kwargs, options, seed + round_ * int(options["envs"]), _driver(model)
        )
        observations, labels = np.concatenate([observations, more[0]]), np.concatenate([labels, more[1]])
        losses = clone(model, observations, labels, options, seed + round_)
        done.update(samples=len(labels), mse_last=losses[-1], dagger=round_)
    return done, first


def collected(config: Any, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """The first collection :func:`pretrain` fits for ``config`` and ``seed`` (collected, or
    loaded from a shared folder); again for a resumed run's :func:`clone_anchor`."""
    options = settings(config.rtg["pretrain"])
    return collect(config.env_id, _collecting_env_kwargs(config, options), options, seed, config.env_wrapper)


def _collecting_env_kwargs(config: Any, options: dict[str, Any]) -> dict[str, Any]:
    """The collecting envs' kwargs: ``options["env_kwargs"]`` merged over the run's."""
    return {**config.env_kwargs, **(options.get("env_kwargs") or {})}


def _driver(model: Any) -> Callable[[np.ndarray], np.ndarray]:
    """The model's deterministic action in one raw observation, normalized as it was fitted."""
    venv = model.get_vec_normalize_env()

    def act(observation: np.ndarray) -> np.ndarray:
        inputs = observation[None] if venv is None else venv.normalize_obs(observation[None])
        return model.predict(inputs, deterministic=True)[0][0]

    return act
