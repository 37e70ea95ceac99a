"""Every HFQL setting, once: the choice tables, the checks of each argument, the rule base's config.

This module imports neither torch nor numba, so the command line can build its flags from it
without loading either. ``HFQL`` keeps each constructor argument as an attribute (as SB3 and
sb3-contrib do, so ``save``/``load`` and the RL Zoo see them); ``HFQL._setup_model`` turns the
rule-base ones into one frozen :class:`RuleBaseConfig`, which is all the policy is built from.
``policy_kwargs`` therefore cannot carry a rule-base setting that disagrees with the model.

Each ``check_*`` function returns the normalised value or raises a ValueError that names the
argument, the value it got and what it accepts.
"""

from __future__ import annotations

import inspect
import math
import numbers
import os
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

# -- choice tables: the one place each list of names is written ----------------------------------
# The paper's four algorithms (Table I) as settings of the HFQL class.
VARIANTS: dict[str, dict[str, Any]] = {
    "QL": {"membership": "crisp", "hierarchical": False},
    "FQL": {"membership": "triangular", "hierarchical": False},
    "HQL": {"membership": "crisp", "hierarchical": True},
    "HFQL": {"membership": "triangular", "hierarchical": True},
}
# Defaults that scale with the number of inputs d (ours; the paper has two inputs, 25 or 100 rules).
# max_rules="auto": up to two inputs a uniform grid (or, for variant HQL/HFQL, the paper's smaller
# budget of 25 rules, Table I); past two inputs a rule base grown to RULES_PER_INPUT * d rules, crisp
# unless a fuzzy membership is asked for, from 2 sets per input (1 where 2^d would take more than a
# quarter of the budget), split one input at a time. No default ever builds 7^d rules.
VARIANT_DEFAULT_MAX_RULES = 25
RULES_PER_INPUT = 500
# Sets per input of a default uniform grid, by regime (default_regime): 14 for HFQL(env)'s own grid
# over up to two inputs (with the lambda 0.95 traces below), 7 for variant QL/FQL there and past two
# inputs; fewer past UNIFORM_DEFAULT_RULES rules (at least 2). Before 0.3 every default grid was 7,
# and a model saved then stored grid=None: loading one resolves it as the "paper" regime does.
UNIFORM_DEFAULT_GRID: dict[str, int] = {"uniform": 14, "paper": 7, "wide": 7}
UNIFORM_DEFAULT_RULES = 4096
AUTO = "auto"
# Learning settings whose default (None) also follows the input count, by regime (default_regime):
# "uniform", HFQL(env)'s uniform grid over up to two continuous inputs; "paper", over up to two
# inputs a grown rule base (the paper's Table I), any rule base a variant names, or a table;
# "wide", past two inputs.
# - wide: the default rule base is a crisp table grown from a coarse grid, and a table learns faster
#   with Q(lambda)-style replacing traces and splits where the TD error is (chosen on CartPole,
#   Acrobot, Pendulum and LunarLander with seeds 0 and 1 by benchmarks/defaults_sweep.py).
# - uniform: accumulating traces with lambda 0.95 on the 14 x 14 grid (before 0.3 the paper's update
#   on a 7 x 7 grid): lambda 0.95 on 12 x 12 was chosen on the mountain cars with tuning seeds 0-4
#   (defaults_sweep_2d_grid.md; MountainCar-v0 90 % of the way to the zoo against 48 %); it reached 84 %
#   on the reporting seeds, and its neighbours on ten tuning seeds (0-4, 10-14: defaults_sweep_2d_ten.md)
#   chose 14 x 14 (93 % against 86 %, MountainCarContinuous-v0 95.0 both). The finer grid needs the
#   traces (without them 12 x 12 fails both cars); replacing traces fail on it too.
# - paper: the paper's FQL update (no traces) and variance policy, so variant="FQL" is the paper's FQL.
# The growth pacing options (split_maturity, split_margin, split_interval, ...) stay off in every
# regime: on the paper's car none moved completion beyond the trial-to-trial noise on the tuning
# seeds 1 and 2 (benchmarks/growth_tuning.py); the grid a rule base grows from did.
REGIMES = ("uniform", "paper", "wide")
SCALED_DEFAULTS: dict[str, dict[str, Any]] = {
    "expansion_policy": {"uniform": "variance", "paper": "variance", "wide": "td_error"},
    "trace_lambda": {"uniform": 0.95, "paper": 0.0, "wide": 0.9},
    "trace_kind": {"uniform": "accumulating", "paper": "accumulating", "wide": "replacing"},
}


def default_regime(n_dims: int, hierarchical: bool, tabular: bool = False, variant: str | None = None) -> str:
    """Which column of SCALED_DEFAULTS (and UNIFORM_DEFAULT_GRID) a rule base over ``n_dims`` inputs
    takes (see REGIMES)."""
    if tabular:
        return "paper"  # a table learns by one-step Q-learning whatever its number of inputs
    if n_dims > 2:
        return "wide"
    return "paper" if hierarchical or variant is not None else "uniform"


# q_init's default (None) by the observation space (ours; the paper's q starts at 0). Over continuous
# inputs an optimistic 100 (MountainCarContinuous needs it: its +100 goal lies past a hill that a
# pessimistic table never climbs). Over a tabular space 1: with gamma 0.99 a table starting at 100
# takes hundreds of sweeps to lower its optimism below what ending an episode is worth, so until
# then the greedy policy avoids the goal (Taxi-v4 -444, CliffWalking-v1 looping to its 200-step
# limit); 1 is optimistic for tasks whose rewards are at most 1 a step and deflates in a few sweeps
# (chosen on training seeds 0-4 by benchmarks/tabular_defaults.py, reported on 100-104). Past two
# continuous inputs HFQL chooses it from the env's rewards before this default applies, within
# [0, 100] (sb3_hfql.initial_values: CartPole-v1 100, Acrobot-v1 and LunarLander-v3 0).
Q_INIT_DEFAULTS: dict[str, float] = {"continuous": 100.0, "tabular": 1.0}


def default_q_init(value: Any, tabular: bool) -> Any:
    """``value``, or when it is None q_init's default for a tabular or continuous observation."""
    if value is not None:
        return value
    return Q_INIT_DEFAULTS["tabular" if tabular else "continuous"]


def scaled_default(name: str, value: Any, regime: str) -> Any:
    """``value``, or when it is None the default of ``name`` in ``regime`` (SCALED_DEFAULTS)."""
    if value is not None:
        return value
    return SCALED_DEFAULTS[name][check_choice("regime", regime, REGIMES)]


MEMBERSHIPS: dict[str, int] = {"crisp": 0, "triangular": 1}  # codes of rulebase.geometry
EXPANSION_POLICIES: dict[str, int] = {"variance": 0, "td_error": 1, "disagreement": 2}
SPLIT_MODES: dict[str, int] = {"all": 0, "widest": 1, "action": 2}  # codes of rulebase.expansion
SPLIT_DIMS = (*SPLIT_MODES, "auto")
SPLIT_GEOMETRIES: dict[str, int] = {"bspline": 0, "replace": 1}  # codes of rulebase.expansion
SPLIT_TIMINGS = ("episode", "step")
TRACE_KINDS = ("accumulating", "replacing")
# Most copies of the grid fuzzy tile coding averages (the tilings lever; rulebase.geometry).
MAX_TILINGS = 32
# Bounds of the replay lever: the buffer's transitions, and the replays per env step.
MAX_REPLAY_BUFFER = 10_000_000
MAX_REPLAY_STEPS = 64
# Longest time constant of the moving average of q (q_average_steps), in env steps.
MAX_Q_AVERAGE_STEPS = 10**9


# -- the settings table: HFQL's own arguments, their defaults and their command-line flags ----------
@dataclass(frozen=True)
class Setting:
    """One of HFQL's own constructor arguments: its default, and how ``sb3-hfql train`` takes it.

    :param name: the constructor argument (``--name-with-dashes`` on the command line)
    :param default: its default in ``HFQL.__init__`` (a test checks the signature against this table)
    :param flag: how the flag parses its text: ``"real"``, ``"whole"``, ``"counts"`` (one integer or
        a comma-separated list), ``"budget"`` (an integer, ``none`` or ``auto``), ``"yes_no"``,
        ``"window"`` (an integer or ``none``), ``"choice"``; None: no flag (``--set`` takes it)
    :param help: the flag's help text
    :param choices: the accepted names of a ``"choice"`` flag
    :param metavar: the flag's placeholder in ``--help``
    """

    name: str
    default: Any
    flag: str | None
    help: str = ""
    choices: tuple[str, ...] = ()
    metavar: str | None = None


# angle_inputs' default: the pairs "auto" finds that a short random rollout shows on the unit
# circle, where reading them as one angle loses nothing (sb3_hfql.angles.detect_pairs; ours).
DETECT_ANGLES = "detect"
ANGLE_MODES = (DETECT_ANGLES, "auto")


SETTINGS: tuple[Setting, ...] = (
    Setting("learning_rate", 0.1, "real", "alpha of eq. 6, in (0, 1]", metavar="ALPHA"),
    Setting("gamma", 0.99, "real", "discount factor"),
    Setting("membership", None, "choice", "fuzzy triangular sets or crisp cells", tuple(MEMBERSHIPS)),
    Setting(
        "grid", None, "counts", "initial sets per input: one count, or one per input", metavar="N[,N...]"
    ),
    Setting(
        "max_rules",
        AUTO,
        "budget",
        "rule budget of a growing (hierarchical) rule base; 'none' keeps the grid; 'auto' (the default) "
        "grows past two inputs",
        metavar="N",
    ),
    Setting(
        "expansion_policy", None, "choice", "which rule a growing rule base splits", tuple(EXPANSION_POLICIES)
    ),
    Setting("splits_per_episode", 1, "whole", "rules split at the start of each episode", metavar="N"),
    Setting("split_dims", "auto", "choice", "split all inputs of a rule at once, or one", SPLIT_DIMS),
    Setting("min_samples", 20, "whole", "visits a rule needs before it may split", metavar="N"),
    Setting(
        "split_maturity",
        False,
        "yes_no",
        "split a rule only once its greedy action converged (eq. 9)",
        metavar="yes|no",
    ),
    Setting(
        "split_margin", 0.0, "real", "split only when the best score is M x the median; 0: off", metavar="M"
    ),
    Setting("split_interval", 1, "whole", "split only every K-th episode", metavar="K"),
    Setting(
        "split_timing", "episode", "choice", "split before each episode, or after each update", SPLIT_TIMINGS
    ),
    Setting(
        "split_geometry", "bspline", "choice", "how triangular children are made", tuple(SPLIT_GEOMETRIES)
    ),
    Setting(
        "raw_score_window",
        None,
        "window",
        "forget raw scores over about W samples; 'none': keep all (eq. 7)",
        metavar="W",
    ),
    Setting(
        "convergence_tolerance",
        0.05,
        "real",
        "q converged once c of eq. 9 is within this share",
        metavar="EPS",
    ),
    Setting(
        "action_centres",
        None,
        "counts",
        "Box actions: candidate values per action dimension",
        metavar="N[,N...]",
    ),
    Setting("observation_bounds", None, None, "the box to partition: (low, high), 'auto' or None"),
    Setting(
        "angle_inputs",
        DETECT_ANGLES,
        None,
        "(cos, sin) input pairs each read as one angle atan2(sin, cos): 'detect' (those on the unit "
        "circle), 'auto', [[cos, sin], ...] or None",
    ),
    Setting(
        "tilings",
        1,
        "whole",
        "shifted copies of a uniform grid whose values are averaged (fuzzy tile coding); 1: one grid",
        metavar="T",
    ),
    Setting(
        "q_init",
        None,
        "real",
        "initial q of every rule (optimistic values drive exploration); default: 100 over one or two "
        "continuous inputs, 1 over a tabular observation, past two the median reward of 500 random steps "
        "/ (1 - gamma) within [0, 100]",
        metavar="Q",
    ),
    Setting(
        "trace_lambda",
        None,
        "real",
        "eligibility-trace decay of FQL(lambda); 0 is the paper's FQL",
        metavar="LAMBDA",
    ),
    Setting("trace_kind", None, "choice", "eligibility traces of FQL(lambda)", TRACE_KINDS),
    Setting(
        "exploration_fraction", 0.1, "real", "fraction of training over which epsilon falls", metavar="F"
    ),
    Setting("exploration_initial_eps", 0.1, "real", "per-rule epsilon at the start", metavar="EPS"),
    Setting("exploration_final_eps", 0.0, "real", "per-rule epsilon at the end", metavar="EPS"),
    Setting(
        "step_size_decay",
        0.0,
        "real",
        "kappa of per-rule step sizes alpha / n_i**kappa, in [0, 1]; 0 is the paper's one alpha",
        metavar="KAPPA",
    ),
    Setting(
        "exploration_visits",
        0.0,
        "real",
        "c of per-rule exploration max(epsilon, c / (c + n_i)); 0: epsilon alone (the paper)",
        metavar="C",
    ),
    Setting(
        "replay_buffer_size",
        0,
        "whole",
        "transitions kept for experience replay through the rule base; 0: no replay (the paper)",
        metavar="N",
    ),
    Setting("replay_steps", 1, "whole", "transitions replayed after each env step's update", metavar="K"),
    Setting(
        "q_average_steps",
        None,
        "window",
        "act on a moving average of q over about N env steps (Polyak); 'none': act on q itself",
        metavar="N",
    ),
    Setting(
        "variant",
        None,
        "choice",
        "one of the paper's four algorithms (sets --membership and whether rules grow)",
        tuple(VARIANTS),
    ),
)
"""HFQL's own arguments in the order of its signature: the one place their defaults are written."""

SETTING_DEFAULTS: dict[str, Any] = {setting.name: setting.default for setting in SETTINGS}

# Keys of an RL Zoo section that describe the run rather than HFQL's constructor arguments.
ZOO_RUN_KEYS = frozenset(
    {"n_timesteps", "policy", "n_envs", "normalize", "env_wrapper", "frame_stack", "callback"}
)
# What ``model.rules(sort_by=...)`` accepts (the command line's --sort-by choices too).
SORT_KEYS = ("index", "visits", "activation", "variance", "q", "td_error", "disagreement", "weight")


# Arguments of HFQL.__init__ that describe the run (where it logs, what it runs on), not the model.
RUN_ARGUMENTS = frozenset(
    {"self", "policy", "env", "tensorboard_log", "verbose", "device", "_init_setup_model"}
)
# policy_kwargs must not set these: they are HFQL's arguments (one source for each setting).
RULE_BASE_ARGUMENTS = (
    "membership",
    "grid",
    "max_rules",
    "action_centres",
    "observation_bounds",
    "angle_inputs",
    "tilings",
    "q_init",
    "q_average_steps",
)

# train/clipped_fraction: the share of observations outside the rule base's bounds, measured over
# windows of this many transitions; a window at or above the share warns (once per model).
CLIPPED_CHECK_STEPS = 2_000
CLIPPED_WARNING_SHARE = 0.05

SEED_LIMIT = 2**32  # numpy's legacy seeding (SB3's set_random_seed) takes 0 <= seed < 2**32

# The rule base refuses to allocate more than this many bytes for its arrays unless the
# environment variable SB3_HFQL_MEMORY_LIMIT (bytes, e.g. 8e9) says otherwise.
DEFAULT_MEMORY_LIMIT = 2 * 1024**3


def memory_limit() -> int:
    """The byte cap on a rule base's arrays (``SB3_HFQL_MEMORY_LIMIT`` overrides the 2 GiB default)."""
    text = os.environ.get("SB3_HFQL_MEMORY_LIMIT")
    if text is None:
        return DEFAULT_MEMORY_LIMIT
    try:
        value = float(text)
    except ValueError:
        raise ValueError(
            f"SB3_HFQL_MEMORY_LIMIT must be a number of bytes (e.g. 8e9), got {text!r}"
        ) from None
    if not math.isfinite(value) or value <= 0:
        raise ValueError(f"SB3_HFQL_MEMORY_LIMIT must be a positive number of bytes, got {text!r}")
    return int(value)


def format_bytes(n: float) -> str:
    """``1536`` -> ``'1.5 KiB'``."""
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(n) < 1024 or unit == "PiB":
            return f"{n:,.0f} {unit}" if unit == "B" else f"{n:,.1f} {unit}"
        n /= 1024
    raise AssertionError("unreachable")


# -- checks of single values ------------------------------------------------------------------------
def _shown(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def _is_real(value: Any) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _is_int(value: Any) -> bool:
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


def check_bool(name: str, value: Any) -> bool:
    """True or False (numpy's bools too); anything else names the argument."""
    if isinstance(value, bool) or type(value).__name__ == "bool_":
        return bool(value)
    raise ValueError(f"{name} must be True or False, got {_shown(value)} ({type(value).__name__})")


def check_real(
    name: str,
    value: Any,
    low: float = -math.inf,
    high: float = math.inf,
    low_open: bool = False,
    high_open: bool = False,
    hint: str = "",
) -> float:
    """A finite real number in the given interval (bounds closed unless ``*_open``); ``hint``
    (what the value means, or what turns it off) goes into the error."""
    interval = f"{'(' if low_open else '['}{low:g}, {high:g}{')' if high_open else ']'}"
    where = "" if math.isinf(low) and math.isinf(high) else f" in {interval}"
    said = f" ({hint})" if hint else ""
    if not _is_real(value):
        raise ValueError(
            f"{name} must be a number{where}{said}, got {_shown(value)} ({type(value).__name__})"
        )
    number = float(value)
    if not math.isfinite(number):
        raise ValueError(f"{name} must be a finite number{where}{said}, got {_shown(value)}")
    too_low = number <= low if low_open else number < low
    too_high = number >= high if high_open else number > high
    if too_low or too_high:
        raise ValueError(f"{name} must be in {interval}{said}, got {_shown(value)}")
    return number


def check_int(name: str, value: Any, low: int = 0, high: int | None = None, hint: str = "") -> int:
    """A whole number (an int or numpy integer, not a bool or a float) with low <= value (<= high);
    ``hint`` (what the value counts, or what turns it off) goes into the error."""
    bounds = f">= {low}" if high is None else f"in [{low}, {high}]"
    said = f" ({hint})" if hint else ""
    if not _is_int(value):
        raise ValueError(
            f"{name} must be a whole number {bounds}{said}, got {_shown(value)} ({type(value).__name__})"
        )
    number = int(value)
    if number < low or (high is not None and number > high):
        raise ValueError(f"{name} must be a whole number {bounds}{said}, got {number}")
    return number


def check_choice(name: str, value: Any, choices: Sequence[str]) -> str:
    if not isinstance(value, str) or value not in choices:
        raise ValueError(f"{name} must be one of {list(choices)}, got {_shown(value)}")
    return value


def check_seed(value: Any) -> int | None:
    if value is None:
        return None
    return check_int("seed", value, 0, SEED_LIMIT - 1)


def check_grid(value: Any, membership: str) -> int | tuple[int, ...] | None:
    """None (the default for the rule base), one count for every input, or one count per input."""
    smallest = 2 if membership == "triangular" else 1
    if value is None:
        return None
    if _is_int(value):
        return check_int("grid", value, smallest)
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
        raise ValueError(
            f"grid must be a whole number >= {smallest} (sets per input) or a list of one per input, "
            f"got {_shown(value)} ({type(value).__name__})"
        )
    if len(value) == 0:
        raise ValueError("grid must list at least one count, got an empty sequence")
    return tuple(check_int(f"grid[{k}]", count, smallest) for k, count in enumerate(value))


def check_tilings(value: Any, max_rules: Any = None) -> int:
    """``tilings`` as an int in [1, MAX_TILINGS]; above 1 only over a uniform grid (``max_rules`` None)."""
    tilings = check_int(
        "tilings", value, 1, MAX_TILINGS, hint="copies of the uniform grid; 1 is the grid alone"
    )
    if tilings > 1 and max_rules is not None:
        raise ValueError(
            f"tilings={tilings} averages shifted copies of a uniform grid, but max_rules={_shown(max_rules)} "
            f"makes the rule base grow (and variants HQL/HFQL grow); pass max_rules=None (or tilings=1 to grow)"
        )
    return tilings


def check_q_average_steps(value: Any) -> int | None:
    """``q_average_steps``: None (the greedy policy reads q itself) or the moving average's time
    constant in env steps, a whole number in [1, MAX_Q_AVERAGE_STEPS]."""
    if value is None:
        return None
    return check_int(
        "q_average_steps",
        value,
        1,
        MAX_Q_AVERAGE_STEPS,
        hint="env steps the average of q spans, e.g. a fifth of the training budget; None acts on q itself",
    )


def check_max_rules(value: Any) -> int | str | None:
    """None (a uniform grid), ``"auto"`` (by the number of inputs: :func:`resolve_rule_base`) or a
    whole number; RuleBaseLayout checks it against the initial grid."""
    if value is None or (isinstance(value, str) and value == AUTO):
        return value
    if isinstance(value, str):
        raise ValueError(f"max_rules must be a whole number, None or 'auto', got {_shown(value)}")
    return check_int("max_rules", value, 0, hint="the rule budget; None keeps a uniform grid")


def resolve_rule_base(
    n_dims: int, membership: str | None, max_rules: Any, hierarchical_variant: bool = False
) -> tuple[str, int | None]:
    """(membership, max_rules) for ``n_dims`` inputs, resolving ``membership=None`` and
    ``max_rules="auto"`` (see :data:`RULES_PER_INPUT`); values given stay as they are."""
    if isinstance(max_rules, str) and max_rules == AUTO:
        if n_dims > 2:
            max_rules = RULES_PER_INPUT * n_dims
        else:
            max_rules = VARIANT_DEFAULT_MAX_RULES if hierarchical_variant else None
    if membership is None:
        membership = "crisp" if n_dims > 2 and max_rules is not None else "triangular"
    return membership, max_rules


def resolve_tabular_rule_base(
    sizes: tuple[int, ...],
    membership: str | None,
    grid: Any,
    max_rules: Any,
    observation_bounds: Any,
    variant: str | None = None,
) -> tuple[str, tuple[int, ...], None]:
    """(membership, grid, max_rules) of the table over a tabular observation space whose inputs take
    ``sizes`` values: QL, crisp, one cell per value (``grid == sizes``), no growth.

    Settings that would make it anything else are refused, naming the setting, its value and the fix:
    triangular sets would blend the values of neighbouring states (and a state's number says
    nothing about which states are alike); another grid would merge or split single values; growth
    halves cells, and a cell that holds one value has nothing to split.
    """
    shown = sizes[0] if len(set(sizes)) == 1 else sizes
    if variant is not None and variant != "QL":
        raise ValueError(
            f"variant={variant!r} does not apply to a tabular observation space (values per input "
            f"{shown}): it learns one crisp rule per state, which is variant 'QL'; drop variant or use 'QL'"
        )
    if membership not in (None, "crisp"):
        raise ValueError(
            f"membership={membership!r} does not apply to a tabular observation space (values per input "
            f"{shown}): each state is one crisp cell, and fuzzy sets would blend unrelated states; drop "
            f"membership or use 'crisp'"
        )
    if not (max_rules is None or (isinstance(max_rules, str) and max_rules == AUTO)):
        raise ValueError(
            f"max_rules={_shown(max_rules)} does not apply to a tabular observation space (values per "
            f"input {shown}): the table already has one rule per state, and growth would split cells "
            f"that hold a single value; drop max_rules (or pass max_rules=None)"
        )
    if observation_bounds is not None and not (
        isinstance(observation_bounds, str) and observation_bounds == AUTO
    ):
        raise ValueError(
            f"observation_bounds={_shown(observation_bounds)} does not apply to a tabular observation space "
            f"(values per input {shown}): its bounds are its values; drop observation_bounds"
        )
    if grid is not None:
        given = (grid,) * len(sizes) if _is_int(grid) else tuple(grid)
        if given != tuple(sizes):
            raise ValueError(
                f"grid={_shown(grid)} does not match the tabular observation space, whose inputs take "
                f"{shown} values: the table has one cell per value; drop grid (or pass grid={shown})"
            )
    return "crisp", tuple(sizes), None


def check_action_centres(value: Any) -> int | tuple | None:
    """None (3 per dimension), a count >= 2 for every dimension, or one count/list of values per dimension."""
    if value is None:
        return None
    if _is_int(value):
        return check_int("action_centres", value, 2)
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence) or len(value) == 0:
        raise ValueError(
            f"action_centres must be a count >= 2, or one count or list of values per action dimension, "
            f"got {_shown(value)} ({type(value).__name__})"
        )
    entries: list[Any] = []
    for k, entry in enumerate(value):
        if _is_int(entry):
            entries.append(check_int(f"action_centres[{k}]", entry, 2))
        elif isinstance(entry, Sequence) and not isinstance(entry, (str, bytes)) and len(entry) > 0:
            entries.append(tuple(check_real(f"action_centres[{k}][{i}]", v) for i, v in enumerate(entry)))
        else:
            raise ValueError(
                f"action_centres[{k}] must be a count >= 2 or a non-empty list of values, got {_shown(entry)}"
            )
    return tuple(entries)


def check_observation_bounds(value: Any) -> tuple | str | None:
    """None, ``"auto"``, or a pair (low, high) of numbers or of equal-length sequences."""
    if value is None or (isinstance(value, str) and value == "auto"):
        return value
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence) or len(value) != 2:
        raise ValueError(
            f"observation_bounds must be None, 'auto', or a pair (low, high) of numbers or of one number "
            f"per input, got {_shown(value)}"
        )
    sides: list[tuple[float, ...]] = []
    for side_name, side in zip(("low", "high"), value, strict=True):
        if _is_real(side):
            sides.append((_check_bound(f"observation_bounds {side_name}", side),))
        elif isinstance(side, Sequence) and not isinstance(side, (str, bytes)) and len(side) > 0:
            sides.append(
                tuple(_check_bound(f"observation_bounds {side_name}[{k}]", v) for k, v in enumerate(side))
            )
        else:
            raise ValueError(
                f"observation_bounds {side_name} must be a number or a list of numbers, got {_shown(side)}"
            )
    low, high = sides
    if len(low) != len(high) and 1 not in (len(low), len(high)):
        raise ValueError(
            f"observation_bounds low has {len(low)} values and high {len(high)}; give one per input for both"
        )
    return (low if len(low) > 1 else low[0], high if len(high) > 1 else high[0])


def _check_bound(name: str, value: Any) -> float:
    """A number or an infinity (HFQL measures an unbounded side from its warm-up rollout; a rule base
    given one directly refuses it, naming the inputs it concerns)."""
    if not _is_real(value) or math.isnan(float(value)):
        raise ValueError(f"{name} must be a number, got {_shown(value)}")
    return float(value)


# (cos index, sin index) pairs of inputs read as one angle each (angle_inputs; sb3_hfql.angles).
AnglePairs = tuple[tuple[int, int], ...]
MAX_ANGLE_INDEX = 2**31  # an input index beyond any observation a rule base could partition


def check_pairs(value: Any, n_inputs: int | None, what: str) -> AnglePairs:
    """``value`` as distinct (cos index, sin index) pairs of inputs ``0 .. n_inputs - 1`` (None: any
    non-negative index, before the space is known); a ValueError naming ``what`` otherwise."""
    try:
        pairs = tuple((int(cos), int(sin)) for cos, sin in value)
        exact = all(_is_int(i) for pair in value for i in pair)  # not a bool, a float or a string
    except (TypeError, ValueError):
        pairs, exact = (), False
    used = [i for pair in pairs for i in pair]
    top = MAX_ANGLE_INDEX if n_inputs is None else n_inputs
    if not exact or not pairs or len(set(used)) != len(used) or not all(0 <= i < top for i in used):
        which = "inputs" if n_inputs is None else f"the inputs 0..{n_inputs - 1}"
        raise ValueError(
            f"{what} must list distinct (cos index, sin index) pairs of {which}, e.g. [(0, 1)], "
            f"got {value!r}"[:500]
        )
    return pairs


def check_angle_inputs(value: Any, what: str = "angle_inputs") -> str | AnglePairs | None:
    """None, ``"detect"``, ``"auto"``, or (cos index, sin index) pairs (checked against the space by
    :func:`resolve_pairs` once it is known); a ValueError otherwise."""
    if value is None or (isinstance(value, str) and value in ANGLE_MODES):
        return value
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
        raise ValueError(
            f"{what} must be None, 'detect', 'auto' or a list of (cos index, sin index) pairs, e.g. "
            f"[(0, 1)], got {value!r}"[:500]
        )
    return check_pairs(value, None, what)


def check_policy_kwargs(value: Any) -> dict[str, Any]:
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise ValueError(f"policy_kwargs must be a dict or None, got {_shown(value)}")
    misplaced = [key for key in value if key in RULE_BASE_ARGUMENTS]
    if misplaced:
        example = ", ".join(f"{key}={value[key]!r}" for key in misplaced)
        raise ValueError(
            f"policy_kwargs sets {misplaced}, which are HFQL's own arguments: write HFQL(..., {example}) "
            f"instead, so that the model and its policy cannot disagree"
        )
    return dict(value)


def check_learning_rate(value: Any) -> Any:
    """A number in [0, 1] (0 freezes the q table), or a schedule (a callable of the remaining
    progress) whose values are checked when used."""
    if callable(value) and not _is_real(value):
        return value
    return check_real("learning_rate", value, 0.0, 1.0)


def checked_learning_rate(value: Any) -> float:
    """A value the learning_rate schedule returned: in [0, 1] (a schedule may decay to 0)."""
    try:
        return check_real("learning_rate", value, 0.0, 1.0)
    except ValueError as error:
        raise ValueError(f"the learning_rate schedule returned an invalid value: {error}") from None


def hyperparameter_names(algorithm_class: type) -> list[str]:
    """The constructor arguments of ``algorithm_class`` that describe the model (all but RUN_ARGUMENTS)."""
    return [
        name
        for name in inspect.signature(algorithm_class).parameters  # the constructor's arguments
        if name not in RUN_ARGUMENTS
    ]


# -- the rule base's settings, as one object -----------------------------------------------------------
def default_grid(
    n_dims: int,
    max_rules: int | None,
    membership: str = "triangular",
    tilings: int = 1,
    regime: str | None = None,
) -> int:
    """Initial sets per input when ``grid`` is not given.

    Uniform: ``UNIFORM_DEFAULT_GRID[regime]`` (None: "uniform" up to two inputs, else "wide"; 14
    and 7), fewer past ``UNIFORM_DEFAULT_RULES`` rules (at least 2), counting the rules of every tiling.
    Hierarchical: 2 to grow from; crisp cells start from 1 (one cell, split one input at a time)
    where 2^d would take more than a quarter of the budget.
    """
    if max_rules is None:
        grid = UNIFORM_DEFAULT_GRID[regime or default_regime(n_dims, hierarchical=False)]
        while grid > 2 and tilings * grid**n_dims > UNIFORM_DEFAULT_RULES:
            grid -= 1
        return grid
    if membership == "crisp" and 4 * 2**n_dims > max_rules:
        return 1
    return 2


def check_hyperparameters(model: Any, n_dims: int | None, tabular: bool = False) -> None:
    """Check every setting of ``model`` (an HFQL, or anything with its attributes) and store its
    normalised form (tuples for sequences, plain numbers), resolving the defaults that follow the
    input count once ``n_dims`` is known (a ``tabular`` observation learns as one input does: one-step
    Q-learning); a ValueError names the first bad argument."""
    model.seed = check_seed(model.seed)
    model.learning_rate = check_learning_rate(model.learning_rate)
    model.policy_kwargs = check_policy_kwargs(model.policy_kwargs)
    model.gamma = check_real("gamma", model.gamma, 0.0, 1.0, high_open=True)
    if model.variant is not None:
        check_choice("variant", model.variant, list(VARIANTS))
        apply_variant(model.variant, model.membership, model.max_rules)  # consistent after a load?
    if n_dims is not None:  # else _setup_model checks them, once the space is known
        rule_base = model.rule_base_config
        model.membership, model.grid = rule_base.membership, rule_base.grid
        model.max_rules, model.action_centres = rule_base.max_rules, rule_base.action_centres
        model.q_init = rule_base.q_init
    model.observation_bounds = check_observation_bounds(model.observation_bounds)
    model.angle_inputs = check_angle_inputs(model.angle_inputs)
    budget = None if model.max_rules is None or isinstance(model.max_rules, str) else model.max_rules
    model.tilings = check_tilings(getattr(model, "tilings", 1), budget)
    if n_dims is not None:  # None (the default): by the regime (config.SCALED_DEFAULTS)
        regime = default_regime(n_dims, model.max_rules is not None, tabular, model.variant)
        for name in SCALED_DEFAULTS:
            setattr(model, name, scaled_default(name, getattr(model, name), regime))
    if model.expansion_policy is not None:
        model.expansion_policy = check_choice(
            "expansion_policy", model.expansion_policy, list(EXPANSION_POLICIES)
        )
    model.splits_per_episode = check_int("splits_per_episode", model.splits_per_episode, 0)
    model.split_dims = check_choice("split_dims", model.split_dims, SPLIT_DIMS)
    model.min_samples = check_int("min_samples", model.min_samples, 0)
    model.split_maturity = check_bool("split_maturity", model.split_maturity)
    model.split_margin = check_real(
        "split_margin",
        model.split_margin,
        0.0,
        hint="a multiple of the median score; 0 turns the margin off",
    )
    model.split_interval = check_int(
        "split_interval", model.split_interval, 1, hint="episodes between splits; 1 splits every episode"
    )
    model.split_timing = check_choice("split_timing", model.split_timing, SPLIT_TIMINGS)
    model.split_geometry = check_choice("split_geometry", model.split_geometry, list(SPLIT_GEOMETRIES))
    if model.raw_score_window is not None:
        model.raw_score_window = check_int(
            "raw_score_window",
            model.raw_score_window,
            2,
            hint="samples; None keeps every sample, as the paper",
        )
        if model.min_samples >= model.raw_score_window:
            raise ValueError(
                f"raw_score_window={model.raw_score_window} forgets samples so fast that a rule's "
                f"weighted sample count never reaches min_samples={model.min_samples}; raise "
                f"raw_score_window above min_samples or lower min_samples"
            )
    model.convergence_tolerance = check_real(
        "convergence_tolerance", model.convergence_tolerance, 0.0, 1.0, low_open=True, high_open=True
    )
    if model.trace_lambda is not None:
        model.trace_lambda = check_real("trace_lambda", model.trace_lambda, 0.0, 1.0)
    if model.trace_kind is not None:
        model.trace_kind = check_choice("trace_kind", model.trace_kind, TRACE_KINDS)
    model.exploration_fraction = check_real("exploration_fraction", model.exploration_fraction, 0.0, 1.0)
    for name in ("exploration_initial_eps", "exploration_final_eps"):
        setattr(model, name, check_real(name, getattr(model, name), 0.0, 1.0))
    model.step_size_decay = check_real(
        "step_size_decay",
        model.step_size_decay,
        0.0,
        1.0,
        hint="past 1 the steps sum to a finite total and q stops short of its values; 0 turns it off",
    )
    model.replay_buffer_size = check_int(
        "replay_buffer_size", model.replay_buffer_size, 0, hint="transitions; 0 turns replay off"
    )
    if model.replay_buffer_size > MAX_REPLAY_BUFFER:
        raise ValueError(
            f"replay_buffer_size={model.replay_buffer_size:,} is above {MAX_REPLAY_BUFFER:,} transitions; "
            f"a rule base needs far fewer (DQN's default is 1,000,000): lower it"
        )
    model.replay_steps = check_int("replay_steps", model.replay_steps, 1)
    # A model saved before q_average_steps existed acts on q itself.
    model.q_average_steps = check_q_average_steps(getattr(model, "q_average_steps", None))
    if model.replay_steps > MAX_REPLAY_STEPS:
        raise ValueError(
            f"replay_steps={model.replay_steps} replays more than {MAX_REPLAY_STEPS} transitions per env "
            f"step, each as costly as a step's update; lower it"
        )
    model.exploration_visits = check_real(
        "exploration_visits",
        model.exploration_visits,
        0.0,
        hint="visits at which a rule still explores half the time; 0 turns it off",
    )


# -- the call forms and the paper's variants ------------------------------------------------
def policy_and_env(policy: Any, env: Any, aliases: dict[str, type], base: type) -> tuple[Any, Any]:
    """SB3's (policy, env), also for the env-first call form ``HFQL(env)``."""
    if isinstance(policy, str) and policy in aliases:
        return policy, env
    if isinstance(policy, type):
        if not issubclass(policy, base):
            raise ValueError(f"policy must be {base.__name__} or a subclass of it, got {policy.__name__}")
        return policy, env
    if env is not None:
        raise ValueError(
            f"policy must be one of {sorted(aliases)} or a {base.__name__} subclass, got {policy!r}"
        )
    return "FuzzyPolicy", policy  # HFQL(env) / HFQL("MountainCarContinuous-v0")


def apply_variant(variant: Any, membership: Any, max_rules: Any) -> tuple[Any, Any]:
    """The membership and budget a variant implies, refusing arguments that contradict it."""
    if variant is None:
        return membership, max_rules
    variant = check_choice("variant", variant, list(VARIANTS))
    row = VARIANTS[variant]
    if membership is not None and membership != row["membership"]:
        raise ValueError(
            f"variant={variant!r} is {row['membership']} but membership={membership!r} was also given; "
            f"drop one of them"
        )
    if not row["hierarchical"] and max_rules == AUTO:
        max_rules = None
    if not row["hierarchical"] and max_rules is not None:
        grown = "HQL" if row["membership"] == "crisp" else "HFQL"
        raise ValueError(
            f"variant={variant!r} is a uniform grid, but max_rules={max_rules!r} would make it grow; "
            f"drop max_rules, or use variant={grown!r}"
        )
    if row["hierarchical"] and max_rules is None:
        max_rules = VARIANT_DEFAULT_MAX_RULES
    return row["membership"], max_rules


@dataclass(frozen=True)
class RuleBaseConfig:
    """What a :class:`~sb3_hfql.policies.FuzzyQPolicy` builds its arrays from.

    HFQL makes it from its own arguments (``HFQL.rule_base_config``); every field is checked here.

    :param membership: ``"triangular"`` fuzzy sets (FQL, HFQL) or ``"crisp"`` cells (QL, HQL)
    :param grid: initial sets per input: one count for all, one per input, or None (the default)
    :param max_rules: rule budget of a hierarchical rule base; None keeps the grid uniform
    :param action_centres: Box actions: candidates per dimension (a count or values); None: 3
    :param observation_bounds: ``(low, high)`` overriding the observation space's bounds
    :param q_init: initial q of every rule and candidate action (HFQL's None resolves by the
        observation space: ``Q_INIT_DEFAULTS``)
    :param angle_pairs: (cos index, sin index) pairs of observation inputs that the rule base reads as
        one angle each (:mod:`sb3_hfql.angles`); () reads every input as it is
    :param tilings: shifted copies of the uniform grid, their values averaged (fuzzy tile coding,
        ``rulebase.geometry.tiling_offsets``); 1: the grid alone. Above 1 it needs ``max_rules=None``
    :param q_average_steps: the time constant, in env steps, of the moving average of q that the
        greedy policy reads (``FuzzyQPolicy.acting_learner``); None: it reads q itself
    """

    membership: str = "triangular"
    grid: int | tuple[int, ...] | None = None
    max_rules: int | None = None
    action_centres: int | tuple | None = None
    observation_bounds: tuple | None = None
    q_init: float = Q_INIT_DEFAULTS["continuous"]
    angle_pairs: tuple[tuple[int, int], ...] = ()
    tilings: int = 1
    q_average_steps: int | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "membership", check_choice("membership", self.membership, list(MEMBERSHIPS)))
        object.__setattr__(self, "grid", check_grid(self.grid, self.membership))
        max_rules = check_max_rules(self.max_rules)
        if isinstance(max_rules, str):
            raise ValueError("RuleBaseConfig takes a resolved max_rules; resolve_rule_base resolves 'auto'")
        object.__setattr__(self, "max_rules", max_rules)
        object.__setattr__(self, "action_centres", check_action_centres(self.action_centres))
        bounds = check_observation_bounds(self.observation_bounds)
        if bounds == "auto":
            raise ValueError("RuleBaseConfig takes measured bounds; HFQL resolves observation_bounds='auto'")
        object.__setattr__(self, "observation_bounds", bounds)
        object.__setattr__(self, "q_init", check_real("q_init", self.q_init))
        pairs = check_pairs(self.angle_pairs, None, "angle_pairs") if self.angle_pairs else ()
        object.__setattr__(self, "angle_pairs", pairs)
        object.__setattr__(self, "tilings", check_tilings(self.tilings, self.max_rules))
        object.__setattr__(self, "q_average_steps", check_q_average_steps(self.q_average_steps))

    @property
    def hierarchical(self) -> bool:
        return self.max_rules is not None

    def grid_for(self, n_dims: int) -> tuple[int, ...]:
        """The initial sets per input for an observation of ``n_dims`` inputs."""
        if self.grid is None:
            grid: int | tuple[int, ...] = default_grid(n_dims, self.max_rules, self.membership, self.tilings)
        else:
            grid = self.grid
        if isinstance(grid, int):
            return (grid,) * n_dims
        if len(grid) != n_dims:
            raise ValueError(
                f"grid has {len(grid)} entries but the observation has {n_dims} inputs; give one count "
                f"for all inputs or one per input"
            )
        return tuple(grid)


def rule_base_config_of(
    model: Any,
    n_dims: int | None,
    sizes: tuple[int, ...] | None,
    angle_pairs: AnglePairs = (),
    saved_before_03: bool = False,
) -> RuleBaseConfig:
    """The :class:`RuleBaseConfig` of ``model``'s arguments (an HFQL's) over ``n_dims`` inputs, or
    over a table of ``sizes`` values per input (a tabular observation); ``angle_pairs``: the pairs
    ``angle_inputs`` resolved to (:func:`sb3_hfql.angles.resolve_pairs`). The grid is resolved
    (``default_grid``, by the regime) so the model stores it; ``saved_before_03``: a loaded model's
    ``grid=None`` is what 0.2 resolved it to (7 sets per input for a uniform grid)."""
    bounds: Any = model.observation_bounds
    if model.measured_observation_bounds is not None:  # "auto", or inputs left unbounded, measured
        bounds = model.measured_observation_bounds
    elif bounds is None or (isinstance(bounds, str) and bounds == "auto"):
        bounds = None  # the observation space's own bounds
    if n_dims is None:
        raise ValueError("HFQL's rule base needs an observation space: give the model an env")
    tilings = check_tilings(getattr(model, "tilings", 1))  # a model saved before tilings existed: 1
    if sizes is not None:  # one crisp rule per state: QL over a table (spaces.tabular_values)
        if tilings > 1:
            raise ValueError(
                f"tilings={tilings} shifts copies of a grid over a continuous input, but this observation "
                f"space is tabular (one cell per value, nothing between values to share); drop tilings"
            )
        membership, grid, _ = resolve_tabular_rule_base(
            sizes, model.membership, model.grid, model.max_rules, model.observation_bounds, model.variant
        )
        return RuleBaseConfig(
            membership=membership,
            grid=grid,
            max_rules=None,
            action_centres=model.action_centres,
            observation_bounds=None,
            q_init=default_q_init(model.q_init, tabular=True),
            q_average_steps=getattr(model, "q_average_steps", None),  # a model saved before it existed: None
        )
    max_rules = check_max_rules(model.max_rules)
    grows = model.variant is not None and VARIANTS[model.variant]["hierarchical"]
    if tilings > 1 and isinstance(max_rules, str) and not grows:
        max_rules = None  # "auto" with tilings: the tiled uniform grid (tilings do not grow)
    membership, max_rules = resolve_rule_base(n_dims, model.membership, max_rules, hierarchical_variant=grows)
    sets: int | tuple[int, ...] | None = model.grid
    if sets is None:
        hierarchical = max_rules is not None
        regime = "paper" if saved_before_03 else default_regime(n_dims, hierarchical, variant=model.variant)
        sets = default_grid(n_dims, max_rules, membership, tilings, regime)
    return RuleBaseConfig(
        membership=membership,
        grid=sets,
        max_rules=max_rules,
        action_centres=model.action_centres,
        observation_bounds=bounds,
        q_init=default_q_init(model.q_init, tabular=False),
        angle_pairs=angle_pairs,
        tilings=tilings,
        q_average_steps=getattr(model, "q_average_steps", None),  # a model saved before it existed: None
    )


__all__ = [
    "MAX_ANGLE_INDEX",
    "MAX_TILINGS",
    "Q_INIT_DEFAULTS",
    "AnglePairs",
    "DEFAULT_MEMORY_LIMIT",
    "EXPANSION_POLICIES",
    "MEMBERSHIPS",
    "RULE_BASE_ARGUMENTS",
    "RUN_ARGUMENTS",
    "AUTO",
    "RULES_PER_INPUT",
    "RuleBaseConfig",
    "REGIMES",
    "SCALED_DEFAULTS",
    "SEED_LIMIT",
    "SETTINGS",
    "SETTING_DEFAULTS",
    "SORT_KEYS",
    "Setting",
    "ZOO_RUN_KEYS",
    "SPLIT_DIMS",
    "SPLIT_GEOMETRIES",
    "SPLIT_MODES",
    "SPLIT_TIMINGS",
    "TRACE_KINDS",
    "VARIANTS",
    "apply_variant",
    "check_action_centres",
    "check_bool",
    "check_choice",
    "check_q_average_steps",
    "check_grid",
    "check_hyperparameters",
    "check_int",
    "check_learning_rate",
    "check_max_rules",
    "check_tilings",
    "check_observation_bounds",
    "check_policy_kwargs",
    "check_real",
    "check_seed",
    "checked_learning_rate",
    "default_grid",
    "default_q_init",
    "default_regime",
    "resolve_rule_base",
    "ANGLE_MODES",
    "DETECT_ANGLES",
    "check_angle_inputs",
    "check_pairs",
    "rule_base_config_of",
    "resolve_tabular_rule_base",
    "scaled_default",
    "format_bytes",
    "hyperparameter_names",
    "memory_limit",
    "policy_and_env",
]
