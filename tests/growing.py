"""Growing a policy's rule base by hand in property tests: split one picked alive rule."""

from __future__ import annotations

import numpy as np

from sb3_hfql.learning.expansion import make_growth, split_rule


def split_picked_rule(policy, pick: int, mode: int, max_rules: int) -> bool:
    """Split the alive rule ``pick`` (modulo their count) of ``policy``; True if it split."""
    rules = np.flatnonzero(policy.rulebase.alive == 1)
    growth = make_growth(split_mode=mode, max_rules=max_rules)
    return bool(
        split_rule(
            policy.rulebase,
            policy.learner,
            int(rules[pick % rules.shape[0]]),
            growth,
            policy.predict_workspace,
        )
    )
