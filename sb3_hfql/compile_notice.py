"""One line on stderr when numba starts compiling HFQL's kernels, the first time in a process.

The kernels are compiled on first use and cached by numba (``cache=True``: in ``__pycache__``
beside the sources, or under ``NUMBA_CACHE_DIR``), so a fresh install spends about 20 s of CPU
compiling during its first model, ``learn`` and ``predict`` (``benchmarks/first_use.py``), and
later runs load the cache in a fraction of that; ``sb3-hfql compile`` fills the cache ahead of
time (:mod:`sb3_hfql.precompile`). A listener on numba's ``"numba:compile"`` event, which numba fires only when it really
compiles (a cache hit fires nothing), prints :data:`MESSAGE` once, as the first of HFQL's kernels
starts compiling. ``SB3_HFQL_COMPILE_NOTICE=0`` silences it.
"""

from __future__ import annotations

import os
import sys
import threading

from numba.core import event

MESSAGE = (
    "HFQL: numba is compiling the rule-base kernels for their first use (about 20 s of CPU, once: "
    "later runs load them from numba's cache; `sb3-hfql compile` does it ahead of time)"
)
VARIABLE = "SB3_HFQL_COMPILE_NOTICE"


class _CompileNotice(event.Listener):
    """Prints :data:`MESSAGE` at the first compilation of a function defined in sb3_hfql."""

    def __init__(self) -> None:
        self.shown = False
        self._lock = threading.Lock()

    def on_start(self, event: event.Event) -> None:
        if self.shown or os.environ.get(VARIABLE, "1") == "0":
            return
        dispatcher = (event.data or {}).get("dispatcher")
        module = getattr(getattr(dispatcher, "py_func", None), "__module__", "") or ""
        if not module.startswith("sb3_hfql."):
            return  # another package's numba code
        with self._lock:
            if self.shown:
                return
            self.shown = True
        print(MESSAGE, file=sys.stderr, flush=True)

    def on_end(self, event: event.Event) -> None:
        pass


NOTICE = _CompileNotice()
event.register("numba:compile", NOTICE)

__all__ = ["MESSAGE", "NOTICE", "VARIABLE"]
