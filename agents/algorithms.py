"""The algorithms ``rtg train`` trains: PPO (on-policy) and SAC and TD3 (off-policy), from
stable-baselines3.

A config names its algorithm in its ``rtg:`` entry (``algo: sac``; PPO where it says
nothing, as every config and model file before there was a choice); the packaged configs are
``configs/ppo.yml``, ``configs/sac.yml`` and ``configs/td3.yml``, rl-baselines3-zoo's one file
an algorithm. This module is the data that differs between them: the constructor arguments a
config may set, the policy class a bundle holds, its optimizers' members in the model zip, and
the actor that behaviour cloning fits. Checking the values is :mod:`agents.training`'s.
"""

from __future__ import annotations

from typing import Any

ALGOS = ("ppo", "sac", "td3")
DEFAULT_ALGO = "ppo"
OFF_POLICY = ("sac", "td3")

_OFF_POLICY_KEYS = {
    "learning_rate",
    "buffer_size",
    "learning_starts",
    "batch_size",
    "tau",
    "gamma",
    "train_freq",
    "gradient_steps",
    "stats_window_size",
}
CONSTRUCTOR_KEYS = {
    "ppo": {
        "learning_rate",
        "n_steps",
        "batch_size",
        "n_epochs",
        "gamma",
        "gae_lambda",
        "clip_range",
        "clip_range_vf",
        "normalize_advantage",
        "ent_coef",
        "vf_coef",
        "max_grad_norm",
        "use_sde",
        "sde_sample_freq",
        "target_kl",
        "stats_window_size",
    },
    "sac": _OFF_POLICY_KEYS
    | {"ent_coef", "target_update_interval", "target_entropy", "use_sde", "sde_sample_freq", "use_sde_at_warmup"},
    "td3": _OFF_POLICY_KEYS | {"policy_delay", "target_policy_noise", "target_noise_clip"},
}
"""Each algorithm's stable-baselines3 constructor arguments that a config may set."""

NOISE_KEYS = {"noise_type", "noise_std"}
"""rl-baselines3-zoo's keys for the off-policy algorithms' exploration noise on the executed
action (``noise_type: normal``, ``noise_std``: its standard deviation in the policy's action
units); the zoo builds the ``action_noise`` from them, and so does rtg."""
NOISE_TYPES = ("normal",)

POLICY_KWARGS_KEYS = {
    "ppo": {"net_arch", "log_std_init", "ortho_init", "activation_fn", "squash_output", "full_std"},
    "sac": {"net_arch", "log_std_init", "activation_fn", "n_critics"},
    "td3": {"net_arch", "activation_fn", "n_critics"},
}
NET_ARCH_PARTS = {"ppo": ("pi", "vf"), "sac": ("pi", "qf"), "td3": ("pi", "qf")}
"""The networks a ``net_arch`` mapping may size: PPO's actor and value, the others' actor and Q."""
MAX_CRITICS = 8

OPTIMIZER_MEMBERS = {
    "ppo": ("policy.optimizer",),
    "sac": ("actor.optimizer", "critic.optimizer"),
    "td3": ("actor.optimizer", "critic.optimizer"),
}
"""The optimizers' state dicts in a model zip (``NAME.pth``), besides ``policy.pth``; a SAC
with a learned entropy coefficient has ``ent_coef_optimizer`` too, and its coefficient in
``pytorch_variables.pth``."""


def algo_of(rtg: dict[str, Any]) -> str:
    """The algorithm of a config's (or sidecar's) rtg settings."""
    return rtg.get("algo", DEFAULT_ALGO)


def check_algo(where: str, algo: Any) -> str:
    if algo not in ALGOS:
        raise ValueError(f"{where}: algo must be one of {list(ALGOS)}, got {algo!r:.80}")
    return algo


def model_class(algo: str) -> Any:
    import stable_baselines3

    return getattr(stable_baselines3, algo.upper())


def policy_class(algo: str) -> Any:
    """The MlpPolicy class of ``algo``'s models."""
    if algo == "ppo":
        from stable_baselines3.common.policies import ActorCriticPolicy

        return ActorCriticPolicy
    if algo == "sac":
        from stable_baselines3.sac.policies import SACPolicy

        return SACPolicy
    from stable_baselines3.td3.policies import TD3Policy

    return TD3Policy


def learns_entropy(entry: dict[str, Any]) -> bool:
    """Whether a SAC of these hyperparameters learns its entropy coefficient (``auto``,
    ``auto_<initial>``: then the zip holds its optimizer and its log)."""
    return str(entry.get("ent_coef", "auto")).startswith("auto")


def actor_parameters(algo: str, policy: Any) -> list[Any]:
    """The parameters behaviour cloning fits: those of the network that gives the action."""
    if algo == "ppo":
        parameters = [*policy.pi_features_extractor.parameters(), *policy.mlp_extractor.policy_net.parameters()]
        return parameters + list(policy.action_net.parameters())
    return list(policy.actor.parameters())


def acting_parameters(algo: str, policy: Any) -> list[Any]:
    """The parameters that set the executed action's distribution: the actor's, and PPO's
    exploration (its state-independent log std); a critic warm-up holds these still."""
    import torch

    parameters = actor_parameters(algo, policy)
    if algo == "ppo" and isinstance(getattr(policy, "log_std", None), torch.nn.Parameter):
        parameters.append(policy.log_std)
    return parameters


def actor_action(algo: str, policy: Any, observations: Any) -> Any:
    """The deterministic action (a tensor, in the policy's own units: PPO's unclipped mean in
    the action space's units, SAC's and TD3's tanh output in [-1, 1]) of ``observations``."""
    if algo == "ppo":
        features = policy.extract_features(observations, policy.pi_features_extractor)
        return policy.action_net(policy.mlp_extractor.forward_actor(features))
    if algo == "sac":
        return policy.actor(observations, deterministic=True)
    return policy.actor(observations)


def labels_in_policy_units(algo: str, policy: Any, labels: Any) -> Any:
    """Env actions (numpy) as :func:`actor_action`'s units: the squashing algorithms act in
    [-1, 1], scaled onto the action space's bounds when they act."""
    import numpy as np

    if algo == "ppo":
        return labels
    return np.clip(policy.scale_action(labels), -1.0, 1.0)


def after_cloning(algo: str, policy: Any) -> None:
    """TD3 acts and learns through a target copy of its actor: it starts as the clone."""
    if algo == "td3":
        policy.actor_target.load_state_dict(policy.actor.state_dict())
