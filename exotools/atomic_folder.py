"""Whole-folder replacement: a reader sees the old complete folder or the new one, never a mix.

A folder is built under a staging name beside its target, then swapped in by two renames (the
old folder aside, the new one in). A process killed between them leaves the old folder aside;
:func:`recover` puts it back, so a folder is always one complete version.
"""

from __future__ import annotations

import contextlib
import os
import shutil
from collections.abc import Iterable
from pathlib import Path

from exotools.errors import ExotoolsError


def _sibling(target: Path, tag: str) -> Path:
    return target.parent / f".{target.name}.exotools_{tag}"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's process: alive
        return True
    return True


def staging_folder(target: str | os.PathLike) -> Path:
    """A fresh, empty folder beside `target` to build its next version in, named for this
    process: two writers never share one."""
    target = Path(target)
    recover(target)
    staging = _sibling(target, f"new.{os.getpid()}")
    shutil.rmtree(staging, ignore_errors=True)
    staging.mkdir(parents=True)
    return staging


def recover(target: str | os.PathLike) -> None:
    """Undo an interrupted swap: put the old version back if the new one never arrived, and
    remove the staging folders that dead writers left beside `target`."""
    target = Path(target)
    old = _sibling(target, "old")
    if old.exists():
        if target.exists():
            shutil.rmtree(old, ignore_errors=True)
        else:
            old.rename(target)
    prefix = _sibling(target, "new.").name
    if target.parent.is_dir():  # by prefix, not glob: a name may hold a glob's characters
        for left in [p for p in target.parent.iterdir() if p.name.startswith(prefix)]:
            pid = left.name[len(prefix) :]
            if not pid.isdigit() or int(pid) == os.getpid() or not _alive(int(pid)):
                shutil.rmtree(left, ignore_errors=True)


@contextlib.contextmanager
def locked(target: str | os.PathLike, what: str = "--out", wait: bool = False):
    """Hold `target`'s lock (a file beside it, `flock`ed: the kernel drops it when the process
    dies) while the block writes into `target`; a second writer is refused at once, or with
    `wait` (for a short write) waits its turn. The lock file, and any folder made to hold it
    that stays empty, are removed at the end."""
    import fcntl

    target = Path(target).resolve()  # one lock per folder, whatever link names it
    made = []
    for folder in reversed(target.parents):
        if not folder.exists():
            folder.mkdir()
            made.append(folder)
    path = _sibling(target, "lock")
    try:
        while True:
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | (0 if wait else fcntl.LOCK_NB))
            except BlockingIOError:
                os.close(fd)
                raise ExotoolsError(
                    f"{what} {str(target)!r} is being written by another exotools process: "
                    "wait for it to finish, or give another folder"
                ) from None
            try:  # a holder unlinks its lock file on leaving: a lock on that one is nobody's
                if os.stat(path, follow_symlinks=False).st_ino == os.fstat(fd).st_ino:
                    break
            except FileNotFoundError:
                pass
            os.close(fd)
        try:
            yield target
        finally:
            path.unlink(missing_ok=True)  # still held: a newcomer makes a fresh one
            os.close(fd)
    finally:
        for folder in reversed(made):
            with contextlib.suppress(OSError):
                folder.rmdir()  # only if nothing else was put there


def check_replaceable(target: str | os.PathLike, allowed: Iterable[str]) -> None:
    """Refuse to replace a folder that holds anything but the files named in `allowed` (a
    user's folder is never swapped away with their files in it)."""
    target = Path(target)
    if target.is_symlink():  # a swap would replace the link, not the folder it points at
        raise ExotoolsError(
            f"{str(target)!r} is a symlink: give the folder it points to, {str(target.resolve())!r}"
        )
    if not target.exists():
        return
    if not target.is_dir():
        raise ExotoolsError(f"{str(target)!r} exists and is not a folder")
    foreign = sorted(p.name for p in target.iterdir() if p.name not in set(allowed))
    if foreign:
        raise ExotoolsError(
            f"{str(target)!r} holds {foreign[0]!r}, which this command did not write; "
            "give an empty folder or one it wrote"
        )


def check_apart(sources: Iterable[str | os.PathLike], target: str | os.PathLike, what: str) -> None:
    """Refuse a `target` that overlaps a source: the same path, inside one, or holding one
    (after symlinks). A command that writes `target` from `sources` would otherwise replace or
    delete what it reads."""
    goal = Path(target).resolve()
    for source in sources:
        src = Path(source).resolve()
        if goal == src or goal.is_relative_to(src) or src.is_relative_to(goal):
            raise ExotoolsError(
                f"{what} {str(target)!r} overlaps its source {str(source)!r}: give a target "
                "outside the folders it reads, and not holding them"
            )


def swap_in(staging: Path, target: str | os.PathLike) -> None:
    """Make the finished `staging` folder the new `target`, replacing the old one whole."""
    target = Path(target)
    old = _sibling(target, "old")
    shutil.rmtree(old, ignore_errors=True)
    if target.exists():
        target.rename(old)
    staging.rename(target)
    shutil.rmtree(old, ignore_errors=True)
