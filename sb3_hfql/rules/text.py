"""The text form of a rule, written once: ``model.rules()`` prints it, rule specs parse it back.

A rule reads::

    [R<index>]  IF <input> is <label> [AND <input> is <label> ...] THEN <consequent> [(<notes>)]

- ``<input>`` is one word (no spaces); ``<label>`` is the rest of the clause up to the next
  ``AND`` or ``THEN`` (so a numeric label such as ``≈ -0.53`` reads too);
- ``<consequent>`` is the action: ``push -1`` or ``-1`` (a Box action; several dimensions are
  joined by ``AND``: ``speed 1 AND turn -1``), or a Discrete action's name or ``action 2``;
- the printer appends ``(q = ..., visits ...)``; the parser drops a trailing parenthesised part.

Keywords are case-insensitive. The parser splits on white space and walks the tokens once, so
its time is linear in the text, whatever the text; a rule longer than :data:`MAX_RULE_CHARS` is
refused before it is read.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

MAX_RULE_CHARS = 10_000


def format_antecedent(conditions: Iterable[tuple[str, str]]) -> str:
    """``[("position", "LOW"), ("velocity", "ZERO")]`` -> ``"position is LOW AND velocity is ZERO"``."""
    return " AND ".join(f"{name} is {label}" for name, label in conditions)


def format_rule(conditions: Iterable[tuple[str, str]], consequent: str) -> str:
    """``IF <antecedent> THEN <consequent>``: the form :func:`parse_rule` reads back."""
    return f"IF {format_antecedent(conditions)} THEN {consequent}"


def format_consequent(names: Iterable[str], values: Iterable[str]) -> str:
    """A Box consequent: one ``<name> <value>`` per action dimension, joined by ``AND``."""
    return " AND ".join(f"{name} {value}" for name, value in zip(names, values, strict=True))


@dataclass(frozen=True)
class ParsedRule:
    """A rule read from text: its conditions (input, label), the consequent text, its R-index if any."""

    conditions: tuple[tuple[str, str], ...]
    consequent: str
    index: int | None = None


def parse_rule(text: str) -> ParsedRule:
    """Read one rule in the form above.

    :raises ValueError: naming what is missing or malformed
    """
    if len(text) > MAX_RULE_CHARS:
        raise ValueError(f"a rule of {len(text):,} characters is longer than the {MAX_RULE_CHARS:,} allowed")
    tokens = text.split()
    index = None
    if tokens and len(tokens[0]) > 1 and tokens[0][0] in "Rr" and tokens[0][1:].isdigit():
        index = int(tokens[0][1:])
        tokens = tokens[1:]
    if not tokens or tokens[0].upper() != "IF":
        raise ValueError("write 'IF <input> is <set> AND ... THEN <action>'")
    upper = [token.upper() for token in tokens]
    try:
        then = upper.index("THEN", 1)
    except ValueError:
        raise ValueError("the rule has no THEN (write 'IF <input> is <set> ... THEN <action>')") from None
    consequent = tokens[then + 1 :]
    if consequent and text.rstrip().endswith(")"):
        for k, token in enumerate(consequent):
            if token.startswith("("):  # the printer's notes: (q = ..., visits ...)
                consequent = consequent[:k]
                break
    if not consequent:
        raise ValueError("the rule has nothing after THEN (write the action it takes)")
    conditions = []
    clause: list[str] = []
    for token, word in zip(tokens[1:then], upper[1:then], strict=True):
        if word == "AND":
            conditions.append(_clause(clause))
            clause = []
        else:
            clause.append(token)
    conditions.append(_clause(clause))
    return ParsedRule(tuple(conditions), " ".join(consequent), index)


def _clause(tokens: list[str]) -> tuple[str, str]:
    if len(tokens) < 3 or tokens[1].lower() != "is":
        shown = " ".join(tokens)[:60]
        raise ValueError(f"cannot read the condition {shown!r} (write '<input> is <set>')")
    return tokens[0], " ".join(tokens[2:])


__all__ = [
    "MAX_RULE_CHARS",
    "ParsedRule",
    "format_antecedent",
    "format_consequent",
    "format_rule",
    "parse_rule",
]
