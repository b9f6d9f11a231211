"""Reference policies from the thesis's classical methods, with stable-baselines3's ``predict``."""

from planners.policies import CGReconfigPolicy, FixedConfigurationPolicy
from planners.reconfig import PoseOptimizer

__all__ = ["CGReconfigPolicy", "FixedConfigurationPolicy", "PoseOptimizer"]
