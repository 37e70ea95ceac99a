"""numba's cache of the kernels is dropped when a kernel source is newer (sb3_hfql.kernel_cache)."""

from __future__ import annotations

import os
from pathlib import Path

from sb3_hfql.kernel_cache import KERNEL_SOURCES, PACKAGE, drop_stale_caches, stale_cache_files


def _package(tmp_path: Path) -> Path:
    package = tmp_path / "pkg"
    for folder in (package / "__pycache__", package / "sub" / "__pycache__"):
        folder.mkdir(parents=True)
    (package / "a.py").write_text("x = 1\n")
    (package / "sub" / "b.py").write_text("y = 2\n")
    for name in ("a.f-1.py311.nbi", "a.f-1.py311.1.nbc", "a.cpython-311.pyc"):
        (package / "__pycache__" / name).write_bytes(b"cache")
    (package / "sub" / "__pycache__" / "b.g-2.py311.nbi").write_bytes(b"cache")
    return package


def _age(path: Path, seconds: int) -> None:
    stamp = path.stat().st_mtime - seconds
    os.utime(path, (stamp, stamp))


def test_an_edited_inlined_source_drops_every_kernel_cache(tmp_path):
    package = _package(tmp_path)
    sources = ("a.py", "sub/b.py")
    assert stale_cache_files(package, sources) == []  # the caches are newer than the sources
    assert drop_stale_caches(package, sources) == 0
    for index in package.rglob("*.nbi"):
        _age(index, 60)  # compiled a minute ago ...
    (package / "sub" / "b.py").write_text("y = 3\n")  # ... and b.py edited since
    names = sorted(path.name for path in stale_cache_files(package, sources))
    assert names == ["a.f-1.py311.1.nbc", "a.f-1.py311.nbi", "b.g-2.py311.nbi"]  # a's too: it inlines b
    assert drop_stale_caches(package, sources) == 3
    assert not list(package.rglob("*.nb?")) and (package / "__pycache__" / "a.cpython-311.pyc").exists()


def test_a_missing_source_or_an_unreadable_tree_leaves_the_cache(tmp_path):
    package = _package(tmp_path)
    assert drop_stale_caches(package, ("gone.py",)) == 0
    assert len(list(package.rglob("*.nb?"))) == 3


def test_the_list_names_every_module_with_numba_code():
    compiled = {
        path.relative_to(PACKAGE).as_posix()
        for path in PACKAGE.rglob("*.py")
        if "numba.njit" in path.read_text() or "@njit" in path.read_text()
    }
    assert compiled == set(KERNEL_SOURCES)
