"""Compile HFQL's numba kernels now, into numba's cache, instead of during a first model.

numba compiles each kernel the first time it runs and caches the machine code (``cache=True``:
in ``__pycache__`` beside the installed sources, or under ``NUMBA_CACHE_DIR``). A fresh install
therefore spends its first minute or two compiling (``benchmarks/first_use.py``). Run
``sb3-hfql compile`` once where the package is installed (a container image's build step, a CI
job before its tests) and every later process loads the compiled kernels instead.

:func:`precompile` trains tiny models that reach every kernel with the argument types HFQL
uses: Box and Discrete actions, a tabular (Discrete) observation, a grown rule base with
eligibility traces, ``predict``, and, unless ``engine=False``, the batched engine of
``benchmarks/paper_table1.py`` (:mod:`sb3_hfql.batched`). Warnings of the tiny runs are
silenced; what they learn is thrown away.
"""

from __future__ import annotations

import time
import warnings
from typing import Any

from numba.core import event

# Each workload: (env id, HFQL arguments). Steps are few: only the first call of each kernel
# costs anything, and every growth setting below splits within them.
_EAGER = dict(split_maturity=False, split_margin=0.0, min_samples=2)
SB3_WORKLOADS: tuple[tuple[str, int, dict[str, Any]], ...] = (
    ("MountainCarContinuous-v0", 1, {}),  # Box actions, a uniform fuzzy grid (the README's example)
    ("CartPole-v1", 1, {}),  # Discrete actions over a crisp grid
    ("FrozenLake-v1", 1, {}),  # a Discrete observation: the tabular path
    ("sb3_hfql/PaperMountainCar-v0", 2, dict(variant="HFQL", max_rules=12, trace_lambda=0.5, **_EAGER)),
    ("sb3_hfql/PaperMountainCar-v0", 1, dict(variant="HQL", max_rules=12, replay_buffer_size=64, **_EAGER)),
)
STEPS = 400


class _Counter(event.Listener):
    """Counts the compilations of sb3_hfql's own kernels (cache hits fire no event)."""

    def __init__(self) -> None:
        self.compiled = 0
        self._depth = 0

    def on_start(self, event: event.Event) -> None:
        self._depth += 1

    def on_end(self, event: event.Event) -> None:
        self._depth -= 1
        dispatcher = (event.data or {}).get("dispatcher")
        module = getattr(getattr(dispatcher, "py_func", None), "__module__", "") or ""
        if self._depth == 0 and module.startswith("sb3_hfql."):
            self.compiled += 1


def precompile(engine: bool = True) -> dict[str, float]:
    """Run every kernel once so that numba compiles and caches it.

    :param engine: also compile the batched engine (:func:`sb3_hfql.batched.run_batch`)
    :return: ``{"kernels compiled": n, "cpu seconds": s, "seconds": wall}``; a second call in
        a fresh process, with the cache in place, compiles 0 kernels
    """
    import numpy as np
    from stable_baselines3.common.env_util import make_vec_env

    from sb3_hfql import HFQL

    counter = _Counter()
    event.register("numba:compile", counter)
    start_wall, start_cpu = time.perf_counter(), time.process_time()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            for env_id, n_envs, kwargs in SB3_WORKLOADS:
                env = make_vec_env(env_id, n_envs=n_envs, seed=0)
                model = HFQL(env, seed=0, **kwargs).learn(STEPS)
                observations = env.reset()
                assert isinstance(observations, np.ndarray)  # these envs' spaces are Box or Discrete
                model.predict(observations, deterministic=True)
                model.predict(observations, deterministic=False)
                env.close()
            if engine:
                from sb3_hfql.batched import random_starts, run_batch, test_grid

                starts = random_starts(np.random.default_rng(0), 2)[None]
                run_batch(
                    dict(membership="triangular", grid=2, max_rules=12, **_EAGER),
                    starts,
                    np.array([0]),
                    0.1,
                    test_grid(2),
                    test_every=1,
                    max_episode_steps=200,
                )
    finally:
        event.unregister("numba:compile", counter)
    return {
        "kernels compiled": float(counter.compiled),
        "cpu seconds": time.process_time() - start_cpu,
        "seconds": time.perf_counter() - start_wall,
    }


__all__ = ["SB3_WORKLOADS", "precompile"]
