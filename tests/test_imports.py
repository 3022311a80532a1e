"""No import cycle between robofarm's modules.

A cycle works or breaks depending on which module happens to be imported first (the second
one sees the first half-initialised), so it is a bug waiting for a new entry point. This
test reads every module under ``robofarm/`` with ``ast`` (following the symlinked
subpackages ``robofarm/db`` -> ``db/`` and the others, so every module has its
``robofarm.<...>`` name), builds the graph of the imports between them that run when a
module is imported, and asserts it has no cycle.

What counts as an edge, and why:

* ``import robofarm.x.y``, ``from robofarm.x import y`` and relative imports, at module
  level, in class bodies and under ``if``/``try``/``with``: they run at import time.
* ``from robofarm.pkg import name`` goes to ``robofarm.pkg.name`` if that is a module, else
  to ``robofarm.pkg`` (where ``name`` is defined or re-exported).
* A package's ``__init__`` importing its own submodules is an ordinary edge (package ->
  submodule); so a submodule importing from its own package's ``__init__`` is a cycle
  (import from the defining submodule instead).
* NOT edges: imports inside functions and methods, and inside ``if TYPE_CHECKING:``
  blocks. They do not run while a module is being imported (the CLI imports its
  subcommands lazily on purpose), so they cannot see a half-initialised module.
* A parent package that Python initialises on the way (``robofarm.db`` for
  ``import robofarm.db.queries``) is not an edge either: by then the parent is always in
  ``sys.modules``, and counting it would make every package's ``__init__`` that imports
  its submodules a cycle with each of them.
"""

from __future__ import annotations

import ast
import os
from collections.abc import Iterator, Mapping
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = "robofarm"


def module_files(root: Path, package: str) -> dict[str, Path]:
    """Every ``.py`` file under ``root / package`` by its dotted module name, following
    symlinked directories (``__init__.py`` names its package)."""
    out: dict[str, Path] = {}
    base = root / package
    for directory, subdirectories, files in os.walk(base, followlinks=True):
        subdirectories[:] = sorted(d for d in subdirectories if d != "__pycache__")
        parts = [package, *Path(directory).relative_to(base).parts]
        for file in sorted(files):
            if not file.endswith(".py"):
                continue
            stem = file[: -len(".py")]
            name = ".".join(parts if stem == "__init__" else [*parts, stem])
            out[name] = Path(directory) / file
    return out


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _import_time_statements(body: list[ast.stmt]) -> Iterator[ast.stmt]:
    """The statements of ``body`` that run when the module is imported: not the bodies of
    functions, nor of ``if TYPE_CHECKING:`` (its ``else`` does run)."""
    for node in body:
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            continue
        yield node
        if isinstance(node, ast.If):
            if not _is_type_checking(node.test):
                yield from _import_time_statements(node.body)
            yield from _import_time_statements(node.orelse)
        elif isinstance(node, ast.ClassDef | ast.With | ast.AsyncWith):
            yield from _import_time_statements(node.body)
        elif isinstance(node, ast.For | ast.AsyncFor | ast.While):
            yield from _import_time_statements(node.body)
            yield from _import_time_statements(node.orelse)
        elif isinstance(node, ast.Try | ast.TryStar):
            yield from _import_time_statements(node.body)
            for handler in node.handlers:
                yield from _import_time_statements(handler.body)
            yield from _import_time_statements(node.orelse)
            yield from _import_time_statements(node.finalbody)
        elif isinstance(node, ast.Match):
            for case in node.cases:
                yield from _import_time_statements(case.body)


def _imported(name: str, is_package: bool, node: ast.stmt) -> Iterator[str]:
    """The dotted names an import statement of module ``name`` asks for (maybe outside
    robofarm); ``from a import b`` gives ``a.b`` and ``a``, the caller keeps the module."""
    if isinstance(node, ast.Import):
        for alias in node.names:
            yield alias.name
    elif isinstance(node, ast.ImportFrom):
        if node.level:
            parts = name.split(".")
            # A package's own name is the base of ``from . import``; a module's is its parent.
            keep = len(parts) - node.level + (1 if is_package else 0)
            base = ".".join(parts[:keep] + ([node.module] if node.module else []))
        else:
            base = node.module or ""
        for alias in node.names:
            yield f"{base}.{alias.name}" if alias.name != "*" else base
            yield base


def import_graph(modules: Mapping[str, Path]) -> dict[str, set[str]]:
    """module -> the robofarm modules it imports at import time (see the module docstring)."""
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        is_package = path.name == "__init__.py"
        edges: set[str] = set()
        for node in _import_time_statements(tree.body):
            if not isinstance(node, ast.Import | ast.ImportFrom):
                continue
            asked = list(_imported(name, is_package, node))
            if isinstance(node, ast.ImportFrom):
                # pairs (base.name, base): the name if it is a module, else its base
                for full, base in zip(asked[::2], asked[1::2], strict=True):
                    target = full if full in modules else base
                    if target in modules:
                        edges.add(target)
            else:
                edges.update(target for target in asked if target in modules)
        edges.discard(name)  # ``from robofarm.db import x`` in db/__init__: no cycle
        graph[name] = edges
    return graph


def find_cycle(graph: Mapping[str, set[str]]) -> list[str] | None:
    """One cycle of ``graph`` as ``[a, b, ..., a]``, or None if it has none."""
    done: set[str] = set()
    for start in sorted(graph):
        if start in done:
            continue
        path = [start]
        on_path = {start}
        stack = [iter(sorted(graph.get(start, ())))]
        while stack:
            nxt = next(stack[-1], None)
            if nxt is None:
                stack.pop()
                done.add(path[-1])
                on_path.discard(path.pop())
            elif nxt in on_path:
                return [*path[path.index(nxt) :], nxt]
            elif nxt not in done:
                path.append(nxt)
                on_path.add(nxt)
                stack.append(iter(sorted(graph.get(nxt, ()))))
    return None


def test_every_module_is_found_through_the_symlinked_subpackages() -> None:
    modules = module_files(ROOT, PACKAGE)
    for name in ("robofarm.cli", "robofarm.db", "robofarm.worker.simulation", "robofarm.bench"):
        assert name in modules, name
    assert len(modules) > 50


def test_no_import_cycle() -> None:
    cycle = find_cycle(import_graph(module_files(ROOT, PACKAGE)))
    assert cycle is None, "import cycle: " + " -> ".join(cycle or [])


def _write(root: Path, files: Mapping[str, str]) -> None:
    for relative, text in files.items():
        path = root / relative
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")


def test_a_cycle_is_found_and_lazy_imports_are_not_edges(tmp_path: Path) -> None:
    _write(
        tmp_path,
        {
            "pkg/__init__.py": "from pkg.sub import f\n",
            "pkg/sub/__init__.py": "",
            "pkg/sub/a.py": (
                "from typing import TYPE_CHECKING\n"
                "if TYPE_CHECKING:\n    from pkg.sub import b\n"
                "def f() -> None:\n    import pkg.sub.b\n"
            ),
            "pkg/sub/b.py": "from . import a\nfrom .a import f\n",
        },
    )
    graph = import_graph(module_files(tmp_path, "pkg"))
    assert graph == {
        "pkg": {"pkg.sub"},
        "pkg.sub": set(),
        "pkg.sub.a": set(),
        "pkg.sub.b": {"pkg.sub.a"},
    }
    assert find_cycle(graph) is None
    # b -> a at import time, and now a -> b too (in a class body, which runs).
    (tmp_path / "pkg/sub/a.py").write_text("class C:\n    from pkg.sub.b import x\n")
    assert find_cycle(import_graph(module_files(tmp_path, "pkg"))) == [
        "pkg.sub.a",
        "pkg.sub.b",
        "pkg.sub.a",
    ]


@pytest.mark.parametrize(
    ("edit", "cycle"),
    [
        # a submodule importing from its own package's __init__, which imports it
        ("pkg/sub/a.py", ["pkg.sub", "pkg.sub.a", "pkg.sub"]),
        # the same through a relative ``from .. import``
        ("pkg/sub/b.py", ["pkg.sub", "pkg.sub.b", "pkg.sub"]),
    ],
)
def test_a_submodule_importing_its_package_init_is_a_cycle(
    tmp_path: Path, edit: str, cycle: list[str]
) -> None:
    _write(
        tmp_path,
        {
            "pkg/__init__.py": "",
            "pkg/sub/__init__.py": "from pkg.sub.a import x\nfrom .b import y\n",
            "pkg/sub/a.py": "x = 1\n",
            "pkg/sub/b.py": "y = 2\n",
        },
    )
    assert find_cycle(import_graph(module_files(tmp_path, "pkg"))) is None
    line = "from pkg.sub import y\n" if edit.endswith("a.py") else "from .. import sub\n"
    (tmp_path / edit).write_text(line + (tmp_path / edit).read_text())
    assert find_cycle(import_graph(module_files(tmp_path, "pkg"))) == cycle
