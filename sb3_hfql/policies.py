"""FuzzyQPolicy: a fuzzy rule base whose learned state is all in torch buffers.

Every array the kernels read or write (the rules' geometry and hierarchy, q, the variance
and convergence statistics, the random state) is a registered buffer, so ``policy.pth``
of an SB3 save holds the whole learned model, and the kernels update the tensors in place
through numpy views that share their memory.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.utils import get_device

from sb3_hfql.angles import angle_bounds, resolve_pairs, to_angles
from sb3_hfql.config import SEED_LIMIT, RuleBaseConfig, check_int
from sb3_hfql.learning.kernels import N_RULE_STATS, Learner, act_batch, make_workspace, seed_state
from sb3_hfql.rulebase.geometry import (
    N_NODES,
    N_RULES,
    RuleBase,
    RuleBaseLayout,
    check_memory,
    initial_arrays,
    tiling_offsets,
    validate_grid,
)
from sb3_hfql.rulebase.index import make_rulebase, rebuild_index
from sb3_hfql.rulebase.validate import AVERAGE_BUFFERS, RuleBaseError, validate_rule_base
from sb3_hfql.spaces import (
    action_centres_of,
    action_width,
    candidate_count,
    check_tabular_rows,
    observation_bounds_of,
    observation_inputs,
    tabular_values,
    tuple_observation_rows,
)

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
# What _bind makes from the buffers: numpy views (and the kernels' bundles and scratch built on them).
# A copy or an unpickled policy must not carry them over, or its kernels would write into arrays
# that no longer share memory with its tensors.
BOUND_VIEWS = ("rulebase", "learner", "_acting", "_predict_learner", "centres_np", "predict_workspace")


class FuzzyQPolicy(BasePolicy):
    """A fuzzy (or crisp) rule base with one q-value per rule and candidate action.

    HFQL builds it from :attr:`HFQL.rule_base_config <sb3_hfql.HFQL.rule_base_config>`, its own
    arguments; ``policy_kwargs`` cannot set the rule base. Built directly (tests, tools), it takes
    either a ``rule_base`` or the same fields as keyword arguments.

    :param observation_space: a 1-D Box, whose bounds (or ``observation_bounds``) are partitioned,
        or a tabular space (Discrete, MultiDiscrete, MultiBinary, a Tuple of them): one cell per value
    :param action_space: Discrete (each action is a candidate) or a 1-D Box
    :param rule_base: the rule base's settings (membership, grid, budget, candidates, bounds, q_init)
    :param seed: seed of the policy's own random stream (exploration inside the kernels)
    :param rule_base_fields: the fields of :class:`~sb3_hfql.config.RuleBaseConfig`, when
        ``rule_base`` is not given
    """

    # The registered buffers (nn.Module keeps them; declared here for type checkers).
    obs_low: th.Tensor
    obs_high: th.Tensor
    lattice_high: th.Tensor
    candidate_actions: th.Tensor
    counts: th.Tensor
    q: th.Tensor
    raw_scores: th.Tensor
    convergence: th.Tensor
    rule_stats: th.Tensor
    rng_state: th.Tensor
    predict_rng_state: th.Tensor
    q_average: th.Tensor  # these two only with q_average_steps (AVERAGE_BUFFERS)
    q_average_rows: th.Tensor

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        rule_base: RuleBaseConfig | None = None,
        seed: int = 0,
        **rule_base_fields: Any,
    ):
        super().__init__(observation_space, action_space, squash_output=False)
        if rule_base is None:
            rule_base = RuleBaseConfig(**rule_base_fields)
        elif rule_base_fields:
            raise ValueError(
                f"FuzzyQPolicy got a rule_base and also {sorted(rule_base_fields)}; give one or the other"
            )
        self.rule_base = rule_base
        self.seed = check_int("seed", seed, 0, SEED_LIMIT - 1)
        low, high = rule_base_bounds(observation_space, rule_base)
        self.angle_pairs = rule_base.angle_pairs  # read as angles before the kernels see a row
        self.observation_size = observation_inputs(observation_space)  # numbers per observation
        self.layout = checked_layout(low.shape[0], action_space, rule_base)
        self.discrete = isinstance(action_space, spaces.Discrete)
        # A Discrete, MultiDiscrete, MultiBinary or Tuple observation: one crisp cell per value.
        self.tabular = tabular_values(observation_space) is not None
        centres = action_centres_of(action_space, rule_base.action_centres)
        self.exploration_rate = 0.0

        capacity = self.layout.node_capacity
        n_actions = centres.shape[0]
        self.register_buffer("obs_low", th.as_tensor(low))
        self.register_buffer("obs_high", th.as_tensor(high))
        self.register_buffer("lattice_high", th.as_tensor(self.layout.lattice_high()))
        self.register_buffer("candidate_actions", th.as_tensor(centres))
        for name, array in initial_arrays(self.layout).items():
            self.register_buffer(name, th.as_tensor(array))
        self.register_buffer("q", th.full((capacity, n_actions), rule_base.q_init, dtype=th.float64))
        if rule_base.q_average_steps is not None:
            average, rows = AVERAGE_BUFFERS
            self.register_buffer(average, th.full_like(self.q, rule_base.q_init))
            self.register_buffer(rows, th.zeros(1, dtype=th.int64))
        self.register_buffer("raw_scores", th.zeros((capacity, n_actions, 3), dtype=th.float64))
        self.register_buffer("convergence", th.zeros((capacity, n_actions), dtype=th.float64))
        self.register_buffer("rule_stats", th.zeros((capacity, N_RULE_STATS), dtype=th.float64))
        # splitmix64 states stored as int64 (torch has no full uint64 support); numpy views them.
        self.register_buffer("rng_state", th.as_tensor(seed_state(self.seed).view(np.int64)))
        self.register_buffer("predict_rng_state", th.as_tensor(seed_state(self.seed + 1).view(np.int64)))
        self._bind()

    # -- the settings it was built from ---------------------------------------------------------
    @property
    def membership(self) -> str:
        return self.layout.membership

    @property
    def grid(self) -> tuple[int, ...]:
        """The initial sets per input actually built."""
        return self.layout.grid

    @property
    def max_rules(self) -> int | None:
        return self.layout.max_rules

    @property
    def q_init(self) -> float:
        return self.rule_base.q_init

    # -- numpy views shared with the kernels --------------------------------------------------
    def _bind(self) -> None:
        """(Re)create the numpy views of the buffers; needed after anything replaces a tensor."""
        arrays = {name: getattr(self, name).numpy() for name in RULEBASE_BUFFERS}
        self.rulebase: RuleBase = make_rulebase(
            self.layout.kind,
            self.obs_low.numpy(),
            self.obs_high.numpy(),
            self.lattice_high.numpy(),
            arrays,
            tiling_offsets(self.layout),
        )
        self.learner = Learner(
            self.q.numpy(),
            self.raw_scores.numpy(),
            self.convergence.numpy(),
            self.rule_stats.numpy(),
            self.rng_state.numpy().view(np.uint64),
        )
        # What the greedy policy reads: q, or its moving average (q_average_steps).
        self._acting = self.learner
        if self.averages_q:
            self._acting = self.learner._replace(q=self.q_average.numpy())
        self._predict_learner = self._acting._replace(rng=self.predict_rng_state.numpy().view(np.uint64))
        self.centres_np = self.candidate_actions.numpy()
        self.predict_workspace = make_workspace(
            1,
            self.layout.n_dims,
            self.layout.node_capacity,
            self.layout.child_capacity,
            self.centres_np.shape[0],
            traces=False,
        )

    def __getstate__(self) -> dict[str, Any]:
        """The module's state without the numpy views (``copy.deepcopy`` and pickle use it)."""
        state = dict(super().__getstate__())
        for name in BOUND_VIEWS:
            state.pop(name, None)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        """After ``copy.deepcopy`` or unpickling: the views are made again over the new tensors."""
        super().__setstate__(state)
        self.__dict__.setdefault("angle_pairs", ())  # a policy pickled before angle_inputs existed
        self.__dict__.setdefault("observation_size", observation_inputs(self.observation_space))
        self._bind()

    def copy_trained(self, arrays: dict[str, np.ndarray]) -> None:
        """Copy the TRAINED_BUFFERS of another learner with this layout into this policy, in place."""
        with th.no_grad():
            for name in TRAINED_BUFFERS:
                getattr(self, name).copy_(th.as_tensor(arrays[name]))
        rebuild_index(self.rulebase)  # the cell-to-candidates index follows the new geometry

    def numpy_state(self) -> dict[str, np.ndarray]:
        """Every buffer as a numpy view (shared memory)."""
        return {name: tensor.numpy() for name, tensor in self.state_dict().items()}

    def checked_state(self, state_dict: Any, strict: bool = True) -> dict[str, np.ndarray]:
        """The arrays ``state_dict`` would load (merged over this policy's own unless ``strict``),
        proven by :func:`~sb3_hfql.rulebase.validate.validate_rule_base`; a ValueError otherwise."""
        own = self.numpy_state()
        if not isinstance(state_dict, dict):
            raise RuleBaseError(
                f"a FuzzyQPolicy state must be a dict of tensors, got {type(state_dict).__name__}"
            )
        arrays = {} if strict else dict(own)
        for name, value in state_dict.items():
            if strict or name in own:  # torch ignores unknown keys when not strict
                arrays[name] = _as_array(name, value)
        validate_rule_base(arrays, own, self.layout)
        return arrays

    def check_rule_base(self) -> None:
        """Validate this policy's own buffers (after code outside the kernels wrote into them)."""
        own = self.numpy_state()
        validate_rule_base(own, own, self.layout)

    def load_state_dict(self, state_dict, strict: bool = True, assign: bool = False):
        """torch's ``load_state_dict``, after the rule base it carries is validated: nothing is
        copied into the buffers unless every property the kernels rely on holds."""
        arrays = self.checked_state(state_dict, strict)
        tensors = {name: th.from_numpy(np.array(a) if assign else a) for name, a in arrays.items()}
        result = super().load_state_dict(tensors, strict=strict, assign=assign)
        self._bind()
        return result

    def _apply(self, fn, recurse: bool = True):
        module = super()._apply(fn, recurse)
        if hasattr(self, "q"):
            if self.q.device.type != "cpu":
                raise ValueError(
                    "FuzzyQPolicy keeps its rule base on the CPU, where the numba kernels run; "
                    "use device='cpu' (the default)"
                )
            self._bind()
        return module

    # -- the q the greedy policy reads (q_average_steps) ----------------------------------------
    @property
    def averages_q(self) -> bool:
        """Whether the greedy policy reads a moving average of q (``q_average_steps``) instead of q."""
        return self.rule_base.q_average_steps is not None

    def acting_learner(self) -> Learner:
        """The learner whose q ``predict``, the rules, the plots and the exports read: the policy's
        own, or (``q_average_steps``) the same with the moving average in q's place."""
        if self.averages_q:
            self._sync_average_rows()
        return self._acting

    def _sync_average_rows(self) -> int:
        """Rows of q_average added since it was last moved (the grid's at the start, a split's
        children since) start from their q; returns the node rows in use."""
        n_nodes = int(self.counts[N_NODES])
        rows = self.q_average_rows.numpy()
        if rows[0] < n_nodes:
            self._acting.q[rows[0] : n_nodes] = self.learner.q[rows[0] : n_nodes]
            rows[0] = n_nodes
        return n_nodes

    def average_q(self, env_steps: int) -> None:
        """Move the moving average towards q by ``env_steps`` env steps' worth (after an update)."""
        n_nodes = self._sync_average_rows()
        steps = self.rule_base.q_average_steps
        assert steps is not None, "average_q runs only when q_average_steps is set"
        rate = 1.0 - (1.0 - 1.0 / steps) ** env_steps
        average = self._acting.q[:n_nodes]
        average += rate * (self.learner.q[:n_nodes] - average)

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
            rule_base=self.rule_base,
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
        obs = np.ascontiguousarray(observations, dtype=np.float64).reshape(-1, self.observation_size)
        self.check_observations(obs)
        if self.tabular:
            check_tabular_rows(self.observation_space, obs)
        obs = to_angles(obs, self.angle_pairs)
        if self.averages_q:
            self._sync_average_rows()
        width = 1 if self.discrete else self.centres_np.shape[1]
        actions = np.zeros((obs.shape[0], width))
        # The training kernel, on the predict workspace's one slot: no visit-count exploration
        # (predict explores at epsilon only) and no match set to reuse.
        act_batch(
            obs,
            self.rulebase,
            self._predict_learner,
            self.predict_workspace,
            float(epsilon),
            0.0,
            self.centres_np,
            self.discrete,
            np.zeros(obs.shape[0], dtype=np.bool_),
            True,
            actions,
        )
        if self.discrete:
            return actions[:, 0].astype(np.int64)
        return actions

    def obs_to_tensor(self, observation):
        """SB3's conversion, after a ValueError for a dict or for values that are not real numbers."""
        if isinstance(self.observation_space, spaces.Tuple):  # SB3 cannot batch a Tuple: read it here
            rows, vectorized = tuple_observation_rows(self.observation_space, observation)
            return th.as_tensor(rows), vectorized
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
            actions = actions.astype(self.action_space.dtype)
        return th.as_tensor(actions)


def rule_base_bounds(
    observation_space: spaces.Space, rule_base: RuleBaseConfig
) -> tuple[np.ndarray, np.ndarray]:
    """The box the rule base of ``rule_base`` partitions over ``observation_space``: the space's
    bounds (or the given ``observation_bounds``), with each angle pair's two inputs replaced by its
    angle's [-pi, pi]; a ValueError for pairs that are not inputs of a 1-D Box."""
    low, high = observation_bounds_of(observation_space, rule_base.observation_bounds)
    if not rule_base.angle_pairs:
        return low, high
    pairs = resolve_pairs(rule_base.angle_pairs, observation_space, "angle_pairs")
    return angle_bounds(low, high, pairs)


def checked_layout(n_dims: int, action_space: spaces.Space, rule_base: RuleBaseConfig) -> RuleBaseLayout:
    """The layout of the rule base ``rule_base`` builds over ``n_dims`` inputs, after its grid is
    checked and its arrays are proven to fit the memory cap (a ValueError naming grid/max_rules).
    It needs no bounds: HFQL checks it before a warm-up measures them."""
    layout = RuleBaseLayout(
        rule_base.membership, rule_base.grid_for(n_dims), rule_base.max_rules, rule_base.tilings
    )
    validate_grid(layout.membership, layout.grid, layout.max_rules, layout.tilings)
    check_memory(layout, candidate_count(action_space, rule_base.action_centres), action_width(action_space))
    return layout


def kernel_device(device: th.device | str, stacklevel: int = 3) -> str:
    """The device HFQL runs on for a requested ``device``: always ``"cpu"``, where the numba kernels
    run. A request for another device (``"cuda"``, ``"cuda:0"``, or ``"auto"`` where SB3's
    ``get_device`` finds CUDA) gets one warning that the CPU is used instead; a string that is no
    torch device raises a ValueError."""
    try:
        requested = get_device("auto") if device == "auto" else th.device(device)
    except (RuntimeError, TypeError, ValueError) as error:
        raise ValueError(
            f"device={device!r} is not a torch device ({error}); HFQL runs on the CPU: use device='cpu'"
        ) from None
    if requested.type != "cpu":
        warnings.warn(
            f"HFQL runs its rule base with numba on the CPU; device={str(device)!r} is not used, the "
            f"CPU is (pass device='cpu' to silence this)",
            stacklevel=stacklevel,
        )
    return "cpu"


def _as_array(name: str, value: Any) -> np.ndarray:
    """A state-dict entry as a numpy array (a CPU view where possible), or a RuleBaseError."""
    if not isinstance(value, th.Tensor):
        raise RuleBaseError(f"buffer {name!r} must be a tensor, got {type(value).__name__}")
    try:
        return value.detach().cpu().contiguous().numpy()
    except (TypeError, RuntimeError) as error:
        raise RuleBaseError(
            f"buffer {name!r} ({value.dtype}, {value.layout}) cannot be read as an array: {error}"
        ) from None


FuzzyPolicy = FuzzyQPolicy
