"""The library's layers point one way (issue 23): no import cycle between its modules, no
library module importing the command line, and no private name used across modules.

Read from the source (``ast``), every import counted, inside functions too: an import
deferred into a function is still a dependency.
"""

from __future__ import annotations

import ast
from pathlib import Path

from thesis_lib import paths

PACKAGE = paths.ROOT / "thesis_lib"
#: modules outside the command layer allowed to import it, and why
COMMAND_USERS = {
    "thesis_lib.__main__": "the entry point of `python -m thesis_lib`",
    "thesis_lib.pipeline_deps": "tooling that reads which modules each stage's command runs",
}


def _modules() -> dict[str, Path]:
    out = {}
    for p in sorted(PACKAGE.rglob("*.py")):
        name = ".".join(p.relative_to(paths.ROOT).with_suffix("").parts)
        out[name.removesuffix(".__init__")] = p
    return out


MODULES = _modules()


def _is_command(name: str) -> bool:
    return name == "thesis_lib.cli" or name.startswith("thesis_lib.commands")


class _Scan(ast.NodeVisitor):
    """A module's thesis_lib imports, and its private names taken from other modules."""

    def __init__(self, name: str, path: Path):
        self.name = name
        self.package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        self.imports: set[str] = set()
        self.aliases: dict[str, str] = {}  # local name -> thesis_lib module
        self.private: list[str] = []

    def _resolve(self, node: ast.ImportFrom) -> str:
        if not node.level:
            return node.module or ""
        base = self.package.split(".")[: len(self.package.split(".")) - node.level + 1]
        return ".".join(base + ([node.module] if node.module else []))

    def visit_Import(self, node: ast.Import) -> None:
        for a in node.names:
            if a.name.startswith("thesis_lib"):
                self.imports.add(a.name)
                if a.asname:
                    self.aliases[a.asname] = a.name

    def visit_ImportFrom(self, node: ast.ImportFrom) -> None:
        mod = self._resolve(node)
        if not mod.startswith("thesis_lib"):
            return
        for a in node.names:
            full = f"{mod}.{a.name}"
            if full in MODULES:
                self.imports.add(full)
                self.aliases[a.asname or a.name] = full
            else:
                self.imports.add(mod)
                if a.name.startswith("_") and mod != self.name:
                    self.private.append(f"line {node.lineno}: from {mod} import {a.name}")

    def visit_Attribute(self, node: ast.Attribute) -> None:
        if (isinstance(node.value, ast.Name) and node.value.id in self.aliases
                and node.attr.startswith("_") and not node.attr.startswith("__")
                and self.aliases[node.value.id] != self.name):
            self.private.append(f"line {node.lineno}: {self.aliases[node.value.id]}."
                                f"{node.attr}")
        self.generic_visit(node)


def _scans() -> dict[str, _Scan]:
    out = {}
    for name, path in MODULES.items():
        s = _Scan(name, path)
        s.visit(ast.parse(path.read_text(encoding="utf-8"), filename=str(path)))
        s.imports = {m for m in s.imports if m in MODULES and m != name}
        out[name] = s
    return out


SCANS = _scans()


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def _package_parents(name: str) -> set[str]:
    parts = name.split(".")
    return {".".join(parts[:k]) for k in range(1, len(parts))}


def test_no_import_cycle_between_modules():
    # a package's __init__ importing its own submodules is not a cycle of layers
    graph = {n: {m for m in s.imports if n not in _package_parents(m)}
             for n, s in SCANS.items()}
    assert _cycles(graph) == []


def test_no_library_module_imports_the_command_line():
    bad = {n: sorted(m for m in s.imports if _is_command(m)) for n, s in SCANS.items()
           if not _is_command(n) and n not in COMMAND_USERS}
    assert {n: m for n, m in bad.items() if m} == {}


def test_no_private_name_is_used_across_modules():
    assert {n: s.private for n, s in SCANS.items() if s.private} == {}


def test_the_checks_see_what_they_check():
    """The scanner finds a cycle, a command import and a private import when there is one."""
    assert _cycles({"a": {"b"}, "b": {"a"}, "c": set()}) == [["a", "b"]]
    s = _Scan("thesis_lib.x", PACKAGE / "x.py")
    s.visit(ast.parse("from thesis_lib.sonar.fit import _dead_zone\n"
                      "from thesis_lib import trace\n"
                      "from thesis_lib.commands import map as m\n"
                      "def f():\n    return trace._secret, m.build\n"))
    assert "thesis_lib.commands.map" in s.imports
    assert [p.split(": ")[1] for p in s.private] == [
        "from thesis_lib.sonar.fit import _dead_zone", "thesis_lib.trace._secret"]
