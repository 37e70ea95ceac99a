"""Reading an .npz whose every size is checked before anything is allocated.

``np.load`` trusts the file: a member's ``.npy`` header may declare 10**12 elements, a 2 MB
member may inflate to gigabytes, and a zip's central directory may list millions of entries.
:func:`read_members` reads only the members the caller expects, each with its shape and dtype
known in advance:

1. the end-of-central-directory record is read first: at most ``len(expected)`` entries and a
   small central directory, or the file is refused before ``zipfile`` parses it;
2. the member names must be exactly the expected ones;
3. each member's declared uncompressed size (``file_size``) must be its data's size plus at most
   a header's, before anything is decompressed (``zipfile`` then stops at ``file_size``);
4. the ``.npy`` header's shape, dtype and order must be the expected ones before any data is
   read; the data is then read into an array of that size, and nothing may follow it.

Nothing is unpickled: object dtypes never match an expected dtype.
"""

from __future__ import annotations

import contextlib
import math
import struct
import zipfile
import zlib
from collections.abc import Iterator, Mapping
from typing import IO, Any

import numpy as np

MAX_NPY_HEADER = 4096  # bytes of magic + header np.save writes (it pads to 64; shapes are short)
MAX_DIRECTORY_ENTRY = 1024  # central-directory bytes per member (name, extra fields)

_EOCD = b"PK\x05\x06"
_EOCD_SIZE = 22
_ZIP64_LOCATOR = b"PK\x06\x07"
_ZIP64_EOCD = b"PK\x06\x06"


# What a damaged zip raises inside zipfile and zlib.
_DAMAGED = (zipfile.BadZipFile, zlib.error, EOFError, OSError, NotImplementedError, RuntimeError, KeyError)


class NpzError(ValueError):
    """An .npz that is not what the caller expects (the message says how)."""


def directory_size(file: IO[bytes]) -> tuple[int, int]:
    """(entries, central-directory bytes) from the end records, as ``zipfile`` will read them."""
    file.seek(0, 2)
    size = file.tell()
    tail_length = min(size, _EOCD_SIZE + 65535)
    file.seek(size - tail_length)
    tail = file.read(tail_length)
    # as zipfile: the record without a comment ends the file; else the last signature before a comment
    at = len(tail) - _EOCD_SIZE if tail[-_EOCD_SIZE:].startswith(_EOCD) else tail.rfind(_EOCD)
    if at < 0 or len(tail) - at < _EOCD_SIZE:
        raise NpzError("it is not a zip file (no end-of-central-directory record): truncated?")
    entries, directory = struct.unpack("<HI", tail[at + 10 : at + 16])
    locator = at - 20
    if locator >= 0 and tail[locator : locator + 4] == _ZIP64_LOCATOR:
        # zipfile reads the zip64 record either just before the locator or where the locator points
        # (Python versions differ): both are read here and the larger sizes count
        (pointed,) = struct.unpack("<Q", tail[locator + 8 : locator + 16])
        before = size - tail_length + locator - 56
        records = []
        for offset in {before, pointed}:
            if 0 <= offset <= size - 56:
                file.seek(offset)
                record = file.read(56)
                if record[:4] == _ZIP64_EOCD:
                    records.append(struct.unpack("<QQ", record[32:48]))
        if not records:
            raise NpzError("its zip64 end record is damaged")
        entries = max(r[0] for r in records)
        directory = max(r[1] for r in records)
    return int(entries), int(directory)


@contextlib.contextmanager
def open_archive(file: IO[bytes], max_entries: int) -> Iterator[zipfile.ZipFile]:
    """The open .npz ``file`` as a ZipFile, once its end records show at most ``max_entries``
    entries and a central directory of their size (checked before ``zipfile`` parses it)."""
    entries, directory = directory_size(file)
    if entries > max_entries or directory > MAX_DIRECTORY_ENTRY * max(max_entries, 1):
        raise NpzError(
            f"its zip directory lists {entries:,} entries in {directory:,} bytes; an export holds "
            f"at most {max_entries} arrays"
        )
    file.seek(0)
    try:
        with zipfile.ZipFile(file) as archive:
            yield archive
    except NpzError:
        raise
    except _DAMAGED as error:
        raise NpzError(f"it is truncated or not a valid .npz file: {error}") from None


def read_members(
    file: IO[bytes], expected: Mapping[str, tuple[tuple[int, ...], np.dtype]]
) -> dict[str, np.ndarray]:
    """Exactly the arrays ``expected`` names (name -> (shape, dtype)), read from the open .npz ``file``.

    :raises NpzError: anything about the file differs from ``expected`` or is damaged
    """
    with open_archive(file, len(expected)) as archive:
        names = archive.namelist()
        members = {f"{name}.npy": name for name in expected}
        if sorted(names) != sorted(members):
            missing = sorted(members[m] for m in set(members) - set(names))
            extra = sorted(set(names) - set(members))
            repeated = sorted({n for n in names if names.count(n) > 1})
            raise NpzError(
                f"its arrays do not match the manifest (missing {missing}, unexpected {extra}"
                + (f", repeated {repeated})" if repeated else ")")
            )
        return {name: read_member(archive, name, *expected[name]) for name in expected}


def read_member(archive: zipfile.ZipFile, name: str, shape: tuple[int, ...], dtype: Any) -> np.ndarray:
    """Array ``name`` (member ``name.npy``) of ``archive``, which must have this shape and dtype."""
    shape, dtype = tuple(shape), np.dtype(dtype)
    try:
        return _read_member(archive, name, shape, dtype)
    except NpzError:
        raise
    except _DAMAGED as error:
        raise NpzError(f"it is truncated or not a valid .npz file: {error}") from None


def _read_member(archive: zipfile.ZipFile, name: str, shape: tuple[int, ...], dtype: np.dtype) -> np.ndarray:
    info = archive.getinfo(f"{name}.npy")
    n_bytes = math.prod(shape) * dtype.itemsize
    if not n_bytes < info.file_size <= n_bytes + MAX_NPY_HEADER:
        raise NpzError(
            f"array {name!r} declares {info.file_size:,} bytes uncompressed; shape {list(shape)} of "
            f"{dtype.name} needs {n_bytes:,} plus a header"
        )
    stream: Any
    with archive.open(info) as stream:
        try:
            version = np.lib.format.read_magic(stream)
            if version == (1, 0):
                header = np.lib.format.read_array_header_1_0(stream, max_header_size=MAX_NPY_HEADER)
            elif version == (2, 0):
                header = np.lib.format.read_array_header_2_0(stream, max_header_size=MAX_NPY_HEADER)
            else:
                raise NpzError(f"array {name!r} has .npy format version {version}, not 1.0 or 2.0")
        except NpzError:
            raise
        except Exception as error:  # numpy's header parser: ValueError, SyntaxError, ...
            raise NpzError(f"array {name!r} has an unreadable .npy header: {error}") from None
        found_shape, fortran_order, found_dtype = header
        if tuple(found_shape) != shape or found_dtype != dtype or fortran_order:
            raise NpzError(
                f"array {name!r}'s header declares shape {list(found_shape)} of {found_dtype}"
                f"{' (Fortran order)' if fortran_order else ''}; the manifest says {list(shape)} of "
                f"{dtype.name}"
            )
        if info.file_size - stream.tell() != n_bytes:
            raise NpzError(
                f"array {name!r} holds {info.file_size - stream.tell():,} data bytes, not {n_bytes:,}"
            )
        array = np.empty(shape, dtype=dtype)
        view = array.reshape(-1).view(np.uint8).data
        done = 0
        while done < n_bytes:
            got = stream.readinto(view[done:])
            if not got:
                raise NpzError(f"array {name!r} is truncated ({done:,} of {n_bytes:,} bytes)")
            done += got
        if stream.read(1):
            raise NpzError(f"array {name!r} has bytes after its data")
    return array


__all__ = [
    "MAX_DIRECTORY_ENTRY",
    "MAX_NPY_HEADER",
    "directory_size",
    "NpzError",
    "open_archive",
    "read_member",
    "read_members",
]
