"""HFQL: (Hierarchical) Fuzzy Q-Learning as a Stable-Baselines3 algorithm."""

from __future__ import annotations

import contextvars
import io
import os
import pathlib
import stat
import sys
import time
import warnings
import zipfile
from collections.abc import Iterable, Sequence
from typing import Any, ClassVar, TypeVar

import numpy as np
import torch as th
from stable_baselines3.common import base_class as _sb3_base_class
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, Schedule
from stable_baselines3.common.utils import ConstantSchedule, LinearSchedule, safe_mean

from sb3_hfql.config import (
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
    format_bytes,
    memory_limit,
    policy_and_env,
    rule_base_config_of,
)
from sb3_hfql.files import atomic as atomic_files
from sb3_hfql.files import bounded_npz
from sb3_hfql.files import export as serialization
from sb3_hfql.learning.expansion import Growth, growth_due, make_growth, specialise
from sb3_hfql.learning.kernels import Settings, make_workspace
from sb3_hfql.learning.locking import rule_base_lock
from sb3_hfql.policies import FuzzyQPolicy, checked_layout, kernel_device
from sb3_hfql.rollout import Rollout, RolloutSteps
from sb3_hfql.rulebase.geometry import check_memory
from sb3_hfql.rules import spec as rule_spec
from sb3_hfql.rules.extract import RuleList, extract_rules
from sb3_hfql.spaces import (
    bounds_to_partition,
    observation_inputs,
    tabular_sizes,
)

SelfHFQL = TypeVar("SelfHFQL", bound="HFQL")
NOTICE_AFTER_SECONDS = 2.0  # a bounds warm-up still running after this long says so on stderr


class HFQL(RolloutSteps, BaseAlgorithm):
    """
    Hierarchical Fuzzy Q-Learning: Waldock, Carse & Melhuish, "Learning Hierarchical Fuzzy
    Rule-based Systems for a Mobile Robot Controller", ICMI 2005. The paper's QL, FQL, HQL and
    HFQL are settings of this class (``variant``); the user guide's "The four variants" page
    describes the algorithm, which choices are the paper's and which are ours, and the defaults
    that scale with the number of inputs. Call forms: ``HFQL("MountainCarContinuous-v0")`` and
    SB3's ``HFQL("FuzzyPolicy", env)``. A tabular observation (Discrete, MultiDiscrete,
    MultiBinary, or a Tuple of them) is a QL table, one crisp rule per state. Every argument is checked when the model is built and
    again when it is loaded: a bad value raises a ValueError that names the argument.

    :param policy: ``"FuzzyPolicy"`` (or the class ``FuzzyQPolicy``); an env or env id here
        is taken as ``env`` with the default policy
    :param env: the environment to learn from (a Gymnasium env, a VecEnv or a registered id)
    :param learning_rate: alpha of eq. 6, a number in (0, 1] or a schedule of the remaining progress
    :param gamma: discount factor, in [0, 1)
    :param membership: ``"triangular"`` (fuzzy) or ``"crisp"`` (tabular); None: the
        ``variant``'s, else crisp for a grown rule base past two inputs and triangular otherwise
    :param grid: initial partitions per observation dimension (int, or one per dimension);
        default for a uniform rule base 7 (fewer past 4,096 rules, at least 2), for a
        hierarchical one 2 (crisp past ``max_rules / 4`` roots: 1)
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
        and gathered ``min_samples`` raw-score samples since the rule was made (any policy)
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
    :param observation_bounds: the box to partition: ``(low, high)``; ``"auto"``, measured from a
        warm-up rollout of random actions (2,000 steps, widened by 10 % on each side), or
        ``[-clip_obs, clip_obs]`` when the env is a VecNormalize; or None, the observation space's
        bounds, with the inputs it leaves unbounded measured as by ``"auto"``. Observations outside
        are clipped onto the edge rules; ``train/clipped_fraction`` logs their share and a warning
        says when it persists
    :param q_init: initial q of every rule and action; optimistic values make the agent try
        what it has not tried (MountainCarContinuous needs it)
    :param trace_lambda: eligibility-trace decay lambda of FQL(lambda), in [0, 1]; 0 is the
        paper's FQL; None: 0 up to two inputs, 0.9 past two
    :param trace_kind: ``"accumulating"`` (Glorennec & Jouffe's FQL(lambda)) or ``"replacing"``
        traces (Singh & Sutton); crisp rule bases with lambda near 1 want replacing ones; None:
        accumulating up to two inputs, replacing past two
    :param exploration_fraction: fraction of training over which epsilon falls linearly (0: the
        final epsilon from the start)
    :param exploration_initial_eps: epsilon at the start
    :param exploration_final_eps: epsilon at the end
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
        q_init: float = 100.0,
        trace_lambda: float | None = None,
        trace_kind: str | None = None,
        exploration_fraction: float = 0.1,
        exploration_initial_eps: float = 0.1,
        exploration_final_eps: float = 0.0,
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
            policy,  # type: ignore[arg-type]  # policy_and_env resolved the env-first call form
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
        self.q_init = q_init
        self.trace_lambda = trace_lambda
        self.trace_kind = trace_kind
        self.exploration_fraction = exploration_fraction
        self.exploration_initial_eps = exploration_initial_eps
        self.exploration_final_eps = exploration_final_eps
        self.variant = variant
        # The bounds "auto" (or an unbounded space) measured: saved with the model, so a loaded
        # or exported model partitions the same box without an env to measure.
        self.measured_observation_bounds: tuple[list[float], list[float]] | None = None
        self._checked_alpha = -1.0  # the last learning rate _current_rates checked
        self._clipped_fraction = 0.0  # share of observations outside the bounds in the last window
        self._clipping_warned = False
        self._n_updates = 0  # transitions the rule base learned from (train/n_updates)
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
        return rule_base_config_of(self, self._n_inputs(), self._tabular_sizes())

    def resolved(self, name: str) -> Any:
        """A setting whose default (None) follows the input count (``config.SCALED_DEFAULTS``), as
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
        return observation_inputs(space)

    def _tabular_sizes(self) -> tuple[int, ...] | None:
        """Values per input of a tabular observation space (Discrete, MultiDiscrete, MultiBinary,
        a Tuple of them); None for a Box (or before the model has a space)."""
        space = getattr(self, "observation_space", None)
        return None if space is None else tabular_sizes(space)

    def _measure_observation_bounds(self) -> None:
        """Resolve ``observation_bounds="auto"`` (or an unbounded space under the default None) once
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
        self._validate()
        self._tabular = self._tabular_sizes() is not None
        self._setup_lr_schedule()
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
        )
        n_dims = self.policy.layout.n_dims
        mode = self.split_dims if self.split_dims != "auto" else ("all" if n_dims <= 2 else "widest")
        self._split_mode = SPLIT_MODES[mode]
        self._growth = self.growth_settings()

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

    @property
    def n_rules(self) -> int:
        """Number of rules in the rule base now."""
        return self.policy.n_rules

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
        total_timesteps, callback = self._setup_learn(
            total_timesteps, callback, reset_num_timesteps, tb_log_name, progress_bar
        )
        callback.on_training_start(locals(), globals())
        rollout = self._start_rollout()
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

    def dump_logs(self) -> None:
        """Write the rollout, train and time logs (the keys SB3's DQN writes, plus the rule base)."""
        assert self.ep_info_buffer is not None and self.ep_success_buffer is not None
        time_elapsed = max((time.time_ns() - self.start_time) / 1e9, sys.float_info.epsilon)
        fps = int((self.num_timesteps - self._num_timesteps_at_start) / time_elapsed)
        self.logger.record("time/episodes", self._episode_num, exclude="tensorboard")
        if len(self.ep_info_buffer) > 0 and len(self.ep_info_buffer[0]) > 0:
            self.logger.record("rollout/ep_rew_mean", safe_mean([info["r"] for info in self.ep_info_buffer]))
            self.logger.record("rollout/ep_len_mean", safe_mean([info["l"] for info in self.ep_info_buffer]))
        if len(self.ep_success_buffer) > 0:
            self.logger.record("rollout/success_rate", safe_mean(self.ep_success_buffer))
        self._record_progress()
        self.logger.record("train/td_error", getattr(self, "_td_error", 0.0))
        self.logger.record("train/clipped_fraction", self._clipped_fraction)
        self.logger.record("train/learning_rate", float(self.lr_schedule(self._current_progress_remaining)))
        self.logger.record("time/fps", fps)
        self.logger.record("time/time_elapsed", int(time_elapsed), exclude="tensorboard")
        self.logger.record("time/total_timesteps", self.num_timesteps, exclude="tensorboard")
        self.logger.dump(step=self.num_timesteps)

    def _record_progress(self) -> None:
        """The values DQN keeps recorded between dumps (the exploration rate, the update count),
        and the rule base's size."""
        self.logger.record("rollout/exploration_rate", self.exploration_rate)
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/n_rules", self.n_rules)

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        return ["policy"], []

    def save(
        self,
        path: str | pathlib.Path | io.BufferedIOBase,
        exclude: Iterable[str] | None = None,
        include: Iterable[str] | None = None,
    ) -> None:
        """SB3's ``save``; to a path it writes a temporary file in the same folder and renames it
        over ``path`` (``os.replace``), so an interrupted save leaves the previous file intact.
        Temporaries that killed saves and exports left in that folder are removed first."""
        if not isinstance(path, (str, pathlib.Path)):
            with rule_base_lock(self):
                super().save(path, exclude=exclude, include=include)
            return
        target = pathlib.Path(path)
        if target.suffix == "":  # as SB3's open_path: "model" -> "model.zip"
            target = pathlib.Path(f"{target}.zip")
        if target.is_dir():
            warnings.warn(f"Path '{target}' is a folder. Will save instead to {target}_2", stacklevel=2)
            target = pathlib.Path(f"{target}_2")
        target.parent.mkdir(parents=True, exist_ok=True)
        atomic_files.remove_stale_temporaries(target.parent, finish=serialization.finish_interrupted_export)
        with atomic_files.written_temporary(target) as (temporary, file), rule_base_lock(self):
            super().save(file, exclude=exclude, include=include)
        try:
            os.replace(temporary, target)
        except BaseException:
            temporary.unlink(missing_ok=True)
            raise
        finally:
            atomic_files.release(temporary)
        atomic_files.sync_folder(target.parent)

    @classmethod
    def load(
        cls: type[SelfHFQL],
        path: str | pathlib.Path | io.BufferedIOBase,
        env: GymEnv | None = None,
        device: th.device | str = "auto",
        custom_objects: dict[str, Any] | None = None,
        print_system_info: bool = False,
        force_reset: bool = True,
        **kwargs,
    ) -> SelfHFQL:
        """SB3's ``load``, with a clear ValueError when ``path`` is not an HFQL model.

        The model runs on the CPU whatever ``device`` says (one warning where SB3 would have
        chosen another device, as the constructor).

        The settings unpickled from the zip are checked as the constructor checks them
        (``_setup_model`` runs ``_validate`` and the memory cap), and the rule base in
        ``policy.pth`` is proven by :func:`~sb3_hfql.rulebase.validate.validate_rule_base`
        before it is copied into the policy.
        """
        kernel_device(device)
        source = _model_file(path)
        checked = _check_hfql_file(path, custom_objects, source)
        token = _LOADING.set(True)
        once = _CHECKED_ZIP.set((source, checked))  # SB3's load takes these instead of unpickling again
        try:
            return super().load(
                source,
                env=env,
                device="cpu",
                custom_objects=custom_objects,
                print_system_info=print_system_info,
                force_reset=force_reset,
                **kwargs,
            )
        except _RejectedParameters as error:
            raise ValueError(
                f"{path!r} is a corrupted HFQL model: its saved rule base does not fit its saved "
                f"settings: {error.__cause__} (save it again from the original model)"
            ) from error.__cause__
        finally:
            _CHECKED_ZIP.reset(once)
            _LOADING.reset(token)

    def get_parameters(self) -> dict[str, dict]:
        """SB3's ``get_parameters``, copied under the rule-base lock: consistent while ``learn`` runs
        in another thread."""
        with rule_base_lock(self):
            return {
                name: {
                    key: value.clone() if isinstance(value, th.Tensor) else value
                    for key, value in state.items()
                }
                for name, state in super().get_parameters().items()
            }

    def set_parameters(
        self,
        load_path_or_dict: str | dict[str, th.Tensor],
        exact_match: bool = True,
        device: th.device | str = "auto",
    ) -> None:
        """SB3's ``set_parameters``; the policy validates the rule base before anything is copied. A
        path must be a regular file whose zip sizes pass the checks of ``load``.

        The tensors are read onto the CPU (``device`` is accepted as SB3's, and not used). With
        ``exact_match``, missing or unexpected buffers raise a RuntimeError, as torch's."""
        if isinstance(load_path_or_dict, (str, pathlib.Path)):
            load_path_or_dict = _model_file(load_path_or_dict)
        try:
            with rule_base_lock(self):
                super().set_parameters(load_path_or_dict, exact_match=exact_match, device="cpu")
        except ValueError as error:
            if _LOADING.get():  # SB3's load catches ValueErrors (its old-DQN patch): carry ours past it
                raise _RejectedParameters() from error
            raise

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
    def rules(
        self,
        input_names: Sequence[str] | None = None,
        action_names: Sequence[str] | None = None,
        labels: dict | None = None,
        sort_by: str = "index",
        min_visits: int = 0,
        top: int | None = None,
        label_style: str = "words",
    ) -> RuleList:
        """The alive rules as a ``sb3_hfql.rules.RuleList`` (prints as text; ``.to_markdown()``)."""
        return extract_rules(self, input_names, action_names, labels, sort_by, min_visits, top, label_style)

    def export(
        self, path: str | pathlib.Path, key: bytes | str | None = None
    ) -> tuple[pathlib.Path, pathlib.Path]:
        """Write ``<path>.json`` + ``<path>.npz`` (no pickle), atomically as a pair; with ``key``,
        signed with HMAC-SHA256. See :mod:`sb3_hfql.files.export`."""
        return serialization.export_model(self, path, key=key)

    @classmethod
    def from_export(
        cls: type[SelfHFQL],
        path: str | pathlib.Path,
        env: GymEnv | None = None,
        verify_checksum: bool = True,
        key: bytes | str | None = None,
    ) -> SelfHFQL:
        """Load a model written by ``export``, unpickling nothing; a ValueError if the files are
        damaged, too large or inconsistent, or (given ``key``) unsigned or signed otherwise."""
        return serialization.load_export(cls, path, env=env, verify_checksum=verify_checksum, key=key)

    @classmethod
    def from_rules(cls: type[SelfHFQL], env: GymEnv | str, spec: Any, **kwargs: Any) -> SelfHFQL:
        """A model whose initial q makes a hand-written rule base greedy; see :mod:`sb3_hfql.rules.spec`."""
        return rule_spec.rules_from_spec(spec, env, cls, **kwargs)

    @classmethod
    def from_fll(cls: type[SelfHFQL], path: str | pathlib.Path, env: GymEnv | str, **kwargs: Any) -> SelfHFQL:
        """A model whose greedy policy is a fuzzylite FLL controller; see :mod:`sb3_hfql.deploy.importers`."""
        from sb3_hfql.deploy import importers

        return importers.from_fll(cls, path, env, **kwargs)

    @classmethod
    def from_fis(cls: type[SelfHFQL], path: str | pathlib.Path, env: GymEnv | str, **kwargs: Any) -> SelfHFQL:
        """A model whose greedy policy is a MATLAB FIS controller; see :mod:`sb3_hfql.deploy.importers`."""
        from sb3_hfql.deploy import importers

        return importers.from_fis(cls, path, env, **kwargs)


MAX_SAVE_MEMBERS = 16  # an SB3 save holds data, policy.pth, pytorch_variables.pth and two text files

# True while HFQL.load runs: set_parameters then hands its ValueError on as _RejectedParameters.
_LOADING: contextvars.ContextVar[bool] = contextvars.ContextVar("sb3_hfql_loading", default=False)


class _RejectedParameters(Exception):
    """The ValueError of set_parameters inside HFQL.load (its ``__cause__``)."""


# The zip HFQL.load has just read and checked, and what load_from_zip_file gave for it: SB3's
# load (which calls load_from_zip_file through its module) takes it rather than unpickle twice.
_CHECKED_ZIP: contextvars.ContextVar[tuple[Any, tuple] | None] = contextvars.ContextVar(
    "sb3_hfql_checked_zip", default=None
)
_sb3_load_from_zip_file = _sb3_base_class.load_from_zip_file


def _load_checked_zip(load_path: Any, *args: Any, **kwargs: Any) -> tuple:
    checked = _CHECKED_ZIP.get()
    if checked is not None and checked[0] is load_path:
        return checked[1]
    return _sb3_load_from_zip_file(load_path, *args, **kwargs)


_sb3_base_class.load_from_zip_file = _load_checked_zip


def _model_file(path: Any) -> Any:
    """The bytes of the model file at ``path`` (a BytesIO, read once; a file object is returned as
    it is): refused with a ValueError, before anything is read, unless it is a regular file (a FIFO
    would block for ever, /dev/zero would fill memory); its zip sizes are checked
    (:func:`_check_zip_sizes`) before it is read whole."""
    if not isinstance(path, (str, pathlib.Path)):
        return path
    target = pathlib.Path(path)
    if target.suffix == "" and not target.exists():  # as SB3's open_path: "model" -> "model.zip"
        target = pathlib.Path(f"{target}.zip")
    fd = os.open(target, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))  # FileNotFoundError as SB3's
    try:
        mode = os.fstat(fd).st_mode
        if stat.S_ISDIR(mode):
            raise ValueError(f"{path!r} is not an HFQL model: it could not be read (Is a directory)")
        if not stat.S_ISREG(mode):
            raise ValueError(
                f"{path!r} is not an HFQL model: it is not a regular file (a FIFO, device or socket?); "
                f"give the path of a .zip that HFQL.save wrote"
            )
        # members at most the cap together, plus the zip's own records (headers, directory)
        limit = memory_limit() + 2 * bounded_npz.MAX_DIRECTORY_ENTRY * MAX_SAVE_MEMBERS
        with os.fdopen(os.dup(fd), "rb") as file:
            _check_zip_sizes(path, file)
            file.seek(0)
            data = file.read(limit + 1)
    finally:
        os.close(fd)
    if len(data) > limit:
        raise ValueError(
            f"{path!r} is not an HFQL model: it is larger than {format_bytes(limit)}, more than a save "
            f"within the memory limit can be"
        )
    return io.BytesIO(data)


def _check_zip_sizes(path: Any, source: Any = None) -> None:
    """Refuse a zip whose directory or members are larger than an HFQL save can be (the memory
    cap, for each member and for all of them together), before SB3 reads it: a member that
    inflates without bound never reaches torch."""
    file = _model_file(path) if source is None else source
    if not (hasattr(file, "seekable") and file.seekable()):
        return
    limit = memory_limit()
    position = file.tell()
    try:
        try:
            entries, directory = bounded_npz.directory_size(file)
        except ValueError:
            return  # damaged: the checks below name it as SB3 sees it
        if entries > MAX_SAVE_MEMBERS or directory > bounded_npz.MAX_DIRECTORY_ENTRY * MAX_SAVE_MEMBERS:
            raise ValueError(
                f"{path!r} is not an HFQL model: its zip directory lists {entries:,} entries in "
                f"{directory:,} bytes; an HFQL save holds at most {MAX_SAVE_MEMBERS}"
            )
        try:
            file.seek(position)
            with zipfile.ZipFile(file) as archive:
                infos = archive.infolist()
        except (zipfile.BadZipFile, OSError, EOFError, ValueError):
            return
    finally:
        file.seek(position)
    large = [info for info in infos if info.file_size > limit]
    if large:
        raise ValueError(
            f"{path!r} is not an HFQL model: its member {large[0].filename!r} declares "
            f"{format_bytes(large[0].file_size)}, above the memory limit of {format_bytes(limit)}"
        )
    total = sum(info.file_size for info in infos)
    if total > limit:
        raise ValueError(
            f"{path!r} is not an HFQL model: its {len(infos)} members declare {format_bytes(total)} "
            f"together, above the memory limit of {format_bytes(limit)}"
        )


def _check_hfql_file(path: Any, custom_objects: dict[str, Any] | None, source: Any = None) -> tuple:
    """Raise a ValueError naming ``path`` unless it is an SB3 zip holding an HFQL model; returns
    what ``load_from_zip_file`` read from it (``source``: its bytes, from :func:`_model_file`)."""
    source = _model_file(path) if source is None else source  # zip sizes checked
    if source is path:
        _check_zip_sizes(path, source)
    position = source.tell() if isinstance(source, io.IOBase) else None
    try:
        data, params, variables = _sb3_load_from_zip_file(source, custom_objects=custom_objects, device="cpu")
    except FileNotFoundError:
        raise
    except Exception as error:
        raise ValueError(
            f"{path!r} is not an HFQL model: it could not be read as a Stable-Baselines3 zip file ({error})"
        ) from error
    finally:
        if position is not None:
            source.seek(position)
    if not data:
        raise ValueError(
            f"{path!r} is not an HFQL model: it holds no model data (no 'data' entry); "
            f"the file is truncated or corrupted, or it is not a Stable-Baselines3 save"
        )
    policy_class = data.get("policy_class")
    if isinstance(policy_class, type) and issubclass(policy_class, FuzzyQPolicy) and "policy" not in params:
        raise ValueError(
            f"{path!r} is a corrupted HFQL model: it holds no policy parameters ('policy.pth' is missing)"
        )
    if not (isinstance(policy_class, type) and issubclass(policy_class, FuzzyQPolicy)) or "policy" not in (
        params or {}
    ):
        name = getattr(policy_class, "__name__", repr(policy_class))
        raise ValueError(
            f"{path!r} is not an HFQL model: its policy is {name}, not a FuzzyQPolicy "
            f"(was it saved by another algorithm? load it with that algorithm's class)"
        )
    return data, params, variables


def exploration_schedule(initial: float, final: float, fraction: float) -> Schedule:
    """Epsilon as a function of the remaining progress: linear from initial to final over the first
    ``fraction`` of training (0: final from the start)."""
    if fraction == 0.0:
        return ConstantSchedule(final)
    return LinearSchedule(initial, final, fraction)


__all__ = ["HFQL", "VARIANTS", "exploration_schedule"]
