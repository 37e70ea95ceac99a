"""Writing and reading deploy files: whole or not at all, and bounded before anything is parsed."""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path

from sb3_hfql.deploy.controller import DeployError
from sb3_hfql.files import atomic as atomic_files

# A hand-written or exported fuzzy controller is text of a few kilobytes per rule: 16 MiB holds
# tens of thousands of rules, far more than an importer's rule budget.
MAX_CONTROLLER_BYTES = 16 * 1024 * 1024


def write_texts(files: Mapping[Path, str]) -> None:
    """``write_bytes`` of UTF-8 texts."""
    write_bytes({path: text.encode("utf-8") for path, text in files.items()})


def write_bytes(files: Mapping[Path, bytes]) -> None:
    """Write each content to its path atomically (temporary, fsync, rename), all renames together
    under the folder lock, so a reader never sees a half-written file or a mixed pair."""
    temporaries: list[tuple[Path, Path]] = []
    try:
        for path, content in files.items():
            atomic_files.check_output_file(path, "the deploy file")
            path.parent.mkdir(parents=True, exist_ok=True)
            atomic_files.remove_stale_temporaries(path.parent)
            with atomic_files.written_temporary(path) as (temporary, file):
                file.write(content)
            temporaries.append((temporary, path))
        folders = {path.parent for _, path in temporaries}
        for folder in folders:
            with atomic_files.folder_lock(folder):
                for temporary, path in temporaries:
                    if path.parent == folder:
                        os.replace(temporary, path)
            atomic_files.sync_folder(folder)
    finally:
        for temporary, _ in temporaries:
            temporary.unlink(missing_ok=True)


def read_capped_text(path: str | os.PathLike, what: str, limit: int | None = None) -> str:
    """The text of a regular file of at most ``limit`` bytes (UTF-8), or a DeployError saying why not.

    Refuses folders, FIFOs and devices without blocking on them, and reads at most ``limit + 1``
    bytes (default :data:`MAX_CONTROLLER_BYTES`), so a huge or endless file is refused before it is parsed.
    """
    from sb3_hfql.files.export import _open_regular

    limit = MAX_CONTROLLER_BYTES if limit is None else limit
    file_path = Path(path)
    try:
        handle = _open_regular(file_path)
    except FileNotFoundError:
        raise DeployError(f"{what} {file_path} does not exist") from None
    except ValueError as error:
        raise DeployError(f"{what}: {error}") from None
    with handle:
        data = handle.read(limit + 1)
    if len(data) > limit:
        raise DeployError(
            f"{what} {file_path} is larger than {limit:,} bytes; a fuzzy controller file is far smaller, "
            f"so this is not one (or split it into fewer rules)"
        )
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as error:
        raise DeployError(
            f"{what} {file_path} is not UTF-8 text (byte {error.start}); not a controller file"
        ) from None
