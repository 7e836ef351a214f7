"""The import rules of the layout.

The stages: model -> gait_opt -> gait library -> controllers/simulation -> stability, landing and
studies -> CLI. A module never imports a stage after its own (`FORBIDDEN`); the base files
(`exotools/*.py`: errors, typed configuration, paths, atomic writes, conventions) import no
stage at all; the modules of one package import each other without a circle; and no module
imports another package's private (`_name`) module or name. Every import counts, at module
level or in a function, but for those under `if TYPE_CHECKING:`, which never run.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("exotools", "gait_opt", "controllers")
#: the stage packages; the base files import none of them
STAGES = (
    "gait_opt",
    "controllers",
    "exotools.model",
    "exotools.gait",
    "exotools.simulation",
    "exotools.stability",
    "exotools.landing",
    "exotools.crosscheck",
    "exotools.studies",
    "exotools.cli",
)
#: for each group of modules, the packages it must never import (they are downstream of it)
FORBIDDEN = {
    "exotools/model": (
        "gait_opt",
        "controllers",
        "exotools.gait",
        "exotools.simulation",
        "exotools.stability",
        "exotools.landing",
        "exotools.crosscheck",
        "exotools.studies",
        "exotools.cli",
    ),
    "exotools/gait": (
        "gait_opt",
        "controllers",
        "exotools.simulation",
        "exotools.stability",
        "exotools.landing",
        "exotools.crosscheck",
        "exotools.studies",
        "exotools.cli",
    ),
    "gait_opt": (
        "controllers",
        "exotools.simulation",
        "exotools.stability",
        "exotools.landing",
        "exotools.crosscheck",
        "exotools.studies",
        "exotools.cli",
    ),
    "controllers": (
        "gait_opt",
        "exotools.simulation",
        "exotools.stability",
        "exotools.landing",
        "exotools.crosscheck",
        "exotools.studies",
        "exotools.cli",
    ),
    "exotools/simulation": (
        "gait_opt",
        "exotools.stability",
        "exotools.landing",
        "exotools.crosscheck",
        "exotools.studies",
        "exotools.cli",
    ),
    "exotools/stability": (
        "gait_opt",
        "exotools.landing",
        "exotools.crosscheck",
        "exotools.studies",
        "exotools.cli",
    ),
    "exotools/landing": (
        "gait_opt",
        "exotools.stability",
        "exotools.crosscheck",
        "exotools.studies",
        "exotools.cli",
    ),
    "exotools/crosscheck": ("gait_opt", "exotools.cli"),
    "exotools/studies": ("gait_opt", "exotools.cli"),
}


def _type_checking(node: ast.If) -> bool:
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def imports(path: Path) -> list[tuple[str, str | None]]:
    """(module, name) of each absolute import in `path` (name None for `import module`)."""
    found = []

    def walk(node: ast.AST) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and _type_checking(child):
                continue
            if isinstance(child, ast.Import):
                found.extend((a.name, None) for a in child.names)
            elif isinstance(child, ast.ImportFrom) and child.module and child.level == 0:
                found.extend((child.module, a.name) for a in child.names)
            walk(child)

    walk(ast.parse(path.read_text()))
    return found


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def project_modules() -> dict[str, Path]:
    return {module_name(p): p for pkg in PACKAGES for p in sorted((ROOT / pkg).rglob("*.py"))}


def package_of(module: str, modules: dict[str, Path]) -> str:
    return module if modules[module].name == "__init__.py" else module.rsplit(".", 1)[0]


def import_graph(modules: dict[str, Path]) -> dict[str, set[str]]:
    """Each project module -> the project modules it imports (`from pkg import module` counts
    as importing the module)."""
    graph = {}
    for name, path in modules.items():
        targets = set()
        for module, item in imports(path):
            target = f"{module}.{item}" if f"{module}.{item}" in modules else module
            if target in modules and target != name:
                targets.add(target)
        graph[name] = targets
    return graph


def within(name: str, prefixes) -> bool:
    return any(name == p or name.startswith(p + ".") for p in prefixes)


def test_no_module_imports_from_downstream():
    wrong = []
    for folder, forbidden in FORBIDDEN.items():
        files = sorted((ROOT / folder).rglob("*.py"))
        assert files, folder
        for path in files:
            for name, _ in imports(path):
                if within(name, forbidden):
                    wrong.append(f"{path.relative_to(ROOT)} imports {name}")
    assert wrong == []


def test_the_base_files_import_no_stage():
    base = sorted(p for p in (ROOT / "exotools").glob("*.py") if p.name != "__init__.py")
    assert {"errors.py", "typed_config.py", "paths.py"} <= {p.name for p in base}
    wrong = [
        f"{p.relative_to(ROOT)} imports {name}"
        for p in base
        for name, _ in imports(p)
        if within(name, STAGES)
    ]
    assert wrong == []


def strongly_connected(graph: dict[str, set[str]]) -> list[list[str]]:
    """The components of more than one module (Tarjan's algorithm)."""
    index, low, stack, on_stack, found = {}, {}, [], set(), []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in graph:
        if v not in index:
            visit(v)
    return found


def test_no_circle_within_a_package():
    modules = project_modules()
    graph = import_graph(modules)
    local = {
        m: {t for t in targets if package_of(t, modules) == package_of(m, modules)}
        for m, targets in graph.items()
    }
    assert strongly_connected(local) == []
    # the check finds a circle where there is one
    assert strongly_connected({"a.x": {"a.y"}, "a.y": {"a.z"}, "a.z": {"a.x"}}) == [
        ["a.x", "a.y", "a.z"]
    ]


def test_no_private_import_across_packages():
    modules = project_modules()
    files = {**modules, **{module_name(p): p for p in sorted((ROOT / "benchmarks").glob("*.py"))}}
    wrong = []
    for name, path in files.items():
        own = package_of(name, files) if name in modules else "benchmarks"
        for module, item in imports(path):
            target = f"{module}.{item}" if f"{module}.{item}" in modules else module
            if target not in modules or package_of(target, modules) == own:
                continue
            parts = [*target.split("."), *([item] if item and target == module else [])]
            if any(p.startswith("_") and not p.startswith("__") for p in parts):
                wrong.append(f"{path.relative_to(ROOT)} imports {module}.{item or ''}")
    assert wrong == []
