"""Gymnasium environments of rough-terrain-gym; importing this package registers every id.

``gymnasium.make("rough_terrain_gym:SRRReconfig-v0")`` imports the package on demand, in any
process, so the public ids carry its name: nothing need be imported first.
"""

from gymnasium.envs.registration import register, registry

from rough_terrain_gym.envs.kernel_cache import drop_stale_kernels

# Before any kernel is loaded: a cached kernel may hold another file's old code (kernel_cache.py).
drop_stale_kernels()

PACKAGE = "rough_terrain_gym"
"""The one top-level name the project installs."""
ENV_IDS = ("SRRReconfig-v0", "HighSpeedTraverse-v0")
"""Every environment id this package registers (the registry's names, without the package)."""

SENSING_KWARGS = {"SRRReconfig-v0": (), "HighSpeedTraverse-v0": ("lookahead_m", "lookahead_spacing_m")}
"""Per id, the keyword arguments that change only what the agent observes, never the motion, the
reward or the end of an episode: a trained policy carries its own into every evaluation (a suite,
``rtg evaluate``), since its weights fit that observation and no other."""


def public_id(env_id: str) -> str:
    """``env_id`` as a user or a worker process hands it to gymnasium: ``rough_terrain_gym:SRRReconfig-v0``."""
    return f"{PACKAGE}:{registered_id(env_id)}"


def registered_id(env_id: str) -> str:
    """The registry's name of one of our ids, given with or without ``rough_terrain_gym:``;
    ValueError for anything else (no other module prefix is ever imported)."""
    name = env_id[len(PACKAGE) + 1 :] if isinstance(env_id, str) and env_id.startswith(PACKAGE + ":") else env_id
    if name not in ENV_IDS:
        raise ValueError(
            f"unknown environment id {env_id!r}; choose from {[PACKAGE + ':' + i for i in ENV_IDS]} "
            "(the package prefix may be left out)"
        )
    return name


VARIANTS = {
    "SRRReconfig-v0": (
        {"reconfigure": "both"},
        {"reconfigure": "shoulders"},
        {"reconfigure": "arm"},
        {"reconfigure": "both", "terrain": "forward_descent"},
        {"reconfigure": "both", "manipulation_force": [5.0, 0.0, -10.0], "manipulation_moment": [0.0, 1.0, 0.0]},
        # Issue 14's task where sequence matters: cross-slope reversals, joints at a quarter rate.
        {"reconfigure": "both", "terrain": "reversals", "shoulder_rate_deg_s": 1.5, "arm_rate_deg_s": 3.0},
    ),
    "HighSpeedTraverse-v0": (
        {},
        {"task": "min_velocity"},
        {"per_wheel_torque": True},
        {"vehicle_set": "mars_rover", "terrain": "rough"},
        {"terrain": "two_ramps", "vehicle": {"mu": 0.5}},
        {"terrain": "rough", "difficulty": 0.3, "start_suspension_noise": 0.05, "time_weight": 5.0},
        {"terrain": "features", "difficulty": (0.0, 0.7), "lookahead_m": 30, "lookahead_spacing_m": 0.5},
        {"terrain": "ledges", "difficulty": (0.0, 0.7)},
    ),
}
"""Keyword sets that the checkers and reliability tests run each id with."""

if "SRRReconfig-v0" not in registry:
    # 100 steps of 10 cm: the 10 m path. The env never truncates itself.
    register(
        id="SRRReconfig-v0",
        entry_point="rough_terrain_gym.envs.srr.env:SRRReconfigEnv",
        vector_entry_point="rough_terrain_gym.envs.srr.vector:SRRReconfigVectorEnv",
        max_episode_steps=100,
    )
if "HighSpeedTraverse-v0" not in registry:
    # 60 s at the default 20 Hz control rate.
    register(
        id="HighSpeedTraverse-v0",
        entry_point="rough_terrain_gym.envs.traverse.env:HighSpeedTraverseEnv",
        max_episode_steps=1200,
    )

__all__ = ["ENV_IDS", "PACKAGE", "SENSING_KWARGS", "VARIANTS", "public_id", "registered_id"]
