"""Files written whole or not at all, by ``HFQL.save`` and ``HFQL.export``.

A file is written to a temporary beside it, ``.<name>.<pid>.<random>.tmp``, flushed, fsynced
and renamed over the target (``os.replace``), so a reader sees the old file or the new one,
never part of one. Its writer holds an ``flock`` on the temporary from the moment it creates it
until it has renamed or removed it (:func:`release`), which says that the file is live: the lock
goes with the process (a killed writer's is released by the kernel), whatever PID namespace or
machine (NFS emulates ``flock``) the writer runs in. Every save and export first removes the
temporaries in its folder that are this user's own and whose lock is free (it holds their lock
while it removes them; a writer that finds its new temporary gone once it has the lock starts
another), so none accumulate; other users' files are never touched.
Writers that replace several files together (an export's JSON and NPZ) hold :func:`folder_lock`
for the renames; readers may hold it shared while they open the files. A lock held by someone
else is waited for at most :data:`LOCK_TIMEOUT` seconds, then a TimeoutError names the folder.

Where ``fcntl`` is missing (Windows) the process id decides whether a writer runs; where the
filesystem refuses ``flock`` (some network filesystems), temporaries are kept (never removed)
and the folder lock is skipped: readers then rely on their retries.
"""

from __future__ import annotations

import contextlib
import errno
import os
import re
import secrets
import stat
import threading
import time
from collections.abc import Callable, Iterator
from io import BufferedWriter
from pathlib import Path

try:
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None  # type: ignore[assignment]

_TEMPORARY = re.compile(r"^\.(?P<name>.+)\.(?P<pid>[0-9]+)\.(?P<token>[0-9a-f]{16})\.tmp$")
# Seconds a lock held by another process is waited for before a TimeoutError.
LOCK_TIMEOUT = 60.0
# Seconds a writer waits for the lock on its own new temporary (held by a cleaner for a moment).
TEMPORARY_LOCK_WAIT = 1.0
_UNSUPPORTED_LOCK = (errno.ENOLCK, errno.EBADF, errno.EINVAL, errno.EOPNOTSUPP)
# The lock descriptors of this process's live temporaries, closed by release().
_HELD: dict[str, int] = {}
_HELD_GUARD = threading.Lock()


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


def shared_sticky_folder(folder: Path) -> bool:
    """Whether ``folder`` is sticky and writable by others (like /tmp): anyone may plant files in
    it, so nothing found there is ever renamed into place."""
    try:
        mode = os.stat(folder).st_mode
    except OSError:
        return True
    return bool(mode & stat.S_ISVTX) and bool(mode & (stat.S_IWOTH | stat.S_IWGRP))


def current_user() -> int | None:
    """This process's effective user id; None where the OS has none (Windows: no owner checks)."""
    return os.geteuid() if hasattr(os, "geteuid") else None


def _locked_if_gone(path: Path, owner: int | None) -> int | None:
    """A descriptor holding the lock of ``path`` if it is a regular file of ``owner`` whose writer
    no longer holds that lock (close it once the file is dealt with); None if it is live or not
    this owner's."""
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0))
    except OSError:
        return None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode) or (owner is not None and info.st_uid != owner):
            os.close(fd)
            return None
        if fcntl is None:  # pragma: no cover - Windows: the process id is all there is
            match = _TEMPORARY.match(path.name)
            if match is None or process_exists(int(match["pid"])):
                os.close(fd)
                return None
            return fd
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:  # held by a live writer (EWOULDBLOCK), or flock unsupported here: keep it
        os.close(fd)
        return None
    return fd


def _stale(folder: Path, owner: int | None) -> list[tuple[Path, Path, int]]:
    if owner is None:
        owner = current_user()
    try:
        names = os.listdir(folder)
    except OSError:
        return []
    stale = []
    for name in names:
        match = _TEMPORARY.match(name)
        if match:
            fd = _locked_if_gone(folder / name, owner)
            if fd is not None:
                stale.append((folder / name, folder / match["name"], fd))
    return stale


def stale_temporaries(folder: Path, owner: int | None = None) -> list[tuple[Path, Path]]:
    """(temporary, its target) for every temporary in ``folder`` that belongs to ``owner`` (this
    user unless given) and whose writer no longer runs (its lock is free)."""
    found = _stale(folder, owner)
    for _, _, fd in found:
        os.close(fd)
    return [(temporary, target) for temporary, target, _ in found]


def remove_stale_temporaries(folder: Path, finish: Callable[[Path, Path], bool] | None = None) -> None:
    """Remove this user's temporaries of writers that died in ``folder``. ``finish(temporary,
    target)`` may instead complete one (rename it into place, under the folder lock) and return
    True; in a sticky folder others can write to (like /tmp) nothing is completed, and the
    temporaries ``finish`` would consider (an export's JSON) are kept for readers."""
    stale = _stale(folder, None)
    if not stale:
        return
    sticky = shared_sticky_folder(folder)
    try:
        with folder_lock(folder):
            for temporary, target, _ in stale:
                if finish is not None:
                    if sticky:
                        if target.suffix == ".json":
                            continue
                    elif finish(temporary, target):
                        continue
                with contextlib.suppress(FileNotFoundError):
                    temporary.unlink()
    finally:
        for _, _, fd in stale:
            os.close(fd)


@contextlib.contextmanager
def written_temporary(target: Path) -> Iterator[tuple[Path, BufferedWriter]]:
    """A new temporary beside ``target`` open for writing, locked as live until :func:`release`;
    flushed and fsynced when the block ends, removed (and released) if it raises. The caller
    renames it with ``os.replace`` and then releases it."""
    temporary, file = _created_and_locked(target)
    try:
        with file:
            yield temporary, file
            file.flush()
            os.fsync(file.fileno())
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            temporary.unlink()
        release(temporary)
        raise


def _created_and_locked(target: Path) -> tuple[Path, BufferedWriter]:
    for _ in range(8):
        temporary = temporary_path(target)
        file = open(temporary, "xb")  # noqa: SIM115 - handed to the caller's with-block
        try:
            if _hold(temporary, file.fileno()):
                return temporary, file
        except BaseException:
            file.close()
            with contextlib.suppress(FileNotFoundError):
                temporary.unlink()
            raise
        file.close()  # a cleaner removed it before we had its lock: take another name
    raise OSError(errno.EAGAIN, f"could not create a temporary beside {target}: each one was removed at once")


def _hold(temporary: Path, fd: int) -> bool:
    """Lock the new ``temporary`` through a descriptor of its own, kept until :func:`release`; False
    if it was removed (by a cleaner that saw it unlocked) before the lock was ours."""
    if fcntl is None:  # pragma: no cover - Windows
        return True
    lock_fd = os.dup(fd)
    deadline = time.monotonic() + TEMPORARY_LOCK_WAIT
    while True:
        try:
            fcntl.flock(lock_fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            break
        except BlockingIOError:  # a cleaner's probe, for a moment (or someone holding it: go on)
            if time.monotonic() >= deadline:
                os.close(lock_fd)
                return True
            time.sleep(0.001)
        except OSError:
            os.close(lock_fd)  # unsupported here: the file is then never removed as stale
            return True
    try:
        linked = os.stat(temporary, follow_symlinks=False)
        mine = os.fstat(lock_fd)
        same = (linked.st_dev, linked.st_ino) == (mine.st_dev, mine.st_ino)
    except FileNotFoundError:
        same = False
    if not same:
        os.close(lock_fd)
        return False
    with _HELD_GUARD:
        _HELD[str(temporary)] = lock_fd
    return True


def release(*temporaries: Path) -> None:
    """Drop this process's lock on each temporary (call once it is renamed into place or removed)."""
    for temporary in temporaries:
        with _HELD_GUARD:
            fd = _HELD.pop(str(temporary), None)
        if fd is not None:
            os.close(fd)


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
def folder_lock(folder: Path, shared: bool = False, timeout: float | None = None) -> Iterator[None]:
    """An ``flock`` on ``folder`` (exclusive, or ``shared``) for the block; a no-op where unavailable.
    Waits at most ``timeout`` seconds (:data:`LOCK_TIMEOUT`) for another holder, then raises a
    TimeoutError: anyone who can read a folder can lock it."""
    if fcntl is None:  # pragma: no cover - Windows
        yield
        return
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        yield
        return
    try:
        _acquire(fd, folder, shared, LOCK_TIMEOUT if timeout is None else timeout)
        yield
    finally:
        os.close(fd)  # closing the descriptor releases the lock


def _acquire(fd: int, folder: Path, shared: bool, timeout: float) -> None:
    assert fcntl is not None
    kind = fcntl.LOCK_SH if shared else fcntl.LOCK_EX
    deadline = time.monotonic() + timeout
    pause = 0.005
    while True:
        try:
            fcntl.flock(fd, kind | fcntl.LOCK_NB)
            return
        except BlockingIOError:
            pass
        except OSError as error:
            if error.errno in _UNSUPPORTED_LOCK:
                return
            if error.errno != errno.EAGAIN:
                raise
        if time.monotonic() >= deadline:
            raise TimeoutError(
                f"could not lock the folder {folder} ({'shared' if shared else 'exclusive'}) within "
                f"{timeout:g} s: another process holds its lock (anyone who can read the folder can); "
                f"find it with 'fuser {folder}', or write to a folder only you can read"
            )
        time.sleep(pause)
        pause = min(pause * 2, 0.25)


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
        release(probe)
    except OSError as error:
        raise ValueError(
            f"{what}: cannot create files in {existing} ({error.strerror}); choose a writable folder"
        ) from None


__all__ = [
    "LOCK_TIMEOUT",
    "TEMPORARY_LOCK_WAIT",
    "check_output_file",
    "check_output_folder",
    "current_user",
    "folder_lock",
    "process_exists",
    "release",
    "remove_stale_temporaries",
    "shared_sticky_folder",
    "stale_temporaries",
    "sync_folder",
    "temporary_path",
    "written_temporary",
]
