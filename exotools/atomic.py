"""Atomic file writes: a reader sees the old file or the whole new one, never a partial file.

A file's missing parent folders are created when it is written, not when it is checked: the
check runs before any work and creates nothing, so a run refused or failed before writing
leaves no empty folder behind.
"""

from __future__ import annotations

import os
import stat
import tempfile
from pathlib import Path

from exotools.errors import ExotoolsError


def _nearest_existing_folder(folder: Path, target: Path) -> Path:
    """`folder` or, when it does not exist yet, its nearest existing ancestor: where the
    missing folders will be made. Fails when that is not a folder."""
    existing = folder.absolute()
    while not existing.exists():
        existing = existing.parent
    if not existing.is_dir():
        raise ExotoolsError(f"cannot write {str(target)!r}: {str(existing)!r} is not a folder")
    return existing


def _probe(folder: Path) -> str | None:
    """None if a file can be created in `folder`, else why not. A real temporary file is
    tried: permission bits do not tell about read-only mounts or /proc."""
    try:
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=".exotools_probe_")
        os.close(fd)
        os.unlink(tmp)
    except OSError as e:
        return e.strerror or str(e)
    return None


def check_writable(path: str | os.PathLike) -> Path:
    """Fail early, before any work, if the file `path` cannot be written: it is a folder, or
    its folder (or, when that is missing, the nearest existing ancestor, in which the missing
    folders will be created) does not take a new file. Creates nothing."""
    path = Path(path)
    if path.is_dir():
        raise ExotoolsError(f"output path {str(path)!r} is a directory")
    folder = _nearest_existing_folder(path.parent, path)
    reason = _probe(folder)
    if reason:
        raise ExotoolsError(
            f"cannot write {str(path)!r}: folder {str(folder)!r} is not writable ({reason})"
        )
    return path


def _make_folders(folder: Path) -> list[Path]:
    """Create `folder` and its missing ancestors; return the ones this call created,
    innermost first (a folder another process makes meanwhile is not ours to remove)."""
    missing = []
    while not folder.exists():
        missing.append(folder)
        folder = folder.parent
    created = []
    for f in reversed(missing):
        try:
            f.mkdir()
        except FileExistsError:
            if not f.is_dir():
                raise
        else:
            created.append(f)
    return created[::-1]


def _remove_empty(folders: list[Path]) -> None:
    """Remove the folders `_make_folders` created, innermost first, while they are empty."""
    for f in folders:
        try:
            f.rmdir()
        except OSError:  # not empty: something else was written there meanwhile
            return


def _mode_for(path: Path) -> int:
    """The mode a rewritten file keeps (its own), or a new file gets (0o666 less the umask),
    as an `open` in place would give it; mkstemp's 0o600 would hide it from the group."""
    try:
        return stat.S_IMODE(os.stat(path).st_mode)
    except FileNotFoundError:
        umask = os.umask(0)
        os.umask(umask)
        return 0o666 & ~umask


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write `data` to a temporary file beside `path`, then rename it into place; missing
    parent folders are created first, and removed again if the write fails."""
    path = check_writable(path)
    created = _make_folders(path.parent)
    tmp = None
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, _mode_for(path))
        os.replace(tmp, path)
    except BaseException as e:
        if tmp is not None:
            Path(tmp).unlink(missing_ok=True)
        _remove_empty(created)
        if isinstance(e, OSError) and not e.filename:  # a write on a descriptor names no file
            raise OSError(e.errno, e.strerror, str(path)) from None
        raise
    return path


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    """Text version of :func:`atomic_write_bytes` (UTF-8)."""
    return atomic_write_bytes(path, text.encode("utf-8"))


#: characters an output folder's name may not hold: a shell's or a glob's pattern
GLOB_CHARACTERS = frozenset("*?[]")
#: the longest output folder name (bytes): its lock and staging siblings add up to 40 to it
#: under the file system's 255
MAX_FOLDER_NAME_BYTES = 200
#: the room (bytes) a command needs under its output folder: a case's folder and a file
PATH_ROOM_BYTES = 200


def check_folder_name(folder: str | os.PathLike, what: str = "--out") -> Path:
    """Refuse, before any work, an output folder that is empty, the working folder or one of
    its ancestors, a pattern, or too long for the files that will be written under it."""
    text = os.fspath(folder)
    if not text.strip():
        raise ExotoolsError(f"{what} must name a folder, not an empty string")
    folder = Path(text)
    real = folder.resolve()
    if real == Path.cwd().resolve() or real in Path.cwd().resolve().parents:
        raise ExotoolsError(
            f"{what} {text!r} is the working folder or holds it: give a folder of its own"
        )
    if any(ch in GLOB_CHARACTERS for ch in folder.name):
        raise ExotoolsError(f"{what} {text!r}: a folder name without any of * ? [ ]")
    if len(os.fsencode(real.name)) > MAX_FOLDER_NAME_BYTES:
        raise ExotoolsError(
            f"{what} {text!r}: a folder name of at most {MAX_FOLDER_NAME_BYTES} bytes"
        )
    if len(os.fsencode(str(real))) + PATH_ROOM_BYTES > os.pathconf("/", "PC_PATH_MAX"):
        raise ExotoolsError(f"{what} {text!r}: the path is too long for the files under it")
    return folder


def check_own_folder(folder: str | os.PathLike, owns, what: str = "--out") -> None:
    """Refuse a folder that holds an entry the command did not write: `owns(entry)` says,
    for each (a Path), whether the command writes it. Dot-entries are the command's own
    locks and staging; a missing folder passes."""
    folder = Path(folder)
    if not folder.is_dir():
        return
    for entry in sorted(folder.iterdir()):
        if not entry.name.startswith(".") and not owns(entry):
            raise ExotoolsError(
                f"{what} {str(folder)!r} holds {entry.name!r}, which this command does not "
                "write: give an empty or new folder, or the folder of an earlier run of it"
            )


def check_writable_folder(folder: str | os.PathLike, what: str = "--out") -> Path:
    """Fail before any work if `folder` cannot be created or written (a real temporary file
    is tried in it, or in its nearest existing ancestor: permission bits do not tell about
    read-only mounts or /proc), or if its name is refused by `check_folder_name`. Creates
    nothing."""
    folder = check_folder_name(folder, what)
    if folder.exists() and not folder.is_dir():
        raise ExotoolsError(f"{str(folder)!r} exists and is not a folder")
    existing = _nearest_existing_folder(folder, folder)
    reason = _probe(existing)
    if reason:
        raise ExotoolsError(f"cannot write in {str(existing)!r}: {reason}")
    return folder
