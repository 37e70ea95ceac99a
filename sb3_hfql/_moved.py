"""Old module paths that moved in 0.3: each stays importable for one release, with a warning."""

from __future__ import annotations

import importlib
import sys
import warnings


def alias(old: str, new: str) -> None:
    """Make ``import old`` give module ``new``, warning that the path moved (removed in 0.4)."""
    warnings.warn(
        f"{old} moved to {new} in sb3-hfql 0.3; import it from there (the old path goes in 0.4)",
        DeprecationWarning,
        stacklevel=3,
    )
    sys.modules[old] = importlib.import_module(new)
