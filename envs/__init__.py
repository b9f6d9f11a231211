"""Gymnasium environments of rough-terrain-gym; importing this package registers every id.

``gymnasium.make("envs:SRRReconfig-v0")`` imports it on demand.
"""

from gymnasium.envs.registration import register, registry

ENV_IDS = ("SRRReconfig-v0", "HighSpeedTraverse-v0")
"""Every environment id this package registers."""

VARIANTS = {
    "SRRReconfig-v0": (
        {"reconfigure": "both"},
        {"reconfigure": "shoulders"},
        {"reconfigure": "arm"},
        {"reconfigure": "both", "terrain": "forward_descent"},
        {"reconfigure": "both", "manipulation_force": [5.0, 0.0, -10.0], "manipulation_moment": [0.0, 1.0, 0.0]},
    ),
    "HighSpeedTraverse-v0": (
        {},
        {"task": "min_velocity"},
        {"per_wheel_torque": True},
        {"vehicle_set": "mars_rover", "terrain": "rough"},
        {"terrain": "two_ramps", "vehicle": {"mu": 0.5}},
        {"terrain": "rough", "difficulty": 0.3, "start_suspension_noise": 0.05, "time_weight": 5.0},
    ),
}
"""Keyword sets that the checkers and reliability tests run each id with."""

if "SRRReconfig-v0" not in registry:
    # 100 steps of 10 cm: the 10 m path. The env never truncates itself.
    register(id="SRRReconfig-v0", entry_point="envs.srr.env:SRRReconfigEnv", max_episode_steps=100)
if "HighSpeedTraverse-v0" not in registry:
    # 60 s at the default 20 Hz control rate.
    register(id="HighSpeedTraverse-v0", entry_point="envs.traverse.env:HighSpeedTraverseEnv", max_episode_steps=1200)

__all__ = ["ENV_IDS", "VARIANTS"]
