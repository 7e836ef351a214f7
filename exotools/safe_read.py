"""The one way exotools reads an input file: open without blocking, `fstat` the open file,
take regular files only, read at most the limit and one byte more.

A FIFO would hang a plain `open`, and `/dev/zero` or a FIFO reports a size of 0, so a check of
`stat().st_size` before reading lets them through; this reads what the open file is.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from exotools.errors import ExotoolsError

#: the largest run log (log.npz) or run summary read
MAX_RUN_LOG_BYTES = 1 << 30


def read_regular(
    path: str | os.PathLike,
    limit: int,
    what: str,
    error: type[ExotoolsError] = ExotoolsError,
    follow_symlinks: bool = True,
) -> bytes:
    """The bytes of the regular file `path`, at most `limit` of them; anything else (missing,
    unreadable, a folder, a FIFO, a device, a symlink when `follow_symlinks` is off, larger
    than `limit`) is one `error` naming `what` and the path."""
    name = str(Path(path))
    flags = os.O_RDONLY | os.O_NONBLOCK | (0 if follow_symlinks else os.O_NOFOLLOW)
    try:
        fd = os.open(path, flags)
    except FileNotFoundError:
        raise error(f"{what} {name!r} does not exist") from None
    except OSError as e:
        reason = "a symlink" if not follow_symlinks and Path(path).is_symlink() else e.strerror
        raise error(f"cannot read {what} {name!r}: {reason}") from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise error(f"{what} {name!r} is not a regular file")
        if info.st_size > limit:
            raise error(
                f"{what} {name!r} is {info.st_size} bytes, more than it may be ({limit} bytes)"
            )
        os.set_blocking(fd, True)
        chunks, total = [], 0
        while total <= limit:
            chunk = os.read(fd, min(1 << 20, limit + 1 - total))
            if not chunk:
                break
            chunks.append(chunk)
            total += len(chunk)
        if total > limit:  # it grew while being read
            raise error(f"{what} {name!r} is more than {limit} bytes")
        return b"".join(chunks)
    except OSError as e:
        raise error(f"cannot read {what} {name!r}: {e.strerror}") from None
    finally:
        os.close(fd)


def load_npz(
    path: str | os.PathLike,
    limit: int,
    what: str,
    error: type[ExotoolsError] = ExotoolsError,
) -> dict:
    """The arrays of the .npz file `path` (read by `read_regular`, at most `limit` bytes),
    each checked against `limit` from its header before it is allocated: a small file that
    declares a huge array is refused, not allocated. No pickled objects."""
    import io
    import zipfile

    import numpy as np

    data = read_regular(path, limit, what, error)
    name = str(Path(path))
    try:
        with zipfile.ZipFile(io.BytesIO(data)) as archive:
            arrays = {}
            for member in archive.namelist():
                with archive.open(member) as f:
                    major, _ = np.lib.format.read_magic(f)
                    read_header = (
                        np.lib.format.read_array_header_1_0
                        if major == 1
                        else np.lib.format.read_array_header_2_0
                    )
                    shape, _, dtype = read_header(f)
                    if dtype.hasobject:
                        raise error(f"{what} {name!r}: {member} holds Python objects")
                    size = int(np.prod(shape, dtype=object)) * dtype.itemsize
                    if size > limit:
                        raise error(
                            f"{what} {name!r}: {member} declares {size} bytes, more than it "
                            f"may be ({limit} bytes)"
                        )
                with archive.open(member) as f:
                    arrays[member.removesuffix(".npy")] = np.lib.format.read_array(
                        f, allow_pickle=False
                    )
            return arrays
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError) as e:
        raise error(f"{what} {name!r} is not a readable .npz file ({e})") from None
