"""sb3-hfql: Hierarchical Fuzzy Q-Learning for Stable-Baselines3."""

import sb3_hfql.compile_notice  # noqa: F401  (one line on stderr while numba first compiles)
import sb3_hfql.envs  # noqa: F401  (registers the sb3_hfql/ Gymnasium ids)
from sb3_hfql.hfql import HFQL, VARIANTS
from sb3_hfql.kernel_cache import drop_stale_caches
from sb3_hfql.policies import FuzzyPolicy, FuzzyQPolicy
from sb3_hfql.version import __version__

# Before any kernel is first called (importing compiles and loads none): numba's cache does not
# see edits of the functions a kernel inlines (sb3_hfql.kernel_cache).
drop_stale_caches()

__all__ = ["HFQL", "VARIANTS", "FuzzyPolicy", "FuzzyQPolicy", "__version__"]
