"""One step of ``HFQL.learn``: act, step the VecEnv, update the rule base (what SB3's
``collect_rollouts`` and ``train`` are for its off-policy algorithms, for an online learner).

:class:`RolloutSteps` is a base of :class:`~sb3_hfql.HFQL`: its methods read the model's policy,
kernel settings and counters. ``HFQL.learn`` is the loop that calls them.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np
from stable_baselines3.common.vec_env import VecEnv

from sb3_hfql.angles import CIRCLE_TOLERANCE, off_circle, to_angles
from sb3_hfql.config import CLIPPED_CHECK_STEPS, CLIPPED_WARNING_SHARE, DETECT_ANGLES
from sb3_hfql.learning.expansion import specialise_matched
from sb3_hfql.learning.kernels import act_batch, compiled, update_batch
from sb3_hfql.rulebase.geometry import N_RULES
from sb3_hfql.spaces import observation_rows


class Step(NamedTuple):
    """One env step of every env of the VecEnv, as ``learn`` hands it on."""

    actions: np.ndarray
    new_obs: np.ndarray  # what the VecEnv returned: reset observations where an episode ended
    rewards: np.ndarray
    dones: np.ndarray
    infos: list[dict]
    next_obs: np.ndarray  # float64: the observation each transition ends in (terminal ones included)
    n_finished: int

    def callback_locals(self, rollout: Rollout) -> dict[str, Any]:
        return {
            "n_steps": rollout.steps,
            "num_collected_steps": rollout.steps,
            "num_collected_episodes": rollout.episodes,
            "actions": self.actions,
            "new_obs": self.new_obs,
            "rewards": self.rewards,
            "dones": self.dones,
            "infos": self.infos,
        }


@dataclass
class Rollout:
    """What one ``learn`` call keeps between steps: the VecEnv, buffers and compiled kernels."""

    env: VecEnv
    workspace: Any
    obs: np.ndarray  # float64 observations the next actions are chosen for
    actions: np.ndarray
    reuse: np.ndarray  # per env: the next action may reuse the update's match set
    terminated: np.ndarray
    rewards: np.ndarray
    act: Callable  # act_batch's compiled overload for these buffers
    update: Callable  # update_batch's
    grow: Callable | None = None  # specialise_matched's, for split_timing="step"
    clipped: np.ndarray = field(default_factory=lambda: np.zeros(1, dtype=np.int64))  # update_batch counts
    td_sum: float = 0.0  # since the last log dump
    td_count: int = 0
    transitions: int = 0  # in this learn call
    steps: int = 0  # VecEnv steps in this learn call
    episodes: int = 0  # episodes finished in this learn call
    window_start: int = 0  # transitions when the current clipping window began


class RolloutSteps:
    """The steps of ``HFQL.learn`` (a base of HFQL; the attributes below are the model's)."""

    env: VecEnv | None
    policy: Any
    num_timesteps: int
    observation_bounds: Any
    measured_observation_bounds: Any
    _last_obs: Any
    _kernel_settings: Any
    _growth: Any
    _episode_num: int
    _n_updates: int
    _clipped_fraction: float
    _clipping_warned: bool
    _angles_warned: bool
    angle_inputs: Any
    split_timing: str
    observation_space: Any
    _tabular: bool

    @property
    def hierarchical(self) -> bool:  # HFQL's: the rule base grows
        raise NotImplementedError

    def _replay_buffer(self) -> Any:  # HFQL's: the experience replay ring (None when off)
        raise NotImplementedError

    def _workspace_for(self, n_envs: int) -> Any:  # HFQL's: the kernels' scratch arrays
        raise NotImplementedError

    def _observation_rows(self, observations: Any) -> np.ndarray:
        """A VecEnv's observations as the float64 rows (n_envs, inputs) the kernels read (a copy)."""
        if not self._tabular:  # (cos, sin) pairs read as angles where angle_inputs asks for it
            rows = np.array(observations, dtype=np.float64, order="C")
            if not self.policy.angle_pairs:
                return rows
            rows = rows.reshape(-1, self.policy.observation_size)
            if self.angle_inputs == DETECT_ANGLES and not self._angles_warned:
                self._check_detected_angles(rows)
            return to_angles(rows, self.policy.angle_pairs)
        if isinstance(observations, tuple):  # a Tuple space's components
            return observation_rows(self.observation_space, observations)
        return np.array(observations, dtype=np.float64, order="C").reshape(-1, self.policy.layout.n_dims)

    def _start_rollout(self) -> Rollout:
        """The buffers and compiled kernels of one ``learn`` call, for the VecEnv as it is now."""
        assert self.env is not None
        env: VecEnv = self.env
        policy = self.policy
        n_envs = env.num_envs
        obs = self._observation_rows(self._last_obs)
        policy.check_observations(obs)
        width = 1 if policy.discrete else policy.centres_np.shape[1]
        workspace = self._workspace_for(n_envs)
        actions = np.zeros((n_envs, width))
        reuse = np.zeros(n_envs, dtype=np.bool_)
        terminated = np.zeros(n_envs, dtype=np.bool_)
        rewards = np.zeros(n_envs)
        kernel_args = policy.rulebase, policy.learner, workspace
        return Rollout(
            env=env,
            workspace=workspace,
            obs=obs,
            actions=actions,
            reuse=reuse,
            terminated=terminated,
            rewards=rewards,
            act=compiled(
                act_batch,
                obs,
                *kernel_args,
                0.0,
                0.0,
                policy.centres_np,
                policy.discrete,
                reuse,
                False,
                actions,
            ),
            update=compiled(
                update_batch,
                obs,
                actions,
                obs,
                rewards,
                terminated,
                terminated,
                *kernel_args,
                0.0,
                self._kernel_settings,
                policy.centres_np,
                np.zeros(1, dtype=np.int64),
                self._replay_buffer(),
            ),
            # split_timing="step": specialise among the rules each update touched, in the episode
            grow=(
                compiled(specialise_matched, *kernel_args[:2], self._growth, workspace)
                if self.hierarchical and self.split_timing == "step"
                else None
            ),
        )

    def _collect_step(self, rollout: Rollout, epsilon: float) -> Step:
        """Act on ``rollout.obs`` (eq. 3 or the best blended candidate) and step the envs once."""
        policy = self.policy
        rollout.act(
            rollout.obs,
            policy.rulebase,
            policy.learner,
            rollout.workspace,
            epsilon,
            self._kernel_settings.exploration_visits,
            policy.centres_np,
            policy.discrete,
            rollout.reuse,
            False,
            rollout.actions,
        )
        actions = rollout.actions
        env_actions = actions[:, 0].astype(np.int64) if policy.discrete else actions.copy()
        new_obs, rewards, dones, infos = rollout.env.step(env_actions)
        self.num_timesteps += rollout.env.num_envs
        dones = np.asarray(dones, dtype=np.bool_)
        # The observation each transition ends in: on episode ends, the true last one, not the reset.
        next_obs = self._observation_rows(new_obs)
        rollout.terminated[:] = False
        n_finished = int(np.count_nonzero(dones))
        if n_finished:
            for idx in np.flatnonzero(dones):
                next_obs[idx] = self._observation_rows(infos[idx]["terminal_observation"]).ravel()
                rollout.terminated[idx] = not infos[idx].get("TimeLimit.truncated", False)
        rollout.rewards[:] = rewards
        return Step(env_actions, new_obs, rewards, dones, infos, next_obs, n_finished)  # type: ignore[arg-type]

    def _train_step(self, rollout: Rollout, step: Step, alpha: float) -> None:
        """Update the rule base on the step's transitions (eq. 4-7, 9), then move to the next observations."""
        policy = self.policy
        td = rollout.update(
            rollout.obs,
            rollout.actions,
            step.next_obs,
            rollout.rewards,
            rollout.terminated,
            step.dones,
            policy.rulebase,
            policy.learner,
            rollout.workspace,
            alpha,
            self._kernel_settings,
            policy.centres_np,
            rollout.clipped,
            self._replay_buffer(),
        )
        if td < 0.0:  # the kernel refused a non-finite input before updating anything
            self._raise_non_finite(rollout.rewards, step.next_obs)
        rollout.td_sum += td
        rollout.td_count += rollout.env.num_envs
        rollout.transitions += rollout.env.num_envs
        rollout.steps += 1
        rollout.episodes += step.n_finished
        self._n_updates += rollout.env.num_envs
        if rollout.transitions - rollout.window_start >= CLIPPED_CHECK_STEPS:
            self._check_clipping(rollout)
        if step.n_finished:  # the finished envs' rows of new_obs are reset observations: check them too
            rollout.obs = self._observation_rows(step.new_obs)
            policy.check_observations(rollout.obs)
        else:
            rollout.obs = step.next_obs
        self._last_obs = step.new_obs
        # Where an episode goes on and the rule base did not change, the next observation's match
        # set (found by the update) is the next action's: act_batch reuses it.
        np.logical_not(step.dones, out=rollout.reuse)
        # split_timing="step" (the paper's envisaged variant): a split changes the match sets, so
        # none is reused. The budget is checked here: passing the rule base to a call costs more.
        if (
            rollout.grow is not None
            and policy.rulebase.counts[N_RULES] < self._growth.max_rules
            and self._episode_num % self._growth.interval == 0
            and rollout.grow(policy.rulebase, policy.learner, self._growth, rollout.workspace) > 0
        ):
            rollout.reuse[:] = False
        if policy.averages_q:  # q_average_steps: what the greedy policy reads follows q
            policy.average_q(rollout.env.num_envs)

    def _check_clipping(self, rollout: Rollout) -> None:
        """The share of the window's observations outside the bounds: logged, and warned about once."""
        share = float(rollout.clipped[0]) / max(rollout.transitions - rollout.window_start, 1)
        rollout.clipped[0] = 0
        rollout.window_start = rollout.transitions
        self._clipped_fraction = share
        # Bounds the user gave may clip on purpose (RobotNav saturates its range sensors): warn only
        # about the ones HFQL chose (the space's, or measured), as with a VecNormalize env.
        chosen = self.observation_bounds is None or self.measured_observation_bounds is not None
        if share >= CLIPPED_WARNING_SHARE and chosen and not self._clipping_warned:
            self._clipping_warned = True
            low, high = self.policy.obs_low.tolist(), self.policy.obs_high.tolist()
            warnings.warn(
                f"HFQL: {100 * share:.0f} % of the last {CLIPPED_CHECK_STEPS:,} observations fell outside "
                f"the rule base's bounds (low={low}, high={high}) and were clipped onto its edge rules. "
                f"Pass observation_bounds=(low, high) with the ranges the inputs really take (an infinite "
                f"entry is measured from random steps, which can miss where a trained controller goes), "
                f"or observation_bounds='auto' (it measures the range, and takes [-clip_obs, clip_obs] "
                f"for a VecNormalize env, whose space keeps the raw bounds).",
                stacklevel=4,  # the user's learn() call
            )

    def _check_detected_angles(self, rows: np.ndarray) -> None:
        """Warn once when a pair that ``angle_inputs="detect"`` read as an angle leaves the unit circle
        (the angle then drops what the pair says beyond its direction)."""
        deviation = off_circle(rows, self.policy.angle_pairs)
        if deviation > CIRCLE_TOLERANCE:
            self._angles_warned = True
            warnings.warn(
                f"HFQL: the inputs {[list(pair) for pair in self.policy.angle_pairs]}, read as angles "
                f"atan2(sin, cos) because the first observations lay on the unit circle "
                f"(angle_inputs='detect'), left it (|cos^2 + sin^2 - 1| = {deviation:.3g}); the angle "
                f"keeps only their direction. Pass angle_inputs=None to read every input as it is.",
                stacklevel=5,  # the user's learn() call
            )

    def _raise_non_finite(self, rewards: np.ndarray, next_obs: np.ndarray) -> None:
        """The error for the input update_batch refused (it checks the same before updating)."""
        if not np.isfinite(rewards).all():
            raise ValueError(
                f"HFQL received a non-finite reward {rewards.tolist()} from the environment; "
                f"fix the environment's reward or wrap it in VecCheckNan to find where it starts"
            )
        self.policy.check_observations(next_obs, what="observation returned by env.step()")
