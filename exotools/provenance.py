"""What a run ran with: strict JSON for every file written, and the hashes that identify a run.

A study case is finished only if its folder's summary records the same parameters, library and
code as the case about to run; anything else is rerun (exotools.studies.finished_case).
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import os
import platform
import subprocess
from pathlib import Path

#: the packages whose sources decide what a simulation does
CODE_PACKAGES = ("controllers", "exotools", "gait_opt")
#: the installed distributions whose versions every run records (besides Python's)
RECORDED_DISTRIBUTIONS = ("drake", "pin", "numpy", "scipy", "numba")


def finite_or_none(value):
    """`value` with every NaN or infinite float replaced by None, through lists and dicts."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: finite_or_none(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [finite_or_none(v) for v in value]
    return value


def strict_json(value, indent: int | None = 1) -> str:
    """JSON that strict parsers accept: NaN and infinities become null."""
    return json.dumps(finite_or_none(value), indent=indent, allow_nan=False) + "\n"


def file_sha256(path: str | Path) -> str:
    """SHA-256 of a file's bytes."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


@functools.cache
def code_sha256() -> str:
    """SHA-256 over the Python and TOML sources of the simulation's packages."""
    import importlib

    digest = hashlib.sha256()
    for name in CODE_PACKAGES:
        root = Path(importlib.import_module(name).__file__).parent
        for path in sorted(root.rglob("*")):
            if path.suffix in (".py", ".toml") and "__pycache__" not in path.parts:
                digest.update(str(path.relative_to(root.parent)).encode())
                digest.update(path.read_bytes())
    return digest.hexdigest()


@functools.cache
def commit_id() -> str:
    """The git commit of the source checkout, with "+dirty" when its files differ from it;
    "unknown" for an installed copy outside a checkout. Read once per process, when first
    asked (the command line asks before any work): what a run writes into the checkout does
    not make its own record dirty."""
    root = Path(__file__).resolve().parents[1]
    if not (root / ".git").exists():
        return "unknown"

    def git(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run(
            ["git", "-C", str(root), *args], capture_output=True, text=True, timeout=30
        )

    try:
        head = git("rev-parse", "HEAD")
        status = git("status", "--porcelain")
    except (OSError, subprocess.TimeoutExpired):
        return "unknown"
    if head.returncode or status.returncode:
        return "unknown"
    return head.stdout.strip() + ("+dirty" if status.stdout.strip() else "")


@functools.cache
def versions() -> dict[str, str | None]:
    """The versions of Python and of RECORDED_DISTRIBUTIONS as installed (None: not installed);
    the lock file (constraints.txt) pins them."""
    from importlib.metadata import PackageNotFoundError, version

    found: dict[str, str | None] = {"python": platform.python_version()}
    for name in RECORDED_DISTRIBUTIONS:
        try:
            found[name] = version(name)
        except PackageNotFoundError:
            found[name] = None
    return found


@functools.cache
def machine() -> dict[str, str | None]:
    """Where a run ran, beside what it ran: the CPU model, and the targets numba and BLAS
    compiled their kernels for. Two machines may round the same run differently; a rerun's
    differences are then the machine's (`study compare` says so)."""
    model = None
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        model = platform.processor() or None
    target = None
    try:
        import llvmlite.binding as llvm
        from numba.core.config import CPU_NAME

        target = CPU_NAME or llvm.get_host_cpu_name()
    except Exception:  # numba missing or its API moved: the CPU model still tells
        target = None
    return {
        "cpu": model,
        "machine": platform.machine(),
        "numba_cpu": target,
        "openblas_coretype": os.environ.get("OPENBLAS_CORETYPE"),
    }


def relative_path(path: str | os.PathLike) -> str:
    """`path` relative to the working directory when it lies inside it (what results record:
    a path that holds in another checkout), else as given."""
    text = os.fspath(path)
    try:
        relative = Path(text).resolve().relative_to(Path.cwd().resolve())
    except ValueError:
        return text
    return relative.as_posix()


#: where a results file may not point: another machine's folders
ABSOLUTE_PATH_PREFIXES = ("/", "~")


def absolute_paths(value, found: set[str] | None = None) -> set[str]:
    """The strings in `value` (through lists and dicts) that are absolute paths."""
    found = set() if found is None else found
    if isinstance(value, str):
        if value.startswith(ABSOLUTE_PATH_PREFIXES) and "/" in value:
            found.add(value)
    elif isinstance(value, dict):
        for v in value.values():
            absolute_paths(v, found)
    elif isinstance(value, list | tuple):
        for v in value:
            absolute_paths(v, found)
    return found


def tracked(path: str | os.PathLike) -> bool | None:
    """Whether git tracks `path` in the checkout holding it (None: no checkout, or no git)."""
    path = Path(path).resolve()
    try:
        r = subprocess.run(
            ["git", "-C", str(path.parent), "ls-files", "--error-unmatch", path.name],
            capture_output=True,
            text=True,
            timeout=30,
        )
    except (OSError, subprocess.TimeoutExpired):
        return None
    if r.returncode and "not a git repository" in r.stderr:
        return None
    return r.returncode == 0


def in_checkout(path: str | os.PathLike) -> bool:
    """Whether `path` (or, when it does not exist yet, its nearest existing parent) lies in a
    git work tree: where results are committed."""
    path = Path(path).resolve()
    while not path.exists() and path != path.parent:
        path = path.parent
    try:
        r = subprocess.run(
            ["git", "-C", str(path), "rev-parse", "--is-inside-work-tree"],
            capture_output=True,
            text=True,
            timeout=30,
        )
    except (OSError, subprocess.TimeoutExpired):
        return False
    return r.returncode == 0 and r.stdout.strip() == "true"
