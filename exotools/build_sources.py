"""The project files that a command reads: its modules (by their imports) and the TOML files
they name. `make` derives the nominal library's dependencies from it, so that a change to any
of them rebuilds the library; nothing is listed by hand.

Stdlib only, and run as a file (`python3 exotools/build_sources.py gait-build`), so that it
works before the virtual environment exists. The imports are read from the source (no module
is imported), in three ways:

- the dispatch modules (the CLI's sub-command modules and its main): the module body, the
  functions that build the parser (`register`, `main`, `build_parser`) and the module's
  functions they call, and for the entry function's module that function too. What they
  import at module level counts in the second way, what the entry function's module
  imports, in the third;
- modules the dispatch code imports: their module body (what runs on import);
- modules the entry function reaches: all of their imports, at module level and in their
  functions (an over-approximation: an import in a function the command never calls counts).

Imports under `if TYPE_CHECKING:` never run, and do not count.

Every parent package of a module counts too (its `__init__.py` runs first). A TOML file counts
when a reached module names it in a string (`"defaults.toml"`), beside that module or in
models/. tests/test_build_sources.py checks the list against the modules a real build imports.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: the import packages of the project, and where `models` lives
PACKAGES = {"exotools": "exotools", "gait_opt": "gait_opt", "controllers": "controllers"}
MODELS_DIR = ROOT / "models"
#: the functions of a dispatch module that run for every command
DISPATCH_FUNCTIONS = ("register", "main", "build_parser")
#: the entry points make knows, by name: module and function
ENTRY_POINTS = {"gait-build": ("exotools.cli.gait_cmd", "run_build")}


def module_file(module: str) -> Path | None:
    """The source file of a project module (None: not a project module)."""
    if module.split(".")[0] not in PACKAGES:
        return None
    path = ROOT.joinpath(*module.split("."))
    if (path / "__init__.py").is_file():
        return path / "__init__.py"
    return path.with_suffix(".py") if path.with_suffix(".py").is_file() else None


def _imported(nodes, module: str, is_package: bool) -> set[str]:
    """The modules (and `package.name` candidates) that the import statements among `nodes`
    name, relative imports resolved."""
    found = set()
    for node in nodes:
        if isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = module.split(".") if is_package else module.split(".")[:-1]
                parts = parts[: len(parts) - (node.level - 1)]
                base = ".".join([*parts, base] if base else parts)
            found.add(base)
            found |= {f"{base}.{alias.name}" for alias in node.names}
    return found


def _body_nodes(tree: ast.Module, functions: tuple[str, ...] = ()) -> list[ast.AST]:
    """The nodes that run on import (the module body, class bodies without their methods), and
    every node of the named top-level functions and of the module's functions they call."""
    defs = {
        node.name: node
        for node in tree.body
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef)
    }
    nodes: list[ast.AST] = []
    todo = [
        node for node in tree.body if not isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef)
    ]
    while todo:
        node = todo.pop()
        nodes.append(node)
        todo += [
            child
            for child in ast.iter_child_nodes(node)
            if not isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda)
        ]
    called, pending = set(), [n for n in functions if n in defs]
    while pending:
        name = pending.pop()
        if name in called:
            continue
        called.add(name)
        for node in ast.walk(defs[name]):
            nodes.append(node)
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Name):
                pending += [node.func.id] if node.func.id in defs else []
    return nodes


def _is_type_checking(test: ast.expr) -> bool:
    name = test.id if isinstance(test, ast.Name) else getattr(test, "attr", None)
    return name == "TYPE_CHECKING"


def _without_type_checking(statements: list[ast.stmt]) -> list[ast.stmt]:
    """The statements with every `if TYPE_CHECKING:` block dropped (its `else` kept), in
    nested blocks too: what they import is for type checkers, never run. Only statement lists
    are visited, not expressions, which keeps it cheap (make runs this on every call)."""
    kept: list[ast.stmt] = []
    for node in statements:
        if isinstance(node, ast.If) and _is_type_checking(node.test):
            kept += _without_type_checking(node.orelse)
            continue
        for field in ("body", "orelse", "finalbody"):
            block = getattr(node, field, None)
            if isinstance(block, list):
                setattr(node, field, _without_type_checking(block))
        for part in (*getattr(node, "handlers", ()), *getattr(node, "cases", ())):
            part.body = _without_type_checking(part.body)
        kept.append(node)
    return kept


def _toml_names(nodes) -> set[str]:
    return {
        node.value
        for node in nodes
        if isinstance(node, ast.Constant)
        and isinstance(node.value, str)
        and node.value.endswith(".toml")
        and "/" not in node.value
        and " " not in node.value
    }


def sources(entry: str) -> list[Path]:
    """The files (relative to the checkout) that the entry point `entry` (a key of
    ENTRY_POINTS) reads: its modules and their TOML files, sorted."""
    try:
        entry_module, entry_function = ENTRY_POINTS[entry]
    except KeyError:
        raise SystemExit(
            f"unknown entry point {entry!r} (known: {', '.join(sorted(ENTRY_POINTS))})"
        ) from None
    dispatch_package = entry_module.rsplit(".", 1)[0]
    modes: dict[str, str] = {}  # module -> the strongest way it was read
    rank = {"body": 0, "dispatch": 1, "full": 2}
    files: set[Path] = set()
    todo = [(entry_module, "dispatch"), (f"{dispatch_package}.main", "dispatch")]
    while todo:
        module, mode = todo.pop()
        path = module_file(module)
        if path is None:
            continue
        if module.startswith(dispatch_package + ".") and mode == "body":
            mode = "dispatch"
        if module in modes and rank[modes[module]] >= rank[mode]:
            continue
        modes[module] = mode
        files.add(path)
        parts = module.split(".")
        todo += [(".".join(parts[:i]), "body") for i in range(1, len(parts))]
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        tree.body = _without_type_checking(tree.body)
        every_node = list(ast.walk(tree))
        is_package = path.name == "__init__.py"
        if mode == "full":
            todo += [(m, "full") for m in sorted(_imported(every_node, module, is_package))]
        elif mode == "body":
            todo += [(m, "body") for m in sorted(_imported(_body_nodes(tree), module, is_package))]
        else:  # a dispatch module: what builds the parser, and the entry function
            body = _imported(_body_nodes(tree), module, is_package)
            todo += [(m, "full" if module == entry_module else "body") for m in sorted(body)]
            parser = _imported(_body_nodes(tree, DISPATCH_FUNCTIONS), module, is_package)
            todo += [(m, "body") for m in sorted(parser)]
            if module == entry_module:
                entry = _imported(_body_nodes(tree, (entry_function,)), module, is_package)
                todo += [(m, "full") for m in sorted(entry)]
        for name in _toml_names(every_node):
            for folder in (path.parent, MODELS_DIR):
                if (folder / name).is_file():
                    files.add(folder / name)
    return sorted(p.relative_to(ROOT) for p in files)


def main(argv: list[str]) -> int:
    """Print the sources of each entry point named, one path a line."""
    if not argv:
        print(f"usage: python3 {Path(__file__).name} ENTRY ({', '.join(ENTRY_POINTS)})")
        return 2
    for entry in argv:
        print("\n".join(str(p) for p in sources(entry)))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
