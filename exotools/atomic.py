"""Atomic file writes: a reader sees the old file or the whole new one, never a partial file."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from exotools.errors import ExotoolsError


def check_writable(path: str | os.PathLike) -> Path:
    """Fail early, before any work, if `path` cannot be written."""
    path = Path(path)
    parent = path.parent if str(path.parent) else Path(".")
    if path.is_dir():
        raise ExotoolsError(f"output path {str(path)!r} is a directory")
    if not parent.is_dir():
        raise ExotoolsError(f"cannot write {str(path)!r}: folder {str(parent)!r} does not exist")
    if not os.access(parent, os.W_OK):
        raise ExotoolsError(f"cannot write {str(path)!r}: folder {str(parent)!r} is not writable")
    return path


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write `data` to a temporary file beside `path`, then rename it into place."""
    path = check_writable(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    """Text version of :func:`atomic_write_bytes` (UTF-8)."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def check_writable_folder(folder: str | os.PathLike) -> Path:
    """Fail before any work if `folder` cannot be created or written: a real temporary file is
    tried in it, or in its nearest existing ancestor (permission bits do not tell about
    read-only mounts or /proc)."""
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise ExotoolsError(f"{str(folder)!r} exists and is not a folder")
    probe_in = folder.absolute()
    while not probe_in.exists():
        probe_in = probe_in.parent
    if not probe_in.is_dir():
        raise ExotoolsError(f"cannot write {str(folder)!r}: {str(probe_in)!r} is not a folder")
    try:
        fd, tmp = tempfile.mkstemp(dir=probe_in, prefix=".exotools_probe_")
        os.close(fd)
        os.unlink(tmp)
    except OSError as e:
        raise ExotoolsError(f"cannot write in {str(probe_in)!r}: {e.strerror}") from None
    return folder
