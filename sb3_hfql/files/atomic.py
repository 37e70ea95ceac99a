"""Files written whole or not at all, by ``HFQL.save`` and ``HFQL.export``.

A file is written to a temporary beside it, ``.<name>.<pid>.<random>.tmp``, flushed, fsynced
and renamed over the target (``os.replace``), so a reader sees the old file or the new one,
never part of one. The pid in the name says whose it is: every save and export first removes
the temporaries in its folder whose process no longer exists (a killed writer's), so none
accumulate. Writers that replace several files together (an export's JSON and NPZ) hold
:func:`folder_lock` for the renames; readers may hold it shared while they open the files.

Where ``fcntl`` is missing (Windows) or the filesystem refuses ``flock`` on a folder (some
network filesystems), the lock is skipped: readers then rely on their retries.
"""

from __future__ import annotations

import contextlib
import errno
import os
import re
import secrets
from collections.abc import Callable, Iterator
from io import BufferedWriter
from pathlib import Path

try:
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None  # type: ignore[assignment]

_TEMPORARY = re.compile(r"^\.(?P<name>.+)\.(?P<pid>[0-9]+)\.(?P<token>[0-9a-f]{16})\.tmp$")


def temporary_path(target: Path) -> Path:
    """A fresh temporary name beside ``target``: ``.<name>.<pid>.<random>.tmp``."""
    return target.with_name(f".{target.name}.{os.getpid()}.{secrets.token_hex(8)}.tmp")


def process_exists(pid: int) -> bool:
    """Whether a process with this id runs (on this machine); unknown counts as running."""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OSError):
        return True  # it exists but belongs to someone else, or we cannot tell: keep its files
    return True


def stale_temporaries(folder: Path) -> list[tuple[Path, Path]]:
    """(temporary, its target) for every temporary in ``folder`` whose writer no longer runs."""
    try:
        names = os.listdir(folder)
    except OSError:
        return []
    stale = []
    for name in names:
        match = _TEMPORARY.match(name)
        if match and not process_exists(int(match["pid"])):
            stale.append((folder / name, folder / match["name"]))
    return stale


def remove_stale_temporaries(folder: Path, finish: Callable[[Path, Path], bool] | None = None) -> None:
    """Remove the temporaries of writers that died in ``folder``. ``finish(temporary, target)`` may
    instead complete one (rename it into place, under the folder lock) and return True."""
    stale = stale_temporaries(folder)
    if not stale:
        return
    with folder_lock(folder):
        for temporary, target in stale:
            if finish is not None and temporary.exists() and finish(temporary, target):
                continue
            with contextlib.suppress(FileNotFoundError):
                temporary.unlink()


@contextlib.contextmanager
def written_temporary(target: Path) -> Iterator[tuple[Path, BufferedWriter]]:
    """A new temporary beside ``target`` open for writing; flushed and fsynced when the block ends,
    removed if it raises. The caller renames it with :func:`replace`."""
    temporary = temporary_path(target)
    try:
        with open(temporary, "xb") as file:
            yield temporary, file
            file.flush()
            os.fsync(file.fileno())
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            temporary.unlink()
        raise


def sync_folder(folder: Path) -> None:
    """fsync a folder so that renames in it survive a power cut (skipped where unsupported)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


@contextlib.contextmanager
def folder_lock(folder: Path, shared: bool = False) -> Iterator[None]:
    """An ``flock`` on ``folder`` (exclusive, or ``shared``) for the block; a no-op where unavailable."""
    if fcntl is None:  # pragma: no cover - Windows
        yield
        return
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        yield
        return
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_SH if shared else fcntl.LOCK_EX)
        except OSError as error:
            if error.errno not in (errno.ENOLCK, errno.EBADF, errno.EINVAL, errno.EOPNOTSUPP):
                raise
        yield
    finally:
        os.close(fd)  # closing the descriptor releases the lock


def check_output_file(path: Path, what: str) -> None:
    """Raise a ValueError unless a file can be written at ``path``: it is not a folder, and its
    nearest existing parent is a folder this process can create files in."""
    if path.is_dir():
        raise ValueError(f"{what} {path} is an existing folder; give a file name")
    check_output_folder(path.parent, f"the folder of {what} {path}")


def check_output_folder(folder: Path, what: str) -> None:
    """Raise a ValueError unless ``folder`` is, or can be created as, a folder to write files in."""
    existing = folder
    while not existing.exists():
        if existing.is_symlink():
            raise ValueError(f"{what}: {existing} is a broken symbolic link")
        if existing.parent == existing:
            break
        existing = existing.parent
    if not existing.is_dir():
        raise ValueError(
            f"{what}: {existing} is a file, not a folder, so nothing can be written below it; "
            f"choose another path"
        )
    try:  # a real probe: os.access says yes to root on a read-only filesystem
        with written_temporary(existing / ".sb3-hfql-probe") as (probe, _):
            pass
        probe.unlink()
    except OSError as error:
        raise ValueError(
            f"{what}: cannot create files in {existing} ({error.strerror}); choose a writable folder"
        ) from None


__all__ = [
    "check_output_file",
    "check_output_folder",
    "folder_lock",
    "process_exists",
    "remove_stale_temporaries",
    "stale_temporaries",
    "sync_folder",
    "temporary_path",
    "written_temporary",
]
