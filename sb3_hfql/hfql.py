"""HFQL: (Hierarchical) Fuzzy Q-Learning as a Stable-Baselines3 algorithm."""

from __future__ import annotations

import io
import os
import pathlib
import sys
import time
import uuid
import warnings
from collections.abc import Iterable, Sequence
from typing import Any, ClassVar, TypeVar

import numpy as np
import torch as th
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.save_util import load_from_zip_file
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, Schedule
from stable_baselines3.common.utils import LinearSchedule, safe_mean
from stable_baselines3.common.vec_env import VecEnv

from sb3_hfql.kernels import Settings, act_batch, compiled, make_workspace, update_batch
from sb3_hfql.policies import FuzzyQPolicy
from sb3_hfql.rulebase.expansion import (
    EXPANSION_POLICIES,
    SPLIT_GEOMETRIES,
    SPLIT_MODES,
    growth_due,
    make_growth,
    specialise,
    specialise_matched,
)
from sb3_hfql.rulebase.geometry import N_RULES

SelfHFQL = TypeVar("SelfHFQL", bound="HFQL")

TRACE_KINDS = ("accumulating", "replacing")
SPLIT_TIMINGS = ("episode", "step")

# The paper's four algorithms (Table I) as settings of this class.
VARIANTS: dict[str, dict[str, Any]] = {
    "QL": {"membership": "crisp", "max_rules": None},
    "FQL": {"membership": "triangular", "max_rules": None},
    "HQL": {"membership": "crisp"},
    "HFQL": {"membership": "triangular"},
}


class HFQL(BaseAlgorithm):
    """
    Hierarchical Fuzzy Q-Learning: Waldock, Carse & Melhuish, "Learning Hierarchical Fuzzy
    Rule-based Systems for a Mobile Robot Controller", ICMI 2005.

    A rule base over the (bounded, 1-D Box) observation holds one q-value per rule and
    candidate action. Each active rule picks a candidate epsilon-greedily; the global action
    is their centre of sums (Box actions) or the best blended candidate (Discrete actions).
    A hierarchical rule base (``max_rules`` set) starts from ``grid`` and, at the start of
    each episode, splits the rule its expansion policy ranks first, up to ``max_rules``.

    The paper's four algorithms are settings of this class:

    ========  =====================  ==============================
    paper     ``membership``         ``max_rules``
    ========  =====================  ==============================
    QL        ``"crisp"``            ``None`` (uniform grid: a table)
    FQL       ``"triangular"``       ``None`` (uniform grid)
    HQL       ``"crisp"``            the rule budget, e.g. 25
    HFQL      ``"triangular"``       the rule budget, e.g. 25
    ========  =====================  ==============================

    Call forms: ``HFQL("MountainCarContinuous-v0")`` (env first, the default policy) and
    SB3's ``HFQL("FuzzyPolicy", env)``.

    :param policy: ``"FuzzyPolicy"`` (or the class ``FuzzyQPolicy``); an env or env id here
        is taken as ``env`` with the default policy
    :param env: the environment to learn from (a Gymnasium env, a VecEnv or a registered id)
    :param learning_rate: alpha of eq. 6, a float or a schedule of the remaining progress
    :param gamma: discount factor
    :param membership: ``"triangular"`` (fuzzy) or ``"crisp"`` (tabular)
    :param grid: initial partitions per observation dimension (int, or one per dimension);
        default 7 for a uniform rule base, 2 for a hierarchical one
    :param max_rules: rule budget; ``None`` keeps the uniform grid (QL/FQL)
    :param expansion_policy: which rule to split: ``"variance"`` (the paper: raw-score SD of the
        greedy action's q once converged), ``"td_error"`` (recent |TD error|) or
        ``"disagreement"`` (the rule's greedy action against its neighbours' blend)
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
    :param observation_bounds: ``(low, high)`` box to partition, required where the
        observation space is unbounded; observations outside it are clipped onto its edge
    :param q_init: initial q of every rule and action; optimistic values make the agent try
        what it has not tried (MountainCarContinuous needs it)
    :param trace_lambda: eligibility-trace decay lambda of FQL(lambda); 0 is the paper's FQL
    :param trace_kind: ``"accumulating"`` (Glorennec & Jouffe's FQL(lambda)) or ``"replacing"``
        traces (Singh & Sutton); crisp rule bases with lambda near 1 want replacing ones
    :param exploration_fraction: fraction of training over which epsilon falls linearly
    :param exploration_initial_eps: epsilon at the start
    :param exploration_final_eps: epsilon at the end
    :param variant: one of ``"QL"``, ``"FQL"``, ``"HQL"``, ``"HFQL"`` to take that row's
        ``membership``/``max_rules`` settings (``max_rules`` still yours for HQL/HFQL; default 25)
    :param policy_kwargs: extra arguments of the policy
    :param stats_window_size: episodes averaged by the rollout logs
    :param tensorboard_log: directory for TensorBoard logs
    :param seed: seed of the environments and of the kernels' random stream
    :param verbose: 0 silent, 1 training logs
    :param device: only ``"cpu"`` (or ``"auto"``): the rule base runs in numba on the CPU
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
        membership: str = "triangular",
        grid: int | Sequence[int] | None = None,
        max_rules: int | None = None,
        expansion_policy: str = "variance",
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
        action_centres: int | Sequence | None = None,
        observation_bounds: tuple | None = None,
        q_init: float = 100.0,
        trace_lambda: float = 0.0,
        trace_kind: str = "accumulating",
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
        if not isinstance(policy, (str, type)) or (
            isinstance(policy, str) and policy not in self.policy_aliases
        ):
            if env is not None:
                raise ValueError(
                    f"policy must be one of {sorted(self.policy_aliases)} or a FuzzyQPolicy subclass, got {policy!r}"
                )
            policy, env = "FuzzyPolicy", policy  # HFQL(env) / HFQL("MountainCarContinuous-v0")
        if variant is not None:
            if variant not in VARIANTS:
                raise ValueError(f"variant must be one of {sorted(VARIANTS)}, got {variant!r}")
            membership = VARIANTS[variant]["membership"]
            if variant in ("QL", "FQL"):
                max_rules = None
            elif max_rules is None:
                max_rules = 25
        if str(device) not in ("cpu", "auto"):
            raise ValueError(
                f"HFQL runs its rule base with numba on the CPU; device={device!r} is not supported, use 'cpu'"
            )
        super().__init__(
            policy,
            env,
            learning_rate=learning_rate,
            policy_kwargs=policy_kwargs,
            stats_window_size=stats_window_size,
            tensorboard_log=tensorboard_log,
            verbose=verbose,
            device="cpu",
            support_multi_env=True,
            seed=seed,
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
        self.exploration_rate = exploration_initial_eps
        self._validate()
        if _init_setup_model:
            self._setup_model()

    def _validate(self) -> None:
        if not 0.0 <= self.gamma < 1.0:
            raise ValueError(f"gamma must be in [0, 1), got {self.gamma}")
        if not 0.0 <= self.trace_lambda <= 1.0:
            raise ValueError(f"trace_lambda must be in [0, 1], got {self.trace_lambda}")
        if self.trace_kind not in TRACE_KINDS:
            raise ValueError(f"trace_kind must be one of {list(TRACE_KINDS)}, got {self.trace_kind!r}")
        if self.expansion_policy not in EXPANSION_POLICIES:
            raise ValueError(
                f"expansion_policy must be one of {sorted(EXPANSION_POLICIES)}, got {self.expansion_policy!r}"
            )
        if self.split_dims not in (*SPLIT_MODES, "auto"):
            raise ValueError(f"split_dims must be one of {[*SPLIT_MODES, 'auto']}, got {self.split_dims!r}")
        if not 0.0 < self.convergence_tolerance < 1.0:
            raise ValueError(f"convergence_tolerance must be in (0, 1), got {self.convergence_tolerance}")
        for name in ("exploration_initial_eps", "exploration_final_eps"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {getattr(self, name)}")
        if self.splits_per_episode < 0 or self.min_samples < 0:
            raise ValueError("splits_per_episode and min_samples must be >= 0")
        self._validate_growth()

    def _validate_growth(self) -> None:
        """The growth settings (split_* and raw_score_window): each error names the fix."""
        if not isinstance(self.split_maturity, (bool, np.bool_)):
            raise ValueError(f"split_maturity must be True or False, got {self.split_maturity!r}")
        margin = self.split_margin
        if isinstance(margin, bool) or not isinstance(margin, (int, float)) or not 0.0 <= margin < np.inf:
            raise ValueError(
                f"split_margin must be a finite number >= 0 (a multiple of the median score; 0 turns "
                f"the margin off), got {margin!r}"
            )
        interval = self.split_interval
        if isinstance(interval, bool) or not isinstance(interval, (int, np.integer)) or interval < 1:
            raise ValueError(
                f"split_interval must be a whole number of episodes >= 1 (1 splits every episode), "
                f"got {interval!r}"
            )
        if self.split_timing not in SPLIT_TIMINGS:
            raise ValueError(f"split_timing must be one of {list(SPLIT_TIMINGS)}, got {self.split_timing!r}")
        if self.split_geometry not in SPLIT_GEOMETRIES:
            raise ValueError(
                f"split_geometry must be one of {sorted(SPLIT_GEOMETRIES)}, got {self.split_geometry!r}"
            )
        window = self.raw_score_window
        if window is None:
            return
        if isinstance(window, bool) or not isinstance(window, (int, np.integer)) or window < 2:
            raise ValueError(
                f"raw_score_window must be None (keep every sample, as the paper) or a whole number "
                f"of samples >= 2, got {window!r}"
            )
        if self.min_samples >= window:
            raise ValueError(
                f"raw_score_window={window} forgets samples so fast that a rule's weighted sample "
                f"count never reaches min_samples={self.min_samples}; raise raw_score_window above "
                f"min_samples or lower min_samples"
            )

    # -- model construction ---------------------------------------------------------------------
    def _setup_model(self) -> None:
        self._setup_lr_schedule()
        self.set_random_seed(self.seed)
        self.exploration_schedule = LinearSchedule(
            self.exploration_initial_eps, self.exploration_final_eps, self.exploration_fraction
        )
        grid = self.grid if self.grid is not None else (7 if self.max_rules is None else 2)
        kernel_seed = self.seed if self.seed is not None else int(np.random.randint(0, 2**31 - 1))
        kwargs = dict(
            membership=self.membership,
            grid=grid,
            max_rules=self.max_rules,
            action_centres=self.action_centres,
            observation_bounds=self.observation_bounds,
            q_init=self.q_init,
            seed=kernel_seed,
        )
        kwargs.update(self.policy_kwargs)
        self.policy = self.policy_class(self.observation_space, self.action_space, **kwargs)  # type: ignore[assignment]
        self.policy = self.policy.to(self.device)
        self._workspace = None
        centres = self.policy.centres_np
        scale = float(np.abs(centres[:, None, :] - centres[None, :, :]).sum(axis=-1).max()) or 1.0
        self._settings = Settings(
            float(self.gamma),
            float(self.gamma * self.trace_lambda),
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

    def growth_settings(self, n_splits: int | None = None):
        """The ``Growth`` tuple the kernels' specialise takes (rulebase.expansion)."""
        return make_growth(
            policy=self.expansion_policy,
            split_mode=self._split_mode,
            geometry=self.split_geometry,
            max_rules=int(self.max_rules or 0),
            n_splits=int(self.splits_per_episode if n_splits is None else n_splits),
            min_samples=float(self.min_samples),
            mature=bool(self.split_maturity),
            converged_level=float(self._settings.converged_level),
            margin=float(self.split_margin),
            interval=int(self.split_interval),
            each_step=self.split_timing == "step",
        )

    def _excluded_save_params(self) -> list[str]:
        return [
            *super()._excluded_save_params(),
            "_workspace",
            "_settings",
            "_growth",
            "exploration_schedule",
        ]

    def _workspace_for(self, n_envs: int):
        ws = self._workspace
        if ws is None or ws.m1_count.shape[0] != n_envs:
            layout = self.policy.layout
            ws = make_workspace(
                n_envs,
                layout.n_dims,
                layout.node_capacity,
                layout.child_capacity,
                self.policy.n_actions,
                traces=self.trace_lambda > 0,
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
        if self.max_rules is None:
            return 0
        growth = self._growth if n_splits is None else self.growth_settings(n_splits)
        ws = self._workspace if self._workspace is not None else self._workspace_for(1)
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

        :param log_interval: episodes between two log dumps
        """
        total_timesteps, callback = self._setup_learn(
            total_timesteps, callback, reset_num_timesteps, tb_log_name, progress_bar
        )
        callback.on_training_start(locals(), globals())
        assert self.env is not None
        env: VecEnv = self.env
        policy = self.policy
        rulebase, learner, centres = policy.rulebase, policy.learner, policy.centres_np
        ws = self._workspace_for(env.num_envs)
        settings = self._settings
        discrete = policy.discrete
        n_envs = env.num_envs
        action_width = 1 if discrete else centres.shape[1]
        actions = np.zeros((n_envs, action_width))
        td_sum, td_count = 0.0, 0
        hierarchical = self.max_rules is not None
        grow_each_step = hierarchical and self.split_timing == "step"
        grow_now = (
            compiled(specialise_matched, rulebase, learner, self._growth, ws) if grow_each_step else None
        )
        obs = np.ascontiguousarray(self._last_obs, dtype=np.float64)
        policy.check_observations(obs)
        # Where an episode goes on and the rule base did not change, the next observation's
        # match set (found by the update) is the next action's: act_next reuses it.
        reuse = np.zeros(n_envs, dtype=np.bool_)
        terminated = np.zeros(n_envs, dtype=np.bool_)
        rewards64 = np.zeros(n_envs)
        act = compiled(act_batch, obs, rulebase, learner, ws, 0.0, centres, discrete, reuse, actions)
        update = compiled(
            update_batch,
            obs,
            rewards64,
            terminated,
            terminated,
            rulebase,
            learner,
            ws,
            0.0,
            settings,
            centres,
        )

        while self.num_timesteps < total_timesteps:
            epsilon = float(self.exploration_schedule(self._current_progress_remaining))
            if epsilon != self.exploration_rate:
                self.exploration_rate = epsilon
                policy.exploration_rate = epsilon
            alpha = float(self.lr_schedule(self._current_progress_remaining))
            if not np.isfinite(alpha):
                raise ValueError(
                    f"HFQL's learning rate must be a finite number, got {alpha} from learning_rate"
                )
            act(obs, rulebase, learner, ws, epsilon, centres, discrete, reuse, actions)
            env_actions = actions[:, 0].astype(np.int64) if discrete else actions.copy()
            new_obs, rewards, dones, infos = env.step(env_actions)
            self.num_timesteps += n_envs

            dones = np.asarray(dones, dtype=np.bool_)
            any_done = bool(dones.any())
            next_obs = np.array(new_obs, dtype=np.float64, order="C")
            terminated[:] = False
            if any_done:
                for idx in np.flatnonzero(dones):
                    next_obs[idx] = infos[idx]["terminal_observation"]
                    terminated[idx] = not infos[idx].get("TimeLimit.truncated", False)
            rewards64[:] = rewards
            td = update(
                next_obs, rewards64, terminated, dones, rulebase, learner, ws, alpha, settings, centres
            )
            if td < 0.0:  # the kernel refused a non-finite input before updating anything
                self._raise_non_finite(rewards64, next_obs)
            td_sum += td
            td_count += n_envs
            self._update_info_buffer(infos, dones)
            self._update_current_progress_remaining(self.num_timesteps, total_timesteps)
            if any_done:  # the finished envs' rows of new_obs are reset observations: check them too
                obs = np.ascontiguousarray(new_obs, dtype=np.float64)
                policy.check_observations(obs)
            else:
                obs = next_obs
            self._last_obs = new_obs  # type: ignore[assignment]

            np.logical_not(dones, out=reuse)
            # Specialising after every update (the paper's envisaged variant) among the rules it
            # updated, in the episode under way; a split changes the match sets: none is reused.
            if (
                grow_each_step
                and rulebase.counts[N_RULES] < self.max_rules
                and growth_due(self._growth, self._episode_num)
                and grow_now(rulebase, learner, self._growth, ws) > 0
            ):
                reuse[:] = False
            n_finished = int(np.count_nonzero(dones)) if any_done else 0
            # What SB3's collect_rollouts hands its callbacks each step (on_training_start gave them
            # learn's locals: self, total_timesteps, ...); a dict, not locals(), in this hot loop.
            callback.update_locals(
                {
                    "actions": env_actions,
                    "new_obs": new_obs,
                    "rewards": rewards,
                    "dones": dones,
                    "infos": infos,
                }
            )
            stop = not callback.on_step()
            if n_finished:
                for _ in range(n_finished):
                    self._episode_num += 1
                    if (
                        hierarchical
                        and not grow_each_step
                        and growth_due(self._growth, self._episode_num)
                        and self.specialise() > 0
                    ):
                        reuse[:] = False
                    if log_interval is not None and self._episode_num % log_interval == 0:
                        self._td_error = td_sum / max(td_count, 1)
                        td_sum, td_count = 0.0, 0
                        self.dump_logs()
            if stop:
                break

        callback.on_training_end()
        return self

    def _raise_non_finite(self, rewards: np.ndarray, next_obs: np.ndarray) -> None:
        """The error for the input update_batch refused (it checks the same before updating)."""
        if not np.isfinite(rewards).all():
            raise ValueError(
                f"HFQL received a non-finite reward {rewards.tolist()} from the environment; "
                f"fix the environment's reward or wrap it in VecCheckNan to find where it starts"
            )
        self.policy.check_observations(next_obs, what="observation returned by env.step()")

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
        self.logger.record("rollout/exploration_rate", self.exploration_rate)
        self.logger.record("train/td_error", getattr(self, "_td_error", 0.0))
        self.logger.record("train/n_rules", self.n_rules)
        self.logger.record("train/learning_rate", float(self.lr_schedule(self._current_progress_remaining)))
        self.logger.record("time/fps", fps)
        self.logger.record("time/time_elapsed", int(time_elapsed), exclude="tensorboard")
        self.logger.record("time/total_timesteps", self.num_timesteps, exclude="tensorboard")
        self.logger.dump(step=self.num_timesteps)

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        return ["policy"], []

    def save(
        self,
        path: str | pathlib.Path | io.BufferedIOBase,
        exclude: Iterable[str] | None = None,
        include: Iterable[str] | None = None,
    ) -> None:
        """SB3's ``save``; to a path it writes a temporary file in the same folder and renames it
        over ``path`` (``os.replace``), so an interrupted save leaves the previous file intact."""
        if not isinstance(path, (str, pathlib.Path)):
            super().save(path, exclude=exclude, include=include)
            return
        target = pathlib.Path(path)
        if target.suffix == "":  # as SB3's open_path: "model" -> "model.zip"
            target = pathlib.Path(f"{target}.zip")
        if target.is_dir():
            warnings.warn(f"Path '{target}' is a folder. Will save instead to {target}_2", stacklevel=2)
            target = pathlib.Path(f"{target}_2")
        target.parent.mkdir(parents=True, exist_ok=True)
        temporary = target.with_name(f".{target.name}.{uuid.uuid4().hex[:12]}.tmp")
        try:
            with open(temporary, "xb") as file:
                super().save(file, exclude=exclude, include=include)
                file.flush()
                os.fsync(file.fileno())
            os.replace(temporary, target)
        except BaseException:
            temporary.unlink(missing_ok=True)
            raise

    @classmethod
    def load(  # type: ignore[override]
        cls: type[SelfHFQL],
        path: str | pathlib.Path | io.BufferedIOBase,
        env: GymEnv | None = None,
        device: th.device | str = "auto",
        custom_objects: dict[str, Any] | None = None,
        print_system_info: bool = False,
        force_reset: bool = True,
        **kwargs,
    ) -> SelfHFQL:
        """SB3's ``load``, with a clear ValueError when ``path`` is not an HFQL model."""
        _check_hfql_file(path, custom_objects)
        try:
            return super().load(
                path,
                env=env,
                device=device,
                custom_objects=custom_objects,
                print_system_info=print_system_info,
                force_reset=force_reset,
                **kwargs,
            )
        except RuntimeError as error:  # torch's load_state_dict: the tensors do not fit the settings
            raise ValueError(
                f"{path!r} is a corrupted HFQL model: its saved rule base does not fit its saved "
                f"settings ({' '.join(line.strip() for line in str(error).splitlines()[:2])} ...)"
            ) from error

    def predict(
        self,
        observation: np.ndarray | dict[str, np.ndarray],
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        """The action(s) for an observation or a batch; ``deterministic=False`` explores as in training."""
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
    ):
        """The alive rules as a ``sb3_hfql.rules.RuleList`` (prints as text; ``.to_markdown()``)."""
        from sb3_hfql.rules import extract_rules

        return extract_rules(self, input_names, action_names, labels, sort_by, min_visits, top, label_style)

    def export(self, path: str | pathlib.Path) -> tuple[pathlib.Path, pathlib.Path]:
        """Write ``<path>.json`` + ``<path>.npz`` (no pickle); see ``sb3_hfql.export``."""
        from sb3_hfql.export import export_model

        return export_model(self, path)

    @classmethod
    def from_export(
        cls: type[SelfHFQL], path: str | pathlib.Path, env: GymEnv | None = None, verify_checksum: bool = True
    ) -> SelfHFQL:
        """Load a model written by ``export``, unpickling nothing; ValueError if it was tampered with."""
        from sb3_hfql.export import load_export

        return load_export(cls, path, env=env, verify_checksum=verify_checksum)

    @classmethod
    def from_rules(cls: type[SelfHFQL], env: GymEnv | str, spec: Any, **kwargs: Any) -> SelfHFQL:
        """A model whose initial q makes a hand-written rule base greedy; see ``sb3_hfql.export``."""
        from sb3_hfql.export import rules_from_spec

        return rules_from_spec(spec, env, cls=cls, **kwargs)


def _check_hfql_file(path: Any, custom_objects: dict[str, Any] | None) -> None:
    """Raise a ValueError naming ``path`` unless it is an SB3 zip holding an HFQL model."""
    position = path.tell() if isinstance(path, io.IOBase) else None
    try:
        data, params, _ = load_from_zip_file(path, custom_objects=custom_objects, device="cpu")
    except FileNotFoundError:
        raise
    except Exception as error:
        raise ValueError(
            f"{path!r} is not an HFQL model: it could not be read as a Stable-Baselines3 zip file ({error})"
        ) from error
    finally:
        if position is not None:
            path.seek(position)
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


__all__ = ["HFQL", "VARIANTS"]
