"""The checks between an SB3 zip on disk and ``HFQL.load``: a model file is a regular file, read
once, its zip directory and members within the memory cap, its ``data`` unpickled once, and its
policy an HFQL one.

Unpickling is what SB3's zip format does; these checks keep damaged or oversized files away from
it and from torch, and a crafted rule base away from the kernels (``validate_rule_base`` runs when
the policy's state is set). They do not make unpickling a stranger's file safe: see the security
guide.
"""

from __future__ import annotations

import contextvars
import io
import os
import pathlib
import stat
import warnings
import zipfile
from typing import Any

from stable_baselines3.common import base_class as _sb3_base_class

from sb3_hfql.config import format_bytes, memory_limit
from sb3_hfql.files import atomic as atomic_files
from sb3_hfql.files import bounded_npz, export

MAX_SAVE_MEMBERS = 16  # an SB3 save holds data, policy.pth, pytorch_variables.pth and two text files

# True while HFQL.load runs: set_parameters then hands its ValueError on as RejectedParameters.
LOADING: contextvars.ContextVar[bool] = contextvars.ContextVar("sb3_hfql_loading", default=False)


class RejectedParameters(Exception):
    """The ValueError of set_parameters inside HFQL.load (its ``__cause__``)."""


# The zip HFQL.load has just read and checked, and what load_from_zip_file gave for it: SB3's
# load (which calls load_from_zip_file through its module) takes it rather than unpickle twice.
CHECKED_ZIP: contextvars.ContextVar[tuple[Any, tuple] | None] = contextvars.ContextVar(
    "sb3_hfql_checked_zip", default=None
)
_sb3_load_from_zip_file = _sb3_base_class.load_from_zip_file


def load_checked_zip(load_path: Any, *args: Any, **kwargs: Any) -> tuple:
    checked = CHECKED_ZIP.get()
    if checked is not None and checked[0] is load_path:
        return checked[1]
    return _sb3_load_from_zip_file(load_path, *args, **kwargs)


_sb3_base_class.load_from_zip_file = load_checked_zip


def model_file(path: Any) -> Any:
    """The bytes of the model file at ``path`` (a BytesIO, read once; a file object is returned as
    it is): refused with a ValueError, before anything is read, unless it is a regular file (a FIFO
    would block for ever, /dev/zero would fill memory); its zip sizes are checked
    (:func:`check_zip_sizes`) before it is read whole."""
    if not isinstance(path, (str, pathlib.Path)):
        return path
    target = pathlib.Path(path)
    if target.suffix == "" and not target.exists():  # as SB3's open_path: "model" -> "model.zip"
        target = pathlib.Path(f"{target}.zip")
    fd = os.open(target, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))  # FileNotFoundError as SB3's
    try:
        mode = os.fstat(fd).st_mode
        if stat.S_ISDIR(mode):
            raise ValueError(f"{path!r} is not an HFQL model: it could not be read (Is a directory)")
        if not stat.S_ISREG(mode):
            raise ValueError(
                f"{path!r} is not an HFQL model: it is not a regular file (a FIFO, device or socket?); "
                f"give the path of a .zip that HFQL.save wrote"
            )
        # members at most the cap together, plus the zip's own records (headers, directory)
        limit = memory_limit() + 2 * bounded_npz.MAX_DIRECTORY_ENTRY * MAX_SAVE_MEMBERS
        with os.fdopen(os.dup(fd), "rb") as file:
            check_zip_sizes(path, file)
            file.seek(0)
            data = file.read(limit + 1)
    finally:
        os.close(fd)
    if len(data) > limit:
        raise ValueError(
            f"{path!r} is not an HFQL model: it is larger than {format_bytes(limit)}, more than a save "
            f"within the memory limit can be"
        )
    return io.BytesIO(data)


def check_zip_sizes(path: Any, source: Any = None) -> None:
    """Refuse a zip whose directory or members are larger than an HFQL save can be (the memory
    cap, for each member and for all of them together), before SB3 reads it: a member that
    inflates without bound never reaches torch."""
    file = model_file(path) if source is None else source
    if not (hasattr(file, "seekable") and file.seekable()):
        return
    limit = memory_limit()
    position = file.tell()
    try:
        try:
            entries, directory = bounded_npz.directory_size(file)
        except ValueError:
            return  # damaged: the checks below name it as SB3 sees it
        if entries > MAX_SAVE_MEMBERS or directory > bounded_npz.MAX_DIRECTORY_ENTRY * MAX_SAVE_MEMBERS:
            raise ValueError(
                f"{path!r} is not an HFQL model: its zip directory lists {entries:,} entries in "
                f"{directory:,} bytes; an HFQL save holds at most {MAX_SAVE_MEMBERS}"
            )
        try:
            file.seek(position)
            with zipfile.ZipFile(file) as archive:
                infos = archive.infolist()
        except (zipfile.BadZipFile, OSError, EOFError, ValueError):
            return
    finally:
        file.seek(position)
    large = [info for info in infos if info.file_size > limit]
    if large:
        raise ValueError(
            f"{path!r} is not an HFQL model: its member {large[0].filename!r} declares "
            f"{format_bytes(large[0].file_size)}, above the memory limit of {format_bytes(limit)}"
        )
    total = sum(info.file_size for info in infos)
    if total > limit:
        raise ValueError(
            f"{path!r} is not an HFQL model: its {len(infos)} members declare {format_bytes(total)} "
            f"together, above the memory limit of {format_bytes(limit)}"
        )


def check_hfql_file(
    path: Any, custom_objects: dict[str, Any] | None, source: Any, policy_base: type
) -> tuple:
    """Raise a ValueError naming ``path`` unless it is an SB3 zip holding an HFQL model; returns
    what ``load_from_zip_file`` read from it (``source``: its bytes, from :func:`model_file`)."""
    source = model_file(path) if source is None else source  # zip sizes checked
    if source is path:
        check_zip_sizes(path, source)
    position = source.tell() if isinstance(source, io.IOBase) else None
    try:
        data, params, variables = _sb3_load_from_zip_file(source, custom_objects=custom_objects, device="cpu")
    except FileNotFoundError:
        raise
    except Exception as error:
        raise ValueError(
            f"{path!r} is not an HFQL model: it could not be read as a Stable-Baselines3 zip file ({error})"
        ) from error
    finally:
        if position is not None:
            source.seek(position)
    if not data:
        raise ValueError(
            f"{path!r} is not an HFQL model: it holds no model data (no 'data' entry); "
            f"the file is truncated or corrupted, or it is not a Stable-Baselines3 save"
        )
    policy_class = data.get("policy_class")
    if isinstance(policy_class, type) and issubclass(policy_class, policy_base) and "policy" not in params:
        raise ValueError(
            f"{path!r} is a corrupted HFQL model: it holds no policy parameters ('policy.pth' is missing)"
        )
    if not (isinstance(policy_class, type) and issubclass(policy_class, policy_base)) or "policy" not in (
        params or {}
    ):
        name = getattr(policy_class, "__name__", repr(policy_class))
        raise ValueError(
            f"{path!r} is not an HFQL model: its policy is {name}, not a {policy_base.__name__} "
            f"(was it saved by another algorithm? load it with that algorithm's class)"
        )
    return data, params, variables


def save_atomically(path: str | os.PathLike, write: Any) -> None:
    """``write(file)`` into a temporary beside ``path`` (``model`` means ``model.zip``, as SB3's
    ``open_path``), then renamed over it (``os.replace``): an interrupted save leaves the previous
    file intact. Temporaries that killed saves and exports left in that folder are removed first."""
    target = pathlib.Path(path)
    if target.suffix == "":
        target = pathlib.Path(f"{target}.zip")
    if target.is_dir():
        warnings.warn(f"Path '{target}' is a folder. Will save instead to {target}_2", stacklevel=3)
        target = pathlib.Path(f"{target}_2")
    target.parent.mkdir(parents=True, exist_ok=True)
    atomic_files.remove_stale_temporaries(target.parent, finish=export.finish_interrupted_export)
    with atomic_files.written_temporary(target) as (temporary, file):
        write(file)
    try:
        os.replace(temporary, target)
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise
    finally:
        atomic_files.release(temporary)
    atomic_files.sync_folder(target.parent)


__all__ = [
    "CHECKED_ZIP",
    "LOADING",
    "MAX_SAVE_MEMBERS",
    "RejectedParameters",
    "check_hfql_file",
    "check_zip_sizes",
    "model_file",
    "save_atomically",
]
