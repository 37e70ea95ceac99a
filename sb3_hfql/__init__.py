"""sb3-hfql: Hierarchical Fuzzy Q-Learning for Stable-Baselines3."""

import envs  # noqa: F401  (registers the sb3_hfql/ Gymnasium ids)
from sb3_hfql.hfql import HFQL, VARIANTS
from sb3_hfql.policies import FuzzyPolicy, FuzzyQPolicy

__version__ = "0.1.0"
__all__ = ["HFQL", "VARIANTS", "FuzzyPolicy", "FuzzyQPolicy", "__version__"]
