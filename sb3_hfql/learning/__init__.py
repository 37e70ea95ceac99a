"""The learning math, written once and called by ``HFQL.learn`` and the batched engine alike.

- :mod:`~sb3_hfql.learning.kernels`: match sets, action selection (eq. 3), the TD update
  (eqs. 4-6), the raw-score and convergence statistics (eqs. 7 and 9), all in numba;
- :mod:`~sb3_hfql.learning.expansion`: growth (Algorithm 2): which rule to split and how.

Builds on :mod:`sb3_hfql.rulebase`; nothing here reads or writes files.
"""
