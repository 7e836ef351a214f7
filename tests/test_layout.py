"""Imports flow one way: model -> gait_opt -> gait library -> controllers/simulation ->
stability and studies -> CLI."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: for each group of modules, the packages it must never import (they are downstream of it)
FORBIDDEN = {
    "exotools/model": (
        "gait_opt",
        "controllers",
        "exotools.gait",
        "exotools.simulation",
        "exotools.stability",
        "exotools.studies",
        "exotools.cli",
    ),
    "exotools/gait": (
        "gait_opt",
        "controllers",
        "exotools.simulation",
        "exotools.stability",
        "exotools.studies",
        "exotools.cli",
    ),
    "gait_opt": (
        "controllers",
        "exotools.simulation",
        "exotools.stability",
        "exotools.studies",
        "exotools.cli",
    ),
    "controllers": (
        "gait_opt",
        "exotools.simulation",
        "exotools.stability",
        "exotools.studies",
        "exotools.cli",
    ),
    "exotools/simulation": ("gait_opt", "exotools.stability", "exotools.studies", "exotools.cli"),
    "exotools/stability": ("gait_opt", "exotools.studies", "exotools.cli"),
    "exotools/studies": ("gait_opt", "exotools.cli"),
}


def imported(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
    return names


def test_no_module_imports_from_downstream():
    wrong = []
    for folder, forbidden in FORBIDDEN.items():
        files = sorted((ROOT / folder).rglob("*.py"))
        assert files, folder
        for path in files:
            for name in imported(path):
                if any(name == f or name.startswith(f + ".") for f in forbidden):
                    wrong.append(f"{path.relative_to(ROOT)} imports {name}")
    assert wrong == []
