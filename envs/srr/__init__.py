"""The SRR model: kinematics, force–angle stability, terrain and settling (no gymnasium here).

The environment class lives in :mod:`envs.srr.env`.
"""

from rough_terrain_gym.envs.srr.rover import (
    JOINT_NAMES,
    MODES,
    WHEEL_NAMES,
    RoverGeometry,
    RoverParams,
    forward_kinematics,
)
from rough_terrain_gym.envs.srr.settle import SettledPose, settle_on_terrain
from rough_terrain_gym.envs.srr.stability import force_angle_stability
from rough_terrain_gym.envs.srr.terrain import (
    SCENARIOS,
    TEST_SEEDS,
    TRAIN_SEEDS,
    Heightmap,
    make_terrain,
    rough_terrain,
    scenario,
)

__all__ = [
    "JOINT_NAMES",
    "MODES",
    "SCENARIOS",
    "TEST_SEEDS",
    "TRAIN_SEEDS",
    "WHEEL_NAMES",
    "Heightmap",
    "RoverGeometry",
    "RoverParams",
    "SettledPose",
    "force_angle_stability",
    "forward_kinematics",
    "make_terrain",
    "rough_terrain",
    "scenario",
    "settle_on_terrain",
]
