"""One lock per model around every change of its rule base, so that another thread's snapshot
(``save``, ``export``, ``get_parameters``) never sees a rule base half-way through an update.

``learn`` holds it for each step's update and for the splits at episode ends (a few
microseconds per step, uncontended); ``specialise`` and ``set_parameters`` hold it too. The
snapshots hold it while they copy. It is re-entrant, so a callback of ``learn`` (in the
learning thread) may save. The locks live beside the models (a weak mapping), not on them, so
models still pickle and deepcopy.
"""

from __future__ import annotations

import threading
import weakref
from typing import Any

_LOCKS: weakref.WeakKeyDictionary[Any, threading.RLock] = weakref.WeakKeyDictionary()
_GUARD = threading.Lock()


def rule_base_lock(model: Any) -> threading.RLock:
    """The re-entrant lock that guards ``model``'s rule base."""
    lock = _LOCKS.get(model)
    if lock is None:
        with _GUARD:
            lock = _LOCKS.setdefault(model, threading.RLock())
    return lock


__all__ = ["rule_base_lock"]
