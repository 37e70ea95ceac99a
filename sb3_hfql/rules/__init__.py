"""The rule language: learned rules as readable data, their text, and hand-written rule bases.

- :mod:`~sb3_hfql.rules.extract`: ``model.rules()``: each alive rule as a :class:`Rule` with its
  fuzzy sets, q row, greedy action and statistics; a :class:`RuleList` prints as text or Markdown;
- :mod:`~sb3_hfql.rules.text`: one rule as a line of text, and back;
- :mod:`~sb3_hfql.rules.spec`: the rule-spec language of ``HFQL.from_rules`` (an expert's rules
  as the starting rule base).
"""

from sb3_hfql.rules import extract
from sb3_hfql.rules.extract import *  # noqa: F403  (the names extract.__all__ lists)

__all__ = list(extract.__all__)
