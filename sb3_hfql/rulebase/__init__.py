"""The rule base as data: what rules exist, where they are active, and whether a file's are sound.

- :mod:`~sb3_hfql.rulebase.geometry`: the arrays of a (possibly hierarchical) rule base, their
  layout and memory cap;
- :mod:`~sb3_hfql.rulebase.index`: the cell-to-candidates index and ``make_rulebase``, which
  bundles the arrays for the kernels;
- :mod:`~sb3_hfql.rulebase.match`: memberships and match sets (numba);
- :mod:`~sb3_hfql.rulebase.validate`: the checks every rule base that enters from a file passes.

Nothing here learns: the update math is in :mod:`sb3_hfql.learning`, which builds on this package.
"""
