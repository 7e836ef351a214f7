"""The nominal library's make dependencies are derived from what `exotools gait build` imports
(exotools/build_sources.py), and two builds of the same gaits share a content hash."""

from __future__ import annotations

import ast
import json
import os
import re
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from exotools.build_sources import (
    ROOT,
    _imported,
    _without_type_checking,
    module_file,
    sources,
)
from exotools.gait.library import GaitLibrary
from exotools.model.params import nominal_spec
from exotools.model.selection import exoskeleton
from gait_opt.library_build import build_library, new_library
from gait_opt.options import load_options

PROJECT = ("exotools", "gait_opt", "controllers")


@pytest.fixture(scope="module")
def cli_build(tmp_path_factory) -> tuple[Path, str]:
    """A build of one gait (0.15 m/s) at this commit by `exotools gait build` with
    `-X importtime` (every module it imports, its workers' too, on stderr)."""
    folder = tmp_path_factory.mktemp("builds")
    out = folder / "first.json"
    r = subprocess.run(
        [sys.executable, "-X", "importtime", "-m", "exotools.cli.main", "gait", "build",
         "--velocities", "0.15", "-o", str(out)],
        capture_output=True, text=True, timeout=900, cwd=folder,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr[-2000:]
    return out, r.stderr


@pytest.mark.slow
def test_two_builds_share_the_content_hash_not_the_file_hash(cli_build, tmp_path):
    """The CLI's build and one through the Python API with the same defaults (slow: a second
    solve; benchmarks/gait_solve.py prints the same comparison)."""
    first = cli_build[0]
    second = tmp_path / "second.json"
    results = build_library(
        new_library(exoskeleton(nominal_spec()), load_options()), [0.15], second
    )
    assert results[0]["status"] == "solved", results[0]["line"]
    a, b = GaitLibrary.load(first), GaitLibrary.load(second)
    assert a.content_sha256() == b.content_sha256()
    assert json.loads(first.read_text())["content_sha256"] == a.content_sha256()
    # the files themselves differ: each gait's solver wall time
    assert a.gaits[0].solver["time_s"] != b.gaits[0].solver["time_s"]
    assert first.read_bytes() != second.read_bytes()
    r = subprocess.run(
        [sys.executable, "-m", "exotools.cli.main", "gait", "compare", str(first), str(second)],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert r.returncode == 0 and "(the same)" in r.stdout and "0.15 m/s: identical" in r.stdout


def test_every_module_a_build_imports_is_a_derived_source(cli_build):
    """The modules a real build imports (python -X importtime) are all in the derived list;
    so are the ones a hand-written list once missed."""
    imported = set()
    for line in cli_build[1].splitlines():
        m = re.match(r"import time:\s+\d+\s+\|\s+\d+\s+\|\s+(\S+)", line)
        if m and m.group(1).split(".")[0] in PROJECT:
            imported.add(m.group(1))
    assert {"gait_opt.transcription", "exotools.gait.library"} <= imported  # the trace works
    derived = set(sources("gait-build"))
    missing = sorted(m for m in imported if module_file(m).relative_to(ROOT) not in derived)
    assert not missing, f"gait build imports {missing}, not in exotools/build_sources.py's list"
    for path in ("exotools/constants.py", "exotools/conventions.py", "exotools/typed_config.py",
                 "exotools/paths.py", "exotools/__init__.py", "gait_opt/defaults.toml",
                 "models/atalante.toml", "models/patient.toml"):  # fmt: skip
        assert Path(path) in derived
    assert not any(p.parts[0] == "controllers" for p in derived)


@pytest.mark.skipif(shutil.which("make") is None, reason="needs make")
def test_touching_any_source_or_the_options_rebuilds_the_library(tmp_path):
    """`make -n -W FILE` (FILE pretended modified): the derived sources, the lock and the
    recipe's options make $(OUT)/library.json rebuild; nothing else does. Make's list is the
    derived one, whole (its database, `make -p`), so touching one file of each kind (a module
    of each package, each TOML file, the lock) shows the rule rebuilds on all of them."""
    out = tmp_path / "out"
    out.mkdir()
    makefile = (ROOT / "Makefile").read_text()
    args = re.search(r"^LIBRARY_ARGS := (.*)$", makefile, re.M).group(1)
    (out / "library.args").write_text(args + "\n")
    library = out / "library.json"
    library.write_text("{}\n")
    newest = max((ROOT / p).stat().st_mtime for p in [*sources("gait-build"), "constraints.txt"])
    os.utime(out / "library.args", (newest + 10, newest + 10))
    os.utime(library, (newest + 20, newest + 20))

    def dry_run(*extra: str) -> str:
        r = subprocess.run(
            ["make", "-n", "-C", str(ROOT), f"OUT={out}", f"PYTHON={sys.executable}",
             f"VENV={Path(sys.executable).parents[1]}", *extra, str(library)],
            capture_output=True, text=True, timeout=120,
        )  # fmt: skip
        assert r.returncode == 0, r.stderr
        return r.stdout

    derived = [*map(str, sources("gait-build")), "constraints.txt"]
    listed = re.search(r"^GAIT_SOURCES := (.*)$", dry_run("-p"), re.M).group(1).split()
    assert listed == derived
    assert "gait build" not in dry_run()  # up to date: the test can fail
    assert "gait build" not in dry_run("-W", "controllers/adaptive.py")
    one_of_each = {Path(p).parts[0]: p for p in derived if p.endswith(".py")}
    for path in [*one_of_each.values(), *(p for p in derived if not p.endswith(".py"))]:
        assert "gait build" in dry_run("-W", str(path)), f"touching {path} rebuilds nothing"
    assert "gait build" in dry_run("LIBRARY_ARGS=--velocities 0.1:0.2:0.05")


def test_imports_under_type_checking_never_count_at_any_depth():
    """`if TYPE_CHECKING:` blocks drop out of module bodies, functions and handlers, and
    their `else` stays."""
    tree = ast.parse(
        textwrap.dedent(
            """
            import typing
            from typing import TYPE_CHECKING
            if TYPE_CHECKING:
                import gait_opt.transcription
            else:
                import exotools.constants
            def f():
                if typing.TYPE_CHECKING:
                    import controllers.imu
                try:
                    import exotools.paths
                except ImportError:
                    if TYPE_CHECKING:
                        import controllers.adaptive
            """
        )
    )
    tree.body = _without_type_checking(tree.body)
    found = _imported(ast.walk(tree), "exotools.example", False)
    assert {"typing", "exotools.constants", "exotools.paths"} <= found
    assert not found & {"gait_opt.transcription", "controllers.imu", "controllers.adaptive"}
