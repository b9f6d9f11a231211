"""Reference policies from the thesis's classical methods, with stable-baselines3's ``predict``."""

from rough_terrain_gym.planners.policies import CGReconfigPolicy, FixedConfigurationPolicy
from rough_terrain_gym.planners.reconfig import PoseOptimizer

__all__ = ["CGReconfigPolicy", "FixedConfigurationPolicy", "PoseOptimizer"]
