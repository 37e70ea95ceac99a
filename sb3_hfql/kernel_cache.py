"""numba's cache of HFQL's kernels, dropped when a kernel source is newer than it.

numba keys a cached function on its own source file's time stamp and bytecode only, not on
the functions it inlines. HFQL's hot kernels (``learning/kernels.py``) inline functions of
``rulebase/match.py``, ``rulebase/index.py`` and ``learning/expansion.py``, so an edit of one of
those alone would leave the cached machine code of ``kernels.py``, compiled from the old
source, in use: a source checkout (an editable install) would silently run yesterday's
match set. :func:`drop_stale_caches` runs when ``sb3_hfql`` is imported: if any of
:data:`KERNEL_SOURCES` is newer than a cache index (``.nbi``) in the package's own
``__pycache__`` folders, it deletes every numba cache file there (``.nbi``, ``.nbc``), and numba
compiles afresh on first use. An installed wheel's files do not change after the install, so
there it finds nothing to drop. Nothing outside the package's folders is touched, and an
error (a read-only install) leaves the cache as it is. numba tolerates the files vanishing
under a running process: it then compiles instead of loading.
"""

from __future__ import annotations

from pathlib import Path

PACKAGE = Path(__file__).resolve().parent
# Every module with numba-compiled code: one kernel inlines functions of the others
# (tests/test_kernel_cache.py checks that the list names every such module).
KERNEL_SOURCES = (
    "rulebase/match.py",
    "rulebase/index.py",
    "learning/expansion.py",
    "learning/kernels.py",
    "batched.py",
)
CACHE_SUFFIXES = (".nbi", ".nbc")


def stale_cache_files(package: Path = PACKAGE, sources: tuple[str, ...] = KERNEL_SOURCES) -> list[Path]:
    """Every numba cache file under ``package``'s ``__pycache__`` folders if one index is older than
    the newest of ``sources``; else none."""
    newest = max((package / source).stat().st_mtime_ns for source in sources)
    caches = [
        path
        for folder in package.rglob("__pycache__")
        for path in folder.iterdir()
        if path.suffix in CACHE_SUFFIXES
    ]
    if any(path.suffix == ".nbi" and path.stat().st_mtime_ns < newest for path in caches):
        return caches
    return []


def drop_stale_caches(package: Path = PACKAGE, sources: tuple[str, ...] = KERNEL_SOURCES) -> int:
    """Delete the cache files :func:`stale_cache_files` finds; the number deleted (0 on any error)."""
    try:
        stale = stale_cache_files(package, sources)
        for path in stale:
            path.unlink(missing_ok=True)
    except OSError:
        return 0
    return len(stale)


__all__ = ["CACHE_SUFFIXES", "KERNEL_SOURCES", "PACKAGE", "drop_stale_caches", "stale_cache_files"]
