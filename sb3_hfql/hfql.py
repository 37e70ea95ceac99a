"""HFQL: (Hierarchical) Fuzzy Q-Learning as a Stable-Baselines3 algorithm."""

from __future__ import annotations

from typing import Any, ClassVar, TypeVar

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, Schedule
from stable_baselines3.common.utils import ConstantSchedule, LinearSchedule

from sb3_hfql.angles import as_list, detect_pairs, resolve_pairs
from sb3_hfql.base import RuleBaseAlgorithm
from sb3_hfql.config import (
    DETECT_ANGLES,
    SPLIT_MODES,
    VARIANTS,
    RuleBaseConfig,
    apply_variant,
    check_hyperparameters,
    check_int,
    check_learning_rate,
    check_policy_kwargs,
    check_seed,
    checked_learning_rate,
    default_regime,
    format_bytes,
    memory_limit,
    policy_and_env,
    rule_base_config_of,
)
from sb3_hfql.files.sb3_zip import LOADING
from sb3_hfql.initial_values import measure_q_init
from sb3_hfql.learning.expansion import Growth, growth_due, make_growth, specialise
from sb3_hfql.learning.kernels import Settings, clear_traces, make_replay, make_workspace, replay_bytes
from sb3_hfql.learning.locking import rule_base_lock
from sb3_hfql.policies import FuzzyQPolicy, checked_layout, kernel_device
from sb3_hfql.rollout import Rollout, RolloutSteps
from sb3_hfql.rulebase.geometry import check_memory
from sb3_hfql.spaces import (
    bounds_to_partition,
    observation_inputs,
    tabular_sizes,
)

SelfHFQL = TypeVar("SelfHFQL", bound="HFQL")
NOTICE_AFTER_SECONDS = 2.0  # a bounds warm-up still running after this long says so on stderr


class HFQL(RolloutSteps, RuleBaseAlgorithm):
    """
    Hierarchical Fuzzy Q-Learning: Waldock, Carse & Melhuish, "Learning Hierarchical Fuzzy
    Rule-based Systems for a Mobile Robot Controller", ICMI 2005. The paper's QL, FQL, HQL and
    HFQL are settings of this class (``variant``); the user guide's "The four variants" page
    describes the algorithm, which choices are the paper's and which are ours, and the defaults
    that scale with the number of inputs. Call forms: ``HFQL("MountainCarContinuous-v0")`` and
    SB3's ``HFQL("FuzzyPolicy", env)``. A tabular observation (Discrete, MultiDiscrete,
    MultiBinary, or a Tuple of them) is a QL table, one crisp rule per state. Every argument is
    checked when the model is built and again when it is loaded: a bad value raises a ValueError
    that names the argument. ``save``/``load``, the logs and the rule base in and out come from
    :class:`~sb3_hfql.base.RuleBaseAlgorithm`; the steps of ``learn`` from
    :class:`~sb3_hfql.rollout.RolloutSteps`.

    :param policy: ``"FuzzyPolicy"`` (or the class ``FuzzyQPolicy``); an env or env id here
        is taken as ``env`` with the default policy
    :param env: the environment to learn from (a Gymnasium env, a VecEnv or a registered id)
    :param learning_rate: alpha of eq. 6, a number in (0, 1] or a schedule of the remaining progress
    :param gamma: discount factor, in [0, 1)
    :param membership: ``"triangular"`` (fuzzy) or ``"crisp"`` (tabular); None: the
        ``variant``'s, else crisp for a grown rule base past two inputs and triangular otherwise
    :param grid: initial partitions per observation dimension (int, or one per dimension);
        default for a uniform rule base 14 up to two inputs and 7 past two (fewer past 4,096 rules,
        at least 2), for a hierarchical one 2 (crisp past ``max_rules / 4`` roots: 1)
    :param max_rules: rule budget; ``None`` keeps the uniform grid (QL/FQL); ``"auto"`` (the
        default): ``None`` up to two inputs (25 for variant HQL/HFQL), ``500 * d`` past two
    :param expansion_policy: which rule to split: ``"variance"`` (the paper: raw-score SD of the
        greedy action's q once converged), ``"td_error"`` (recent ``|TD error|``) or
        ``"disagreement"`` (the rule's greedy action against its neighbours' blend); None:
        variance up to two inputs, td_error past two
    :param splits_per_episode: rules split at the start of each episode
    :param split_dims: ``"all"`` dimensions of a rule at once, one at a time: ``"widest"`` (its
        coarsest) or ``"action"`` (where the greedy action changes most across the rule), or
        ``"auto"`` (all up to two inputs, else widest)
    :param min_samples: observations a rule needs before the expansion policy may split it
        (visits, and raw-score samples of its greedy action for ``"variance"``)
    :param split_maturity: a rule may split only once its greedy action has converged by eq. 9
        and gathered ``min_samples`` raw-score samples since the rule was made (any policy). The
        ``"variance"`` policy already asks this (its raw scores start once a rule converged), so
        with ``min_samples >= 1`` the option changes only ``"td_error"`` and ``"disagreement"``
    :param split_margin: split only when the best rule's score is at least this many times the
        median score of the rules with evidence; 0 splits whenever a rule qualifies
    :param split_interval: split only at the start of (or, with ``split_timing="step"``,
        during) episodes whose number is a multiple of this; 1 is every episode
    :param split_timing: ``"episode"`` (the paper: before each episode, the best of all rules)
        or ``"step"`` (after every update, the best of the rules it updated, as the paper envisaged)
    :param split_geometry: triangular children of a split: ``"bspline"`` (weights 0.5 at the
        sides, the value function kept exactly) or ``"replace"`` (unit weights, replacing the
        parent over its support as in the paper's Figure 2); crisp cells halve either way
    :param raw_score_window: ``None`` keeps eq. 7's sums over every sample (the paper); an
        integer W forgets them exponentially, each sample weighing (1 - 1/W) times the next,
        so the SD follows the recent spread of q instead of its drift while it learns
    :param convergence_tolerance: q[i, j] counts as converged once c[i, j] of eq. 9 reaches
        ``(1 - convergence_tolerance) / (1 - gamma)``
    :param action_centres: Box actions only: candidates per action dimension (a count, default
        3: low, middle, high; or explicit values); the candidates are their combinations
    :param observation_bounds: the box to partition: ``(low, high)``, an infinite entry measured
        as by ``"auto"`` (give the ranges you know, e.g. a cart's rail, and leave the rest to the
        warm-up); ``"auto"``, measured from a warm-up rollout of random actions (2,000 steps,
        widened by 10 % on each side), or ``[-clip_obs, clip_obs]`` when the env is a VecNormalize;
        or None, the observation space's bounds, with the inputs it leaves unbounded measured as by
        ``"auto"``. Observations outside
        are clipped onto the edge rules; ``train/clipped_fraction`` logs their share and a warning
        says when it persists. Bounds are given in the observation's own inputs (an angle pair's
        entries are ignored: its angle spans [-pi, pi])
    :param angle_inputs: (cos, sin) pairs of a Box observation that the rule base reads as one
        angle ``atan2(sin, cos)`` each, in the cosine's place (:mod:`sb3_hfql.angles`; ours, not the
        paper's): ``"detect"`` (the default), the pairs ``"auto"`` would take whose values over the
        env's reset and 32 random steps lie on the unit circle, with an angle that moves, so that
        the angle holds everything the pair does (found once, at construction, and saved with the
        model; a warning if one later leaves the circle); ``"auto"``, every pair of adjacent inputs
        the space bounds to [-1, 1] (Pendulum-v1: ``[(0, 1)]``, Acrobot-v1: ``[(0, 1), (2, 3)]``);
        ``[(cos index, sin index), ...]``; or None, every input as it is. The model still takes the
        env's own observations; the rule base, its rules and the exported controllers have the
        angles as inputs
    :param tilings: fuzzy tile coding (ours, not the paper's): this many copies of the uniform grid,
        copy k shifted on each input by a different fraction of a set's spacing, every rule of every
        copy learning as one rule base whose activations are normalised over all of them, so Q is the
        average of the copies' values. 1 (the default) is the grid alone. Above 1 the rule base does
        not grow: ``max_rules="auto"`` then means the tiled uniform grid, and the default grid counts
        the rules of every copy (at most 4096 in all, at least 2 sets per input)
    :param q_init: initial q of every rule and action; optimistic values make the agent try
        what it has not tried. None: 100 over one or two continuous inputs (MountainCarContinuous
        needs it), 1 over a tabular observation, where 100 would take too long to fall below what
        reaching the goal is worth (``config.Q_INIT_DEFAULTS``), and past two continuous inputs
        what the env's median reward over 500 random steps is worth forever, ``median / (1 -
        gamma)``, kept within [0, 100] (CartPole-v1: 100; Acrobot-v1 and LunarLander-v3, which
        charge a cost a step: 0; ``sb3_hfql.initial_values``), chosen when the model is built and
        saved with it as ``q_init``
    :param trace_lambda: eligibility-trace decay lambda of FQL(lambda), in [0, 1]; 0 is the
        paper's FQL; None: 0.95 for a uniform grid over up to two inputs, 0 for a grown one over
        up to two (the paper's) or a table, 0.9 past two inputs (``config.SCALED_DEFAULTS``)
    :param trace_kind: ``"accumulating"`` (Glorennec & Jouffe's FQL(lambda)) or ``"replacing"``
        traces (Singh & Sutton); crisp rule bases with lambda near 1 want replacing ones, fuzzy
        grids accumulating ones; None: accumulating up to two inputs, replacing past two
    :param exploration_fraction: fraction of training over which epsilon falls linearly (0: the
        final epsilon from the start)
    :param exploration_initial_eps: epsilon at the start
    :param exploration_final_eps: epsilon at the end
    :param step_size_decay: kappa of per-rule step sizes (ours, not the paper's): rule i learns
        with ``learning_rate / n_i**kappa``, n_i its visits counting this one, so rules seen often
        settle while new or rare ones still learn fast; in [0, 1], 0 (the default) is the paper's
        one step size for every rule
    :param exploration_visits: c of per-rule exploration (ours): a rule explores with probability
        ``max(epsilon, c / (c + n_i))``, so a rule seen c times still explores half the time
        whatever the time schedule says (Discrete actions: n is the match set's activation-weighted
        visits); 0 (the default) is the paper's epsilon alone. ``predict`` never uses it
    :param replay_buffer_size: experience replay through the rule base (ours): the last N
        transitions are kept, and after each env step's update ``replay_steps`` of them, drawn
        uniformly, are replayed by one-step FQL on the rule base as it is now (no traces; visits and
        the growth statistics move only with new transitions; with fuzzy Box rules each rule is
        credited with the candidate nearest the action taken). Like DQN's buffer it is not saved
        with the model. 0 (the default): no replay, the paper's online learning
    :param replay_steps: transitions replayed after each env step's update, in [1, 64]
    :param q_average_steps: Polyak averaging of the greedy policy (ours, not the paper's): None (the
        default) acts on q itself; an integer N keeps an exponential moving average of every rule's
        q-values, moved ``1/N`` of the way towards q after each env step (a time constant of N env
        steps; a rule made by a split starts from its q), and ``predict``, ``rules``, the plots and
        the exports act on it, so the greedy policy at the end of training is not the last update's
        noise. Training itself acts and learns on q, so the rule base learns exactly what it learns
        without it. ``run_batch`` refuses it
    :param variant: one of ``"QL"``, ``"FQL"``, ``"HQL"``, ``"HFQL"`` to take that row's
        ``membership`` and growth (``max_rules`` still yours for HQL/HFQL; ``"auto"``: 25 up to
        two inputs, ``500 * d`` past two)
    :param policy_kwargs: extra arguments of the policy; the rule base's settings are HFQL's own
        arguments and are refused here
    :param stats_window_size: episodes averaged by the rollout logs
    :param tensorboard_log: directory for TensorBoard logs
    :param seed: seed of the environments and of the kernels' random stream, in [0, 2**32)
    :param verbose: 0 silent, 1 training logs
    :param device: the rule base runs in numba on the CPU whatever is asked; where SB3 would
        pick another device (``"cuda"``, or ``"auto"`` on a CUDA machine) one warning says so
    :param _init_setup_model: build the policy now (``load`` passes False)
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {
        "FuzzyPolicy": FuzzyQPolicy,
        "FuzzyQPolicy": FuzzyQPolicy,
    }
    policy: FuzzyQPolicy

    def __init__(
        self,
        policy: str | type[FuzzyQPolicy] | GymEnv = "FuzzyPolicy",
        env: GymEnv | str | None = None,
        learning_rate: float | Schedule = 0.1,
        gamma: float = 0.99,
        membership: str | None = None,
        grid: int | tuple[int, ...] | None = None,
        max_rules: int | str | None = "auto",
        expansion_policy: str | None = None,
        splits_per_episode: int = 1,
        split_dims: str = "auto",
        min_samples: int = 20,
        split_maturity: bool = False,
        split_margin: float = 0.0,
        split_interval: int = 1,
        split_timing: str = "episode",
        split_geometry: str = "bspline",
        raw_score_window: int | None = None,
        convergence_tolerance: float = 0.05,
        action_centres: int | tuple | None = None,
        observation_bounds: tuple | str | None = None,
        angle_inputs: str | list | tuple | None = DETECT_ANGLES,
        tilings: int = 1,
        q_init: float | None = None,
        trace_lambda: float | None = None,
        trace_kind: str | None = None,
        exploration_fraction: float = 0.1,
        exploration_initial_eps: float = 0.1,
        exploration_final_eps: float = 0.0,
        step_size_decay: float = 0.0,
        exploration_visits: float = 0.0,
        replay_buffer_size: int = 0,
        replay_steps: int = 1,
        q_average_steps: int | None = None,
        variant: str | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        stats_window_size: int = 100,
        tensorboard_log: str | None = None,
        seed: int | None = None,
        verbose: int = 0,
        device: th.device | str = "cpu",
        _init_setup_model: bool = True,
    ):
        policy, env = policy_and_env(policy, env, self.policy_aliases, FuzzyQPolicy)
        membership, max_rules = apply_variant(variant, membership, max_rules)
        kernel_device(device)  # the CPU; a warning where SB3 would have chosen another device
        # SB3's own arguments are checked before SB3 stores them (and before the env is made).
        super().__init__(
            policy,  # policy_and_env resolved the env-first call form
            env,
            learning_rate=check_learning_rate(learning_rate),
            policy_kwargs=check_policy_kwargs(policy_kwargs),
            stats_window_size=check_int("stats_window_size", stats_window_size, 1),
            tensorboard_log=tensorboard_log,
            verbose=check_int("verbose", verbose, 0),
            device="cpu",
            support_multi_env=True,
            seed=check_seed(seed),
            supported_action_spaces=None,
        )
        self.gamma = gamma
        self.membership = membership
        self.grid = grid
        self.max_rules = max_rules
        self.expansion_policy = expansion_policy
        self.splits_per_episode = splits_per_episode
        self.split_dims = split_dims
        self.min_samples = min_samples
        self.split_maturity = split_maturity
        self.split_margin = split_margin
        self.split_interval = split_interval
        self.split_timing = split_timing
        self.split_geometry = split_geometry
        self.raw_score_window = raw_score_window
        self.convergence_tolerance = convergence_tolerance
        self.action_centres = action_centres
        self.observation_bounds = observation_bounds
        self.angle_inputs = angle_inputs
        self.tilings = tilings
        self.q_init = q_init
        self._q_init_default = q_init is None  # past two inputs, _setup_model chooses it from the rewards
        self.trace_lambda = trace_lambda
        self.trace_kind = trace_kind
        self.exploration_fraction = exploration_fraction
        self.exploration_initial_eps = exploration_initial_eps
        self.exploration_final_eps = exploration_final_eps
        self.step_size_decay = step_size_decay
        self.exploration_visits = exploration_visits
        self.replay_buffer_size = replay_buffer_size
        self.replay_steps = replay_steps
        self.q_average_steps = q_average_steps
        self.variant = variant
        # The bounds "auto" (or an unbounded space) measured: saved with the model, so a loaded
        # or exported model partitions the same box without an env to measure.
        self.measured_observation_bounds: tuple[list[float], list[float]] | None = None
        # The pairs angle_inputs="detect" found (None: not looked yet): saved with the model, so a
        # loaded or exported model reads the same inputs without an env to look at.
        self.detected_angle_pairs: list[list[int]] | None = None
        self._checked_alpha = -1.0  # the last learning rate _current_rates checked
        self._clipped_fraction = 0.0  # share of observations outside the bounds in the last window
        self._clipping_warned = False
        self._angles_warned = False  # a pair angle_inputs="detect" read as an angle left the circle
        self._n_updates = 0  # transitions the rule base learned from (train/n_updates)
        if _init_setup_model:  # a model being loaded takes the pairs its file found
            self._detect_angle_pairs()
        self._validate()
        self.exploration_rate = self.exploration_initial_eps
        if _init_setup_model:
            self._setup_model()

    def _validate(self) -> None:
        """Check every setting and store its normalised form (``config.check_hyperparameters``).

        Runs in the constructor and again in ``_setup_model``, so a model loaded from a file is
        checked too.
        """
        tabular = self._tabular_sizes() is not None  # a table learns by one-step Q-learning
        check_hyperparameters(self, self._n_inputs(), tabular)

    @property
    def rule_base_config(self) -> RuleBaseConfig:
        """The rule base's settings, from this model's arguments: what its policy is built from."""
        saved_before_03 = LOADING.get()  # grid=None in a file: saved before 0.3 stored the grid resolved
        return rule_base_config_of(
            self, self._n_inputs(), self._tabular_sizes(), self._angle_pairs(), saved_before_03
        )

    def resolved(self, name: str) -> Any:
        """A setting whose default (None) follows the input count and the rule base (``config.SCALED_DEFAULTS``), as
        this model resolved it; a ValueError before the model has an observation space."""
        value = getattr(self, name)
        if value is None:
            raise ValueError(f"{name} is chosen from the observation's inputs: give the model an env first")
        return value

    def _n_inputs(self) -> int | None:
        """The observation's number of inputs (None without an observation space yet)."""
        space = getattr(self, "observation_space", None)
        if space is None:
            return None
        return observation_inputs(space) - len(self._angle_pairs())

    def _angle_pairs(self) -> tuple[tuple[int, int], ...]:
        """The (cos, sin) pairs ``angle_inputs`` names in this model's observation space (under
        ``"detect"``, those :meth:`_detect_angle_pairs` found; none before it looked)."""
        value = getattr(self, "angle_inputs", None)
        if value == DETECT_ANGLES:
            return tuple((int(cos), int(sin)) for cos, sin in (self.detected_angle_pairs or ()))
        return resolve_pairs(value, self.observation_space)

    def _detect_angle_pairs(self) -> None:
        """Resolve ``angle_inputs="detect"`` once (:func:`sb3_hfql.angles.detect_pairs`), before the
        settings that follow the input count. A model loaded from a file saved by 0.2 (before
        angle_inputs) reads every input as it is, as it was trained."""
        if getattr(self, "angle_inputs", None) != DETECT_ANGLES or self.detected_angle_pairs is not None:
            return
        if LOADING.get() or getattr(self, "observation_space", None) is None:
            self.detected_angle_pairs = []
            return
        env = getattr(self, "env", None)
        if env is None:
            return
        # The rollout draws from the env and its action space: seeded, so a seeded model finds the
        # same pairs every time; _setup_model seeds them again afterwards, for training.
        self.set_random_seed(self.seed)
        self.detected_angle_pairs = as_list(detect_pairs(self.observation_space, env))
        if self.detected_angle_pairs and self.verbose >= 1:
            print(f"HFQL: inputs {self.detected_angle_pairs} read as angles (angle_inputs='detect')")

    def _choose_q_init(self) -> None:
        """Resolve a default ``q_init`` (None) past two continuous inputs once, from the rewards of
        a random rollout (:func:`sb3_hfql.initial_values.measure_q_init`), once every setting is
        checked and an over-budget rule base refused. A model loaded from a file keeps the q_init
        it holds."""
        wanted, self._q_init_default = getattr(self, "_q_init_default", False), False
        space, env = getattr(self, "observation_space", None), getattr(self, "env", None)
        if (
            not wanted
            or LOADING.get()
            or env is None
            or not isinstance(space, spaces.Box)
            or len(space.shape) != 1
        ):
            return  # a tabular space takes its own default (the policy refuses other spaces)
        n_dims = self._n_inputs() or 0
        if default_regime(n_dims, hierarchical=True) != "wide":
            return
        checked_layout(n_dims, self.action_space, self.rule_base_config)  # refused before the rollout
        # The rollout draws from the env and its action space: seeded, so a seeded model starts from
        # the same q every time; _setup_model seeds them again afterwards, for training.
        self.set_random_seed(self.seed)
        self.q_init = measure_q_init(env, self.gamma, notice_after=NOTICE_AFTER_SECONDS)
        if self.verbose >= 1:
            print(f"HFQL: q_init {self.q_init:g} from the rewards of random steps (q_init=None)")

    def _tabular_sizes(self) -> tuple[int, ...] | None:
        """Values per input of a tabular observation space (Discrete, MultiDiscrete, MultiBinary,
        a Tuple of them); None for a Box (or before the model has a space)."""
        space = getattr(self, "observation_space", None)
        return None if space is None else tabular_sizes(space)

    def _measure_observation_bounds(self) -> None:
        """Resolve ``observation_bounds="auto"`` (or the inputs that the space under the default None,
        or a given box, leaves unbounded) once
        (:func:`sb3_hfql.spaces.bounds_to_partition`); an over-budget rule base is refused first."""
        if self.measured_observation_bounds is not None:
            return
        n_dims = self._n_inputs() or 0
        measured, warmed_up = bounds_to_partition(
            self.observation_bounds,
            self.observation_space,
            self.env,
            before_warm_up=lambda: checked_layout(n_dims, self.action_space, self.rule_base_config),
            notice_after=NOTICE_AFTER_SECONDS,
        )
        if warmed_up and self.seed is not None:  # the warm-up drew from the env and action space
            self.set_random_seed(self.seed)
        if measured is not None:
            self.measured_observation_bounds = measured
            if self.verbose >= 1:
                print(f"HFQL: observation bounds {measured} (observation_bounds={self.observation_bounds!r})")

    # -- model construction ---------------------------------------------------------------------
    def _setup_model(self) -> None:
        self._detect_angle_pairs()
        self._validate()
        self._tabular = self._tabular_sizes() is not None
        self._setup_lr_schedule()
        self._choose_q_init()
        self.set_random_seed(self.seed)
        self._measure_observation_bounds()
        self.exploration_schedule = exploration_schedule(
            self.exploration_initial_eps, self.exploration_final_eps, self.exploration_fraction
        )
        kernel_seed = self.seed if self.seed is not None else int(np.random.randint(0, 2**31 - 1))
        self.policy = self.policy_class(  # type: ignore[assignment]
            self.observation_space,
            self.action_space,
            rule_base=self.rule_base_config,
            seed=kernel_seed,
            **self.policy_kwargs,
        )
        self.policy = self.policy.to(self.device)
        self.policy.exploration_rate = float(self.exploration_rate)  # a loaded model's too
        self._workspace = None
        self._replay = None
        centres = self.policy.centres_np
        # Largest L1 distance between two candidates (they form a product grid): scales disagreement.
        scale = float((centres.max(axis=0) - centres.min(axis=0)).sum()) or 1.0
        self._kernel_settings = Settings(
            float(self.gamma),
            float(self.gamma * self.resolved("trace_lambda")),
            float((1.0 - self.convergence_tolerance) / (1.0 - self.gamma)),
            bool(self.policy.discrete),
            scale,
            self.trace_kind == "replacing",
            1.0 if self.raw_score_window is None else 1.0 - 1.0 / float(self.raw_score_window),
            float(self.step_size_decay),
            float(self.exploration_visits),
            int(self.replay_steps) if self.replay_buffer_size > 0 else 0,
        )
        n_dims = self.policy.layout.n_dims
        mode = self.split_dims if self.split_dims != "auto" else ("all" if n_dims <= 2 else "widest")
        self._split_mode = SPLIT_MODES[mode]
        self._growth = self.growth_settings()
        self._replay_buffer()  # allocated now, as DQN's buffer is, once its size is checked

    def growth_settings(self, n_splits: int | None = None) -> Growth:
        """The ``Growth`` tuple the kernels' specialise takes (rulebase.expansion), from this
        model's arguments; ``n_splits`` overrides ``splits_per_episode``."""
        return make_growth(
            policy=self.resolved("expansion_policy"),
            split_mode=self._split_mode,
            geometry=self.split_geometry,
            max_rules=int(self.max_rules or 0),
            n_splits=int(self.splits_per_episode if n_splits is None else n_splits),
            min_samples=float(self.min_samples),
            mature=bool(self.split_maturity),
            converged_level=float(self._kernel_settings.converged_level),
            margin=float(self.split_margin),
            interval=int(self.split_interval),
            each_step=self.split_timing == "step",
        )

    def _excluded_save_params(self) -> list[str]:
        return [
            *super()._excluded_save_params(),
            "_workspace",
            "_replay",
            "_kernel_settings",
            "_growth",
            "exploration_schedule",
        ]

    @property
    def kernel_settings(self) -> Settings:
        """The constants the update kernels take (gamma, trace decay, convergence level, ...)."""
        return self._kernel_settings

    @property
    def expansion_settings(self) -> Growth:
        """What ``specialise`` takes (rulebase.expansion.Growth): expansion policy, split mode and
        geometry, budget, splits per call, the evidence a rule needs, and the pacing."""
        return self._growth

    @property
    def hierarchical(self) -> bool:
        """True when the rule base grows (``max_rules`` is set: HQL, HFQL)."""
        return isinstance(self.max_rules, int)

    def _replay_buffer(self):
        """The experience replay ring, allocated on first use once its size is checked; None when
        replay is off (update_batch then compiles without the replay kernels)."""
        if self._replay is None and self.replay_buffer_size > 0:
            n_dims = self.policy.layout.n_dims
            width = 1 if self.policy.discrete else self.policy.centres_np.shape[1]
            needed = replay_bytes(int(self.replay_buffer_size), n_dims, width)
            if needed > memory_limit():
                raise ValueError(
                    f"replay_buffer_size={self.replay_buffer_size:,} would need {format_bytes(needed)}, above "
                    f"the limit of {format_bytes(memory_limit())}; lower replay_buffer_size or raise the "
                    f"limit with the environment variable SB3_HFQL_MEMORY_LIMIT (bytes)"
                )
            self._replay = make_replay(int(self.replay_buffer_size), n_dims, width)
        return self._replay

    def _workspace_for(self, n_envs: int):
        ws = self._workspace
        if ws is None or ws.m1_count.shape[0] != n_envs:
            layout = self.policy.layout
            traces = self.resolved("trace_lambda") > 0
            check_memory(layout, self.policy.n_actions, self.policy.centres_np.shape[1], n_envs, traces)
            ws = make_workspace(
                n_envs,
                layout.n_dims,
                layout.node_capacity,
                layout.child_capacity,
                self.policy.n_actions,
                traces,
            )
            self._workspace = ws
        return ws

    def specialise(self, n_splits: int | None = None) -> int:
        """Split up to ``n_splits`` rules (default ``splits_per_episode``) now; returns how many.

        Ignores ``split_interval`` (learn applies it); the other growth settings hold.
        """
        if not self.hierarchical:
            return 0
        growth = self._growth
        if n_splits is not None:
            growth = self.growth_settings(check_int("n_splits", n_splits, 0))
        ws = self._workspace if self._workspace is not None else self._workspace_for(1)
        with rule_base_lock(self):
            return int(specialise(self.policy.rulebase, self.policy.learner, growth, ws))

    # -- training -----------------------------------------------------------------------------
    def learn(
        self: SelfHFQL,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 4,
        tb_log_name: str = "HFQL",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfHFQL:
        """Learn for ``total_timesteps`` env steps (summed over the VecEnv's envs).

        Each step: act on the current observations, step the envs, update the rule base on the
        transitions (eq. 4-9), hand the step to the callbacks; when episodes end, specialise
        (hierarchical rule bases) and log.

        :param log_interval: episodes between two log dumps
        """
        # SB3's _setup_learn resets the env when it starts over or has no last observation (a loaded
        # model): the episodes then are new, and a trace left by the last learn call must not reach them.
        new_episodes = reset_num_timesteps or self._last_obs is None
        total_timesteps, callback = self._setup_learn(
            total_timesteps, callback, reset_num_timesteps, tb_log_name, progress_bar
        )
        callback.on_training_start(locals(), globals())
        rollout = self._start_rollout()
        if new_episodes:
            clear_traces(rollout.workspace)
        # What DQN's collect_rollouts also hands its callbacks (they stay in callback.locals).
        callback.update_locals({"env": rollout.env, "callback": callback, "log_interval": log_interval})
        lock = rule_base_lock(self)  # save/export/get_parameters in another thread snapshot under it
        while self.num_timesteps < total_timesteps:
            alpha, epsilon = self._current_rates()
            step = self._collect_step(rollout, epsilon)
            with lock:
                self._train_step(rollout, step, alpha)
            self._update_info_buffer(step.infos, step.dones)
            self._update_current_progress_remaining(self.num_timesteps, total_timesteps)
            # What SB3's collect_rollouts hands its callbacks each step (on_training_start gave them
            # learn's locals: self, total_timesteps, ...); a dict, not locals(), in this hot loop.
            callback.update_locals(step.callback_locals(rollout))
            keep_going = callback.on_step()
            if step.n_finished:
                with lock:
                    self._end_episodes(rollout, step.n_finished, log_interval)
            if not keep_going:
                break
        self._record_progress()  # as DQN's, the logger holds these even before the first dump
        callback.on_training_end()
        return self

    def _current_rates(self) -> tuple[float, float]:
        """(alpha, epsilon) from the schedules at the current progress."""
        progress = self._current_progress_remaining
        epsilon = float(self.exploration_schedule(progress))
        if epsilon != self.exploration_rate:
            self.exploration_rate = epsilon
            self.policy.exploration_rate = epsilon
        alpha = self.lr_schedule(progress)
        if alpha != self._checked_alpha:  # a constant learning rate is checked once, not every step
            self._checked_alpha = checked_learning_rate(alpha)
        return self._checked_alpha, epsilon

    def _end_episodes(self, rollout: Rollout, n_finished: int, log_interval: int | None) -> None:
        """Per finished episode: Algorithm 2's specialisation (hierarchical rule bases), then the logs."""
        for _ in range(n_finished):
            self._episode_num += 1
            if (
                self.hierarchical
                and self.split_timing == "episode"
                and growth_due(self._growth, self._episode_num)
                and self.specialise() > 0
            ):
                rollout.reuse[:] = False  # the match sets found before the split are stale
            if log_interval is not None and self._episode_num % log_interval == 0:
                self._td_error = rollout.td_sum / max(rollout.td_count, 1)
                rollout.td_sum, rollout.td_count = 0.0, 0
                self.dump_logs()

    def predict(
        self,
        observation: np.ndarray | dict[str, np.ndarray],
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        """The action(s) for an observation or a batch; ``deterministic=False`` explores as in
        training, at the model's ``exploration_rate`` (as DQN's predict)."""
        self.policy.exploration_rate = float(self.exploration_rate)
        return self.policy.predict(observation, state, episode_start, deterministic)

    # -- rules and export (sb3_hfql.rules, sb3_hfql.export) --


def exploration_schedule(initial: float, final: float, fraction: float) -> Schedule:
    """Epsilon as a function of the remaining progress: linear from initial to final over the first
    ``fraction`` of training (0: final from the start)."""
    if fraction == 0.0:
        return ConstantSchedule(final)
    return LinearSchedule(initial, final, fraction)


__all__ = ["HFQL", "VARIANTS", "exploration_schedule"]
