"""q_init's default past two inputs: what the env's typical reward is worth, from a short random rollout.

Over one or two continuous inputs the default ``q_init`` is an optimistic 100
(:data:`sb3_hfql.config.Q_INIT_DEFAULTS`): MountainCarContinuous-v0 needs it, since its +100 goal lies
past a hill that no random step reaches and a table starting at 0 never leaves the valley. Past two
inputs (a grown crisp table) the tasks pay rewards of either sign: CartPole-v1 pays +1 a step, and 100
is exactly what balancing forever is worth at gamma 0.99 (a table starting at 0 never learns to
balance); Acrobot-v1 and LunarLander-v3 charge a cost a step, and there 100 sits far above any return,
so the agent spends its budget lowering it. There the default is the value of the median reward of
:data:`REWARD_STEPS` random steps forever, ``median(r) / (1 - gamma)``, kept within [0, 100]: never below
what ending the episode is worth (0), never above the continuous default (100). CartPole resolves to
100 (its defaults are unchanged), Acrobot and LunarLander to 0.

The rule and its two limits are ours (the paper's q starts at 0), chosen on tuning seeds by
``benchmarks/defaults_sweep.py`` (the README's *Optimism that follows the rewards*). The rollout
steps the env as the bounds' warm-up does (a Monitor counts the steps), seeded by the model's ``seed``
so that a seeded model chooses the same value every time; pass ``q_init`` to skip it.
"""

from __future__ import annotations

import numpy as np
from stable_baselines3.common.vec_env import VecEnv

from sb3_hfql.config import Q_INIT_DEFAULTS
from sb3_hfql.spaces import random_rollout

REWARD_STEPS = 500  # env steps (summed over the VecEnv's envs) whose median reward sets q_init
Q_INIT_FLOOR = 0.0  # what ending an episode is worth: no default q_init below it
Q_INIT_CEILING = Q_INIT_DEFAULTS["continuous"]  # no default q_init above the continuous default
REWARD_NOTICE = (
    "HFQL: choosing q_init from the rewards of {steps} random steps ({done} done in {seconds} s); "
    "pass q_init=<number> to skip this rollout"
)


def reward_q_init(rewards: np.ndarray, gamma: float) -> float:
    """``median(rewards) / (1 - gamma)`` over the finite ``rewards``, kept within
    [:data:`Q_INIT_FLOOR`, :data:`Q_INIT_CEILING`] and rounded to 12 significant digits; a ValueError
    if none is finite."""
    finite = np.asarray(rewards, dtype=np.float64)
    finite = finite[np.isfinite(finite)]
    if finite.size == 0:
        raise ValueError(
            "q_init could not be chosen: every reward of the random rollout was NaN or infinite; fix "
            "the environment's reward or pass q_init=<number>"
        )
    with np.errstate(over="ignore"):
        value = float(np.median(finite)) / (1.0 - float(gamma))
    # 12 significant digits: +1 a step at gamma 0.99 is worth 100, not 99.99999999999991
    return float(f"{min(max(value, Q_INIT_FLOOR), Q_INIT_CEILING):.12g}")


def measure_q_init(env: VecEnv, gamma: float, notice_after: float | None = None) -> float:
    """:func:`reward_q_init` of the rewards of :data:`REWARD_STEPS` random steps of ``env`` (it draws
    from the env and its action space: reseed afterwards)."""
    return reward_q_init(random_rollout(env, REWARD_STEPS, notice_after, REWARD_NOTICE).rewards, gamma)


__all__ = [
    "Q_INIT_CEILING",
    "Q_INIT_FLOOR",
    "REWARD_NOTICE",
    "REWARD_STEPS",
    "measure_q_init",
    "reward_q_init",
]
