"""The rule base as readable data: ``model.rules()`` and its text and Markdown renderings.

Each alive rule becomes a :class:`Rule`: one :class:`FuzzySet` per input (its centre and
support in observation units, and a linguistic label), its weight, its q row, its greedy
action and the statistics the expansion policies use.

How labels are made
-------------------
Labels come from the initial (root) partition of each input. A dimension partitioned into
``K`` sets gets ``K`` words:

=====  =========================================  ==============================================
``K``  range not centred on 0                     range symmetric about 0 (``low == -high``)
=====  =========================================  ==============================================
1      ANY                                        ANY
2      LOW, HIGH                                  NEGATIVE, POSITIVE
3      LOW, MEDIUM, HIGH                          NEGATIVE, ZERO, POSITIVE
4      VERY-LOW, LOW, HIGH, VERY-HIGH             NEGATIVE-LARGE, NEGATIVE-SMALL, POSITIVE-SMALL,
                                                  POSITIVE-LARGE
5      VERY-LOW, LOW, MEDIUM, HIGH, VERY-HIGH     NEGATIVE-LARGE, NEGATIVE-SMALL, ZERO,
                                                  POSITIVE-SMALL, POSITIVE-LARGE
6, 7   adds EXTREMELY-LOW / EXTREMELY-HIGH        adds NEGATIVE-MEDIUM / POSITIVE-MEDIUM
> 7    numeric labels (below)                     numeric labels
=====  =========================================  ==============================================

A set of a grown (hierarchical) rule base is placed on the root grid by its centre, counted
in root sets: on a root centre it takes that word (``LOW``; its ``depth`` and support say it
is narrower); half-way between two root centres it is ``LOW/MEDIUM``; a quarter of the way
from a root centre it is ``LOW+`` (above LOW) or ``MEDIUM-`` (below MEDIUM). Anything finer,
or any dimension without words, gets the numeric label ``≈ -0.53`` (its centre in observation
units). ``label_style="numeric"`` uses numeric labels everywhere.

Overrides: ``input_names=["position", "velocity"]``; ``labels={"velocity": ["LEFT", "STILL",
"RIGHT"]}`` (one word per root set, keyed by input name or index); ``action_names=["push"]``
(Box: one name per action dimension, read "THEN push -1") or ``action_names=["left", "none",
"right"]`` (Discrete: one name per action, read "THEN left").

Tabular observations (Discrete, MultiDiscrete, MultiBinary, a Tuple of them) have one crisp
rule per state, and each set's label is the value it holds: a Discrete observation's input
is called ``state`` (``R14: IF state is 14 THEN action 2``), the others' ``x0, x1, ...``
(``IF x0 is 14 AND x1 is 10 AND x2 is 0 THEN action 1``; name them with ``input_names``), and
:attr:`Rule.state` holds the state's values.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from gymnasium import spaces

from sb3_hfql.angles import Pairs
from sb3_hfql.angles import input_names as angle_input_names
from sb3_hfql.config import SORT_KEYS
from sb3_hfql.learning.kernels import ACTIVATION, DISAGREEMENT, RAW_N, RAW_SUM, RAW_SUM_SQ, TD_ERROR, VISITS
from sb3_hfql.rulebase.geometry import CRISP, N_NODES, N_RULES, UNIT
from sb3_hfql.rules.text import format_consequent, format_rule
from sb3_hfql.spaces import tabular_values

_WORDS: dict[int, tuple[str, ...]] = {
    1: ("ANY",),
    2: ("LOW", "HIGH"),
    3: ("LOW", "MEDIUM", "HIGH"),
    4: ("VERY-LOW", "LOW", "HIGH", "VERY-HIGH"),
    5: ("VERY-LOW", "LOW", "MEDIUM", "HIGH", "VERY-HIGH"),
    6: ("EXTREMELY-LOW", "VERY-LOW", "LOW", "HIGH", "VERY-HIGH", "EXTREMELY-HIGH"),
    7: ("EXTREMELY-LOW", "VERY-LOW", "LOW", "MEDIUM", "HIGH", "VERY-HIGH", "EXTREMELY-HIGH"),
}
_SIGNED_WORDS: dict[int, tuple[str, ...]] = {
    1: ("ANY",),
    2: ("NEGATIVE", "POSITIVE"),
    3: ("NEGATIVE", "ZERO", "POSITIVE"),
    4: ("NEGATIVE-LARGE", "NEGATIVE-SMALL", "POSITIVE-SMALL", "POSITIVE-LARGE"),
    5: ("NEGATIVE-LARGE", "NEGATIVE-SMALL", "ZERO", "POSITIVE-SMALL", "POSITIVE-LARGE"),
    6: (
        "NEGATIVE-LARGE",
        "NEGATIVE-MEDIUM",
        "NEGATIVE-SMALL",
        "POSITIVE-SMALL",
        "POSITIVE-MEDIUM",
        "POSITIVE-LARGE",
    ),
    7: (
        "NEGATIVE-LARGE",
        "NEGATIVE-MEDIUM",
        "NEGATIVE-SMALL",
        "ZERO",
        "POSITIVE-SMALL",
        "POSITIVE-MEDIUM",
        "POSITIVE-LARGE",
    ),
}


def default_words(n_sets: int, low: float, high: float) -> tuple[str, ...] | None:
    """The words of a dimension with ``n_sets`` root sets over [low, high] (None: numeric labels)."""
    symmetric = abs(low + high) <= 1e-9 * max(abs(high - low), 1e-300)
    table = _SIGNED_WORDS if symmetric else _WORDS
    return table.get(int(n_sets))


def _fmt(value: float, digits: int = 3) -> str:
    """A compact number: 3 significant digits, no trailing zeros, -0 shown as 0."""
    text = f"{value:.{digits}g}"
    return "0" if text in ("-0", "-0.0") else text


def _fmt_amount(value: float) -> str:
    """A non-negative amount: thousands separators from 100 on, else 3 significant digits."""
    return f"{value:,.0f}" if abs(value) >= 100 else _fmt(value)


@dataclass(frozen=True)
class FuzzySet:
    """One input's fuzzy set (or crisp interval) in a rule.

    :param input: the input's name
    :param label: linguistic label (see the module docstring)
    :param centre: centre (peak) in observation units
    :param low: lower end of the support in observation units, clipped to the bounds
    :param high: upper end of the support, clipped to the bounds (crisp cells exclude it)
    :param depth: halvings below the root width (0 for a set of the initial grid)
    """

    input: str
    label: str
    centre: float
    low: float
    high: float
    depth: int


@dataclass(frozen=True)
class Rule:
    """One alive rule: IF input_1 is S_1 AND ... THEN the greedy candidate action.

    :param index: node index in the policy's arrays (stable while the rule lives)
    :param sets: one :class:`FuzzySet` per input
    :param weight: height of the membership function (grown side children have 0.5, 0.25, ...)
    :param q: q[i, j] for every candidate action j
    :param greedy: index j of the greedy candidate
    :param action: the greedy candidate's values (Box) or the action (Discrete), as a tuple
    :param action_label: the consequent as text, e.g. ``"push -1"``
    :param visits: steps in which the rule was active
    :param activation: total normalised activation the rule received
    :param variance: raw-score standard deviation of the greedy action's q (eq. 7, the paper's
        "variance"); None until statistics are gathered (the rule must converge first)
    :param samples: raw-score samples behind ``variance``
    :param td_error: exponential average of ``|TD error|`` while active
    :param disagreement: exponential average of how far the greedy action is from the neighbours'
    :param tied: other candidates whose q equals the greedy one's (the first is taken)
    :param state: a tabular observation's values that the rule holds (one per input); None for a Box
    """

    index: int
    sets: tuple[FuzzySet, ...]
    weight: float
    q: tuple[float, ...]
    greedy: int
    action: tuple[float, ...]
    action_label: str
    visits: int
    activation: float
    variance: float | None
    samples: int
    td_error: float
    disagreement: float
    tied: tuple[int, ...] = ()
    state: tuple[int, ...] | None = None

    @property
    def value(self) -> float:
        """max_j q[i, j]: the q of the greedy action."""
        return self.q[self.greedy]

    def text(self) -> str:
        """``IF ... THEN ... (q = ..., visits ...)``: :mod:`sb3_hfql.rules.text`'s form."""
        extras = [f"q = {self.value:.2f}", f"visits {self.visits:,}"]
        if self.tied:
            extras.append(f"tied with {len(self.tied)} other action{'s' if len(self.tied) > 1 else ''}")
        if abs(self.weight - 1.0) > 1e-12:
            extras.append(f"weight {_fmt(self.weight)}")
        if self.variance is not None:
            extras.append(f"SD {_fmt(self.variance)}")
        rule = format_rule(((s.input, s.label) for s in self.sets), self.action_label)
        return f"{rule} ({', '.join(extras)})"

    def __str__(self) -> str:
        return self.text()


class RuleList(list):
    """A list of :class:`Rule` that prints itself; ``to_text()`` and ``to_markdown()`` render it.

    Besides the rules it keeps what the renderings need: the input names and bounds, the
    membership, the total number of rules and the budget, and the candidate actions as text.
    """

    def __init__(
        self,
        rules=(),
        *,
        input_names: Sequence[str] = (),
        bounds: Sequence[tuple[float, float]] = (),
        membership: str = "triangular",
        n_rules: int | None = None,
        max_rules: int | None = None,
        candidates: Sequence[str] = (),
        sort_by: str = "index",
        tabular: bool = False,
        tilings: int = 1,
    ):
        super().__init__(rules)
        self.tilings = int(tilings)
        self.input_names = tuple(input_names)
        self.bounds = tuple(bounds)
        self.membership = membership
        self.n_rules = len(self) if n_rules is None else int(n_rules)
        self.max_rules = max_rules
        self.candidates = tuple(candidates)
        self.sort_by = sort_by
        self.tabular = tabular

    def _summary(self) -> list[str]:
        budget = f" (budget {self.max_rules})" if self.max_rules is not None else " (uniform grid)"
        if self.tilings > 1:
            budget = f" ({self.tilings} shifted copies of a uniform grid, values averaged)"
        if self.tabular:  # bounds [start - 0.5, start + n - 0.5]: the values start ... start + n - 1
            budget = " (a table: one rule per state)"
            inputs = ", ".join(
                f"{name} in {round(lo + 0.5)}..{round(hi - 0.5)}"
                for name, (lo, hi) in zip(self.input_names, self.bounds, strict=True)
            )
        else:
            inputs = ", ".join(
                f"{name} in [{_fmt(lo)}, {_fmt(hi)}]"
                for name, (lo, hi) in zip(self.input_names, self.bounds, strict=True)
            )
        lines = [
            f"{self.n_rules} {self.membership} rules{budget}; inputs: {inputs}",
            f"candidate actions: {', '.join(self.candidates)}",
        ]
        if len(self) != self.n_rules:
            lines.append(f"showing {len(self)} of {self.n_rules} rules, sorted by {self.sort_by}")
        return lines

    def to_text(self) -> str:
        """One line per rule, e.g. ``R12: IF position is LOW AND ... THEN push -1 (q = 0.42, ...)``."""
        width = len(str(max((r.index for r in self), default=0)))
        body = [f"R{r.index:<{width}}  {r.text()}" for r in self]
        return "\n".join([*self._summary(), "", *body])

    def to_markdown(self) -> str:
        """A Markdown table: one row per rule, one column per input (label and support)."""
        consequent = "THEN"
        header = ["rule", *[f"IF {self.input_names[0]}"], *self.input_names[1:], consequent]
        header += ["q", "visits", "activation", "SD", "weight"]
        lines = [*(f"_{line}_  " for line in self._summary()), ""]
        lines.append("| " + " | ".join(header) + " |")
        lines.append("|" + "|".join(["---:", *[":---"] * (len(self.input_names) + 1), *["---:"] * 5]) + "|")
        for r in self:
            cells = [f"R{r.index}"]
            cells += [f"{s.label} ({_fmt(s.low)} … {_fmt(s.high)})" for s in r.sets]
            cells += [
                r.action_label,
                f"{r.value:.2f}",
                f"{r.visits:,}",
                _fmt_amount(r.activation),
                "" if r.variance is None else _fmt(r.variance),
                _fmt(r.weight),
            ]
            lines.append("| " + " | ".join(cell.replace("|", "\\|") for cell in cells) + " |")
        return "\n".join(lines)

    def __str__(self) -> str:
        return self.to_text()

    def __repr__(self) -> str:
        return f"RuleList({len(self)} of {self.n_rules} rules)"


def policy_of(model: Any):
    policy = getattr(model, "policy", model)
    if not hasattr(policy, "rulebase") or not hasattr(policy, "learner"):
        raise TypeError(f"expected an HFQL model or a FuzzyQPolicy, got {type(model).__name__}")
    return policy


def resolve_input_names(
    n_dims: int, input_names: Sequence[str] | None, single: str | None = None, pairs: Pairs = ()
) -> tuple[str, ...]:
    """``input_names`` checked, or the defaults ``x0, x1, ...`` (``single`` for a lone input; with
    angle ``pairs``, :func:`sb3_hfql.angles.input_names`)."""
    if input_names is None:
        if single is not None and n_dims == 1:
            return (single,)
        if pairs:
            return angle_input_names(n_dims + len(pairs), pairs)
        return tuple(f"x{k}" for k in range(n_dims))
    names = tuple(str(name) for name in input_names)
    if len(names) != n_dims:
        raise ValueError(f"input_names has {len(names)} names but the observation has {n_dims} inputs")
    if len(set(names)) != len(names):
        raise ValueError(f"input_names must be distinct, got {list(names)}")
    return names


def resolve_words(
    policy, names: tuple[str, ...], labels: Mapping | None = None
) -> list[tuple[str, ...] | None]:
    """Per input, the words of its root sets (defaults, overridden by ``labels``)."""
    shape = [int(k) for k in np.asarray(policy.rulebase.root_shape)]
    low, high = np.asarray(policy.rulebase.obs_low), np.asarray(policy.rulebase.obs_high)
    words: list[tuple[str, ...] | None] = [
        default_words(shape[k], low[k], high[k]) for k in range(len(names))
    ]
    values = tabular_values(policy.observation_space)
    if values is not None:  # one cell per value: the value is the label
        words = [tuple(str(start + i) for i in range(n)) for start, n in values]
    for key, value in (labels or {}).items():
        if isinstance(key, (int, np.integer)) and 0 <= int(key) < len(names):
            k = int(key)
        elif key in names:
            k = names.index(key)
        else:
            raise ValueError(
                f"labels has an entry for {key!r}, which is not an input; inputs are {list(names)}"
            )
        if isinstance(value, str) or len(value) != shape[k]:
            raise ValueError(
                f"labels[{key!r}] must be a list of {shape[k]} words, one per initial set of {names[k]!r}, "
                f"got {value!r}"
            )
        words[k] = tuple(str(w) for w in value)
    return words


def root_labels(policy, style: str = "words") -> list[tuple[str, ...]]:
    """Per input, the labels :func:`extract_rules` prints for its initial (root) sets."""
    rb = policy.rulebase
    n_dims = int(rb.centre.shape[1])
    words = resolve_words(
        policy, resolve_input_names(n_dims, None, _single_name(policy), getattr(policy, "angle_pairs", ()))
    )
    shape = [int(k) for k in np.asarray(rb.root_shape)]
    low, high = np.asarray(rb.obs_low), np.asarray(rb.obs_high)
    crisp = int(rb.kind) == CRISP
    out = []
    for k in range(n_dims):
        step = (high[k] - low[k]) / (shape[k] if crisp else shape[k] - 1)
        centres = [low[k] + (i + (0.5 if crisp else 0.0)) * step for i in range(shape[k])]
        out.append(tuple(set_label(i, 0, words[k], float(c), style) for i, c in enumerate(centres)))
    return out


def set_label(
    position: float, depth: int, words: Sequence[str] | None, centre: float, style: str = "words"
) -> str:
    """Label of a set whose centre lies at ``position`` root sets from the first (see module doc)."""
    numeric = f"≈ {_fmt(centre)}"
    if style == "numeric" or words is None:
        return numeric
    n = len(words)
    nearest = int(round(position))
    offset = position - nearest
    if abs(offset) < 1e-9 and 0 <= nearest < n:
        return words[nearest]
    below = math.floor(position + 1e-9)
    frac = position - below
    if abs(frac - 0.5) < 1e-9 and 0 <= below < n - 1:
        return f"{words[below]}/{words[below + 1]}"
    if abs(frac - 0.25) < 1e-9 and 0 <= below < n:
        return f"{words[below]}+"
    if abs(frac - 0.75) < 1e-9 and 0 <= below + 1 < n:
        return f"{words[below + 1]}-"
    return numeric


def candidate_labels(policy, action_names: Sequence[str] | None = None) -> list[str]:
    """Each candidate action as text: ``"push -1"`` (Box) or ``"left"`` (Discrete)."""
    centres = np.asarray(policy.centres_np)
    if policy.discrete:
        n = centres.shape[0]
        if action_names is None:
            return [f"action {int(v)}" for v in centres[:, 0]]
        if isinstance(action_names, str) or len(action_names) != n:
            raise ValueError(f"action_names must name each of the {n} discrete actions, got {action_names!r}")
        return [str(name) for name in action_names]
    dim = centres.shape[1]
    if action_names is None:
        names = ["action"] if dim == 1 else [f"action[{k}]" for k in range(dim)]
    elif isinstance(action_names, str) or len(action_names) != dim:
        raise ValueError(
            f"action_names must name each of the {dim} action dimensions of the Box action space, "
            f"got {action_names!r}"
        )
    else:
        names = [str(name) for name in action_names]
    return [format_consequent(names, (_fmt(v) for v in row)) for row in centres]


def extract_rules(
    model: Any,
    input_names: Sequence[str] | None = None,
    action_names: Sequence[str] | None = None,
    labels: Mapping | None = None,
    sort_by: str = "index",
    min_visits: int = 0,
    top: int | None = None,
    label_style: str = "words",
) -> RuleList:
    """The alive rules of an HFQL model (or FuzzyQPolicy) as a :class:`RuleList`.

    :param input_names: one name per observation input (default ``x0, x1, ...``)
    :param action_names: Box: one name per action dimension; Discrete: one name per action
    :param labels: per input (name or index), the words of its initial sets
    :param sort_by: ``"index"`` (ascending) or, descending, ``"visits"``, ``"activation"``,
        ``"variance"``, ``"q"`` (greedy q), ``"td_error"``, ``"disagreement"``, ``"weight"``
    :param min_visits: keep rules active in at least this many steps
    :param top: keep the first ``top`` rules after sorting
    :param label_style: ``"words"`` (see the module docstring) or ``"numeric"``
    """
    if sort_by not in SORT_KEYS:
        raise ValueError(f"sort_by must be one of {list(SORT_KEYS)}, got {sort_by!r}")
    if label_style not in ("words", "numeric"):
        raise ValueError(f"label_style must be 'words' or 'numeric', got {label_style!r}")
    if top is not None and top < 0:
        raise ValueError(f"top must be >= 0, got {top}")
    policy = policy_of(model)
    rb, learner = policy.rulebase, policy.learner
    n_dims = int(rb.centre.shape[1])
    names = resolve_input_names(n_dims, input_names, _single_name(policy), getattr(policy, "angle_pairs", ()))
    words = resolve_words(policy, names, labels)
    values = tabular_values(policy.observation_space)
    actions = candidate_labels(policy, action_names)
    crisp = int(rb.kind) == CRISP
    low, high = np.asarray(rb.obs_low), np.asarray(rb.obs_high)
    scale = (high - low) / np.asarray(rb.lattice_high)
    root_width = UNIT / 2 if crisp else UNIT
    centres = np.asarray(policy.centres_np)
    q_all, raw, stats = policy.acting_learner().q, learner.raw_scores, learner.rule_stats

    rules = []
    for i in range(int(rb.counts[N_NODES])):
        if rb.alive[i] != 1:
            continue
        sets = []
        for k in range(n_dims):
            c, w = float(rb.centre[i, k]), float(rb.width[i, k])
            position = c / UNIT - (0.5 if crisp else 0.0)
            depth = max(int(round(math.log2(root_width / w))), 0) if w > 0 else 0
            obs_c = float(low[k] + c * scale[k])
            sets.append(
                FuzzySet(
                    input=names[k],
                    label=set_label(position, depth, words[k], obs_c, label_style),
                    centre=obs_c,
                    low=float(max(low[k] + (c - w) * scale[k], low[k])),
                    high=float(min(low[k] + (c + w) * scale[k], high[k])),
                    depth=depth,
                )
            )
        q_row = np.asarray(q_all[i], dtype=np.float64)
        j = int(np.argmax(q_row))  # first maximum, as the kernels' greedy_index
        n = float(raw[i, j, RAW_N])
        variance = None
        if n >= 1.0:
            variance = math.sqrt(max((raw[i, j, RAW_SUM_SQ] - raw[i, j, RAW_SUM] ** 2 / n) / n, 0.0))
        rules.append(
            Rule(
                index=i,
                sets=tuple(sets),
                weight=float(rb.weight[i]),
                q=tuple(float(v) for v in q_row),
                greedy=j,
                action=tuple(float(v) for v in centres[j]),
                action_label=actions[j],
                visits=int(stats[i, VISITS]),
                activation=float(stats[i, ACTIVATION]),
                variance=variance,
                samples=int(n),
                td_error=float(stats[i, TD_ERROR]),
                disagreement=float(stats[i, DISAGREEMENT]),
                tied=tuple(int(t) for t in np.flatnonzero(q_row == q_row[j]) if t != j),
                state=(
                    None
                    if values is None
                    else tuple(round(s.centre) for s in sets)  # cells are centred on the values
                ),
            )
        )
    if min_visits:
        rules = [r for r in rules if r.visits >= min_visits]
    if sort_by != "index":
        key = {
            "visits": lambda r: r.visits,
            "activation": lambda r: r.activation,
            "variance": lambda r: -1.0 if r.variance is None else r.variance,
            "q": lambda r: r.value,
            "td_error": lambda r: r.td_error,
            "disagreement": lambda r: r.disagreement,
            "weight": lambda r: r.weight,
        }[sort_by]
        rules.sort(key=key, reverse=True)
    if top is not None:
        rules = rules[:top]
    return RuleList(
        rules,
        input_names=names,
        bounds=tuple((float(a), float(b)) for a, b in zip(low, high, strict=True)),
        membership="crisp" if crisp else "triangular",
        n_rules=int(rb.counts[N_RULES]),
        max_rules=policy.max_rules,
        candidates=tuple(actions),
        sort_by=sort_by,
        tabular=values is not None,
        tilings=policy.layout.tilings,
    )


def _single_name(policy) -> str | None:
    """The default name of a Discrete observation's one input: ``state``."""
    return "state" if isinstance(policy.observation_space, spaces.Discrete) else None


def default_input_names(policy, n_dims: int) -> tuple[str, ...]:
    """The names :func:`extract_rules` gives the inputs by default: ``x0, x1, ...``, ``state`` for a
    Discrete observation, ``atan2_x1_x0`` for an angle of ``angle_inputs``."""
    return resolve_input_names(n_dims, None, _single_name(policy), getattr(policy, "angle_pairs", ()))


def format_rules(rules: RuleList, markdown: bool = False) -> str:
    """Text (one IF ... THEN ... line per rule) or a Markdown table."""
    return rules.to_markdown() if markdown else rules.to_text()


__all__ = [
    "SORT_KEYS",
    "FuzzySet",
    "Rule",
    "RuleList",
    "candidate_labels",
    "default_input_names",
    "default_words",
    "extract_rules",
    "format_rules",
    "policy_of",
    "resolve_input_names",
    "resolve_words",
    "root_labels",
    "set_label",
]
