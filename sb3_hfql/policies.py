"""FuzzyQPolicy: a fuzzy rule base whose learned state is all in torch buffers.

Every array the kernels read or write (the rules' geometry and hierarchy, q, the variance
and convergence statistics, the random state) is a registered buffer, so ``policy.pth``
of an SB3 save holds the whole learned model, and the kernels update the tensors in place
through numpy views that share their memory.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import BasePolicy

from sb3_hfql.kernels import N_RULE_STATS, Learner, greedy_batch, make_workspace, seed_state
from sb3_hfql.rulebase.geometry import (
    N_RULES,
    RuleBase,
    RuleBaseLayout,
    initial_arrays,
    make_rulebase,
    validate_grid,
)
from sb3_hfql.rulebase.index import rebuild_index
from sb3_hfql.spaces_check import action_centres_of, observation_bounds_of

RULEBASE_BUFFERS = (
    "root_shape",
    "root_strides",
    "centre",
    "width",
    "weight",
    "alive",
    "child_start",
    "child_count",
    "child_index",
    "counts",
)
LEARNER_BUFFERS = ("q", "raw_scores", "convergence", "rule_stats", "rng_state")
# The buffers that training changes (the root grid's shape and strides never do).
TRAINED_BUFFERS = RULEBASE_BUFFERS[2:] + LEARNER_BUFFERS


class FuzzyQPolicy(BasePolicy):
    """A fuzzy (or crisp) rule base with one q-value per rule and candidate action.

    :param observation_space: a 1-D Box; its bounds (or ``observation_bounds``) are partitioned
    :param action_space: Discrete (each action is a candidate) or a 1-D Box
    :param membership: ``"triangular"`` fuzzy sets (FQL, HFQL) or ``"crisp"`` cells (QL, HQL)
    :param grid: initial partitions per observation dimension (an int for all, or one per dimension)
    :param max_rules: rule budget of a hierarchical rule base; ``None`` keeps the grid uniform
    :param action_centres: Box only: candidates per action dimension (a count, or explicit values)
    :param observation_bounds: ``(low, high)`` overriding the observation space's bounds (required
        where those are infinite)
    :param q_init: initial value of every q[i, j] (optimistic values drive exploration)
    :param seed: seed of the policy's own random stream (exploration inside the kernels)
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        membership: str = "triangular",
        grid: int | Sequence[int] = 7,
        max_rules: int | None = None,
        action_centres: int | Sequence | None = None,
        observation_bounds: tuple | None = None,
        q_init: float = 0.0,
        seed: int = 0,
    ):
        super().__init__(observation_space, action_space, squash_output=False)
        low, high = observation_bounds_of(observation_space, observation_bounds)
        n_dims = low.shape[0]
        grid_tuple = (int(grid),) * n_dims if np.isscalar(grid) else tuple(int(g) for g in grid)  # type: ignore[arg-type]
        if len(grid_tuple) != n_dims:
            raise ValueError(
                f"grid has {len(grid_tuple)} entries but the observation has {n_dims} dimensions; "
                f"give one int for all dimensions or one per dimension"
            )
        validate_grid(membership, grid_tuple, max_rules)
        if not np.isfinite(q_init):
            raise ValueError(f"q_init must be a finite number, got {q_init!r}")
        self.membership = membership
        self.grid = grid_tuple
        self.max_rules = max_rules
        self.action_centres = action_centres
        self.observation_bounds = observation_bounds
        self.q_init = float(q_init)
        self.seed = int(seed)
        self.layout = RuleBaseLayout(membership, grid_tuple, max_rules)
        self.discrete = isinstance(action_space, spaces.Discrete)
        centres = action_centres_of(action_space, action_centres)
        self.exploration_rate = 0.0

        capacity = self.layout.node_capacity
        n_actions = centres.shape[0]
        self.register_buffer("obs_low", th.as_tensor(low))
        self.register_buffer("obs_high", th.as_tensor(high))
        self.register_buffer("lattice_high", th.as_tensor(self.layout.lattice_high()))
        self.register_buffer("candidate_actions", th.as_tensor(centres))
        for name, array in initial_arrays(self.layout).items():
            self.register_buffer(name, th.as_tensor(array))
        self.register_buffer("q", th.full((capacity, n_actions), self.q_init, dtype=th.float64))
        self.register_buffer("raw_scores", th.zeros((capacity, n_actions, 3), dtype=th.float64))
        self.register_buffer("convergence", th.zeros((capacity, n_actions), dtype=th.float64))
        self.register_buffer("rule_stats", th.zeros((capacity, N_RULE_STATS), dtype=th.float64))
        # splitmix64 states stored as int64 (torch has no full uint64 support); numpy views them.
        self.register_buffer("rng_state", th.as_tensor(seed_state(self.seed).view(np.int64)))
        self.register_buffer("predict_rng_state", th.as_tensor(seed_state(self.seed + 1).view(np.int64)))
        self._bind()

    # -- numpy views shared with the kernels --------------------------------------------------
    def _bind(self) -> None:
        """(Re)create the numpy views of the buffers; needed after anything replaces a tensor."""
        arrays = {name: getattr(self, name).numpy() for name in RULEBASE_BUFFERS}
        self.rulebase: RuleBase = make_rulebase(
            self.layout.kind, self.obs_low.numpy(), self.obs_high.numpy(), self.lattice_high.numpy(), arrays
        )
        self.learner = Learner(
            self.q.numpy(),
            self.raw_scores.numpy(),
            self.convergence.numpy(),
            self.rule_stats.numpy(),
            self.rng_state.numpy().view(np.uint64),
        )
        self._predict_learner = self.learner._replace(rng=self.predict_rng_state.numpy().view(np.uint64))
        self.centres_np = self.candidate_actions.numpy()
        self._predict_ws = make_workspace(
            1,
            self.layout.n_dims,
            self.layout.node_capacity,
            self.layout.child_capacity,
            self.centres_np.shape[0],
            traces=False,
        )

    def copy_trained(self, arrays: dict[str, np.ndarray]) -> None:
        """Copy the TRAINED_BUFFERS of another learner with this layout into this policy, in place."""
        with th.no_grad():
            for name in TRAINED_BUFFERS:
                getattr(self, name).copy_(th.as_tensor(arrays[name]))
        rebuild_index(self.rulebase)  # the cell-to-candidates index follows the new geometry

    def load_state_dict(self, state_dict, strict: bool = True, assign: bool = False):  # type: ignore[override]
        result = super().load_state_dict(state_dict, strict=strict, assign=assign)
        self._bind()
        return result

    def _apply(self, fn, recurse: bool = True):  # type: ignore[override]
        module = super()._apply(fn, recurse)
        if hasattr(self, "q"):
            if self.q.device.type != "cpu":
                raise ValueError(
                    "FuzzyQPolicy keeps its rule base on the CPU, where the numba kernels run; "
                    "use device='cpu' (the default)"
                )
            self._bind()
        return module

    # -- what the rule base holds --------------------------------------------------------------
    @property
    def n_rules(self) -> int:
        return int(self.counts[N_RULES])

    @property
    def n_actions(self) -> int:
        return int(self.centres_np.shape[0])

    def _get_constructor_parameters(self) -> dict[str, Any]:
        return dict(
            observation_space=self.observation_space,
            action_space=self.action_space,
            membership=self.membership,
            grid=self.grid,
            max_rules=self.max_rules,
            action_centres=self.action_centres,
            observation_bounds=self.observation_bounds,
            q_init=self.q_init,
            seed=self.seed,
        )

    # -- acting ---------------------------------------------------------------------------------
    def check_observations(self, observations: np.ndarray, what: str = "observation") -> None:
        """Raise a ValueError naming the first non-finite observation (NaN or infinity)."""
        if not np.isfinite(observations).all():
            row = int(np.flatnonzero(~np.isfinite(observations).all(axis=-1))[0])
            raise ValueError(
                f"HFQL received a non-finite {what} (NaN or infinity) at index {row}: "
                f"{observations[row].tolist()}. The environment produced it; fix the environment, or "
                f"wrap it in stable_baselines3.common.vec_env.VecCheckNan to find where it starts."
            )

    def act(self, observations: np.ndarray, epsilon: float) -> np.ndarray:
        """Actions for a batch (n, obs_dim) of observations, exploring with rate epsilon."""
        obs = np.ascontiguousarray(observations, dtype=np.float64).reshape(-1, self.layout.n_dims)
        self.check_observations(obs)
        width = 1 if self.discrete else self.centres_np.shape[1]
        actions = np.zeros((obs.shape[0], width))
        greedy_batch(
            obs,
            self.rulebase,
            self._predict_learner,
            self._predict_ws,
            float(epsilon),
            self.centres_np,
            self.discrete,
            actions,
        )
        if self.discrete:
            return actions[:, 0].astype(np.int64)
        return actions

    def obs_to_tensor(self, observation):  # type: ignore[override]
        """SB3's conversion, after a ValueError for a dict or for values that are not real numbers."""
        if isinstance(observation, dict):
            raise ValueError(
                f"HFQL's observation space is {self.observation_space}, but predict() got a dict "
                f"(keys {sorted(map(str, observation))}); pass the flat array the (wrapped) env returns"
            )
        if not isinstance(observation, th.Tensor):
            try:
                array = np.asarray(observation)
            except ValueError as error:  # ragged nested lists
                raise ValueError(f"HFQL could not read the observation as an array: {error}") from None
            if array.dtype.kind not in "biuf":
                raise ValueError(
                    f"HFQL observations must be real numbers (bool, int or float), got an array of "
                    f"dtype {array.dtype}: {observation!r}"[:500]
                )
            observation = array
        return super().obs_to_tensor(observation)

    def forward(self, obs: th.Tensor, deterministic: bool = True) -> th.Tensor:
        return self._predict(obs, deterministic=deterministic)

    def _predict(self, observation: th.Tensor, deterministic: bool = True) -> th.Tensor:  # type: ignore[override]
        epsilon = 0.0 if deterministic else self.exploration_rate
        actions = self.act(observation.cpu().numpy(), epsilon)
        if not self.discrete:  # the Box's dtype (float32 usually), as SB3's other policies return
            actions = actions.astype(self.action_space.dtype)  # type: ignore[arg-type]
        return th.as_tensor(actions)


FuzzyPolicy = FuzzyQPolicy
