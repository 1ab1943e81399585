"""Every pipeline stage's code dependencies, derived from its command's imports.

``dvc repro`` re-runs a stage when one of its ``deps`` changes, so a stage that lists too
few modules is silently skipped after a change, and one that lists too many re-runs for
nothing. This module computes, for every stage of ``dvc.yaml``, the library modules its
command can execute, and (``python -m thesis_lib.pipeline_deps --write``) writes them into
``dvc.yaml`` in place of the stage's hand-written ``thesis_lib/`` entries;
``tests/test_pipeline_deps.py`` fails when the two differ.

The rules, applied to the source text (nothing is imported except the command line's
parser, to find which module handles a subcommand):

- A stage's command runs ``thesis SUB [SUB2]`` (one or more times); each invocation runs
  :mod:`thesis_lib.cli` and the module whose function handles that subcommand. The other
  subcommands' modules only register their options, so they are not dependencies.
- ``thesis notebook run NAME`` also runs every module the notebook's code cells import.
- A module depends on every ``thesis_lib`` module it imports, at the top or inside a
  function (a superset of what one run executes, never a subset), on the packages'
  ``__init__.py`` files on the way, and on what it names in ``importlib.import_module``:
  a literal name, or every module under the constant prefix of an f-string.
- :mod:`thesis_lib.cli` itself depends only on what it imports (the subcommand modules it
  discovers are accounted for by the first rule).
"""

from __future__ import annotations

import ast
import json
import re
import shlex
import sys
from functools import cache
from pathlib import Path

import yaml

from thesis_lib import paths

PACKAGE = "thesis_lib"
CLI = f"{PACKAGE}.cli"
DVC_YAML = paths.ROOT / "dvc.yaml"


def module_file(name: str) -> Path | None:
    """The source file of the dotted module ``name`` inside the package, if it exists."""
    parts = name.split(".")
    if parts[0] != PACKAGE:
        return None
    base = paths.ROOT.joinpath(*parts)
    if base.with_suffix(".py").is_file():
        return base.with_suffix(".py")
    if (base / "__init__.py").is_file():
        return base / "__init__.py"
    return None


def module_name(path: Path) -> str:
    rel = path.resolve().relative_to(paths.ROOT).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _all_modules() -> list[str]:
    root = paths.ROOT / PACKAGE
    return sorted(module_name(p) for p in root.rglob("*.py") if "__pycache__" not in p.parts)


def _parents(name: str) -> list[str]:
    parts = name.split(".")
    return [".".join(parts[:k]) for k in range(1, len(parts))]


def _imported_names(tree: ast.AST, this: str, is_package: bool) -> set[str]:
    """Dotted names of the package's modules that ``tree`` imports or loads by name."""
    package = this if is_package else this.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            found.add(mod)
            found.update(f"{mod}.{a.name}" for a in node.names)  # submodules imported by name
        elif (isinstance(node, ast.Call) and node.args
              and getattr(node.func, "attr", getattr(node.func, "id", "")) == "import_module"):
            arg = node.args[0]
            if isinstance(arg, ast.Constant) and isinstance(arg.value, str):
                found.add(arg.value)
            elif isinstance(arg, ast.JoinedStr):
                prefix = ""
                for part in arg.values:
                    if isinstance(part, ast.Constant):
                        prefix += str(part.value)
                    elif (isinstance(part, ast.FormattedValue)
                          and getattr(part.value, "id", None) == "__name__" and not prefix):
                        prefix += this
                    else:
                        break
                if this == CLI:  # discovers the subcommands: the first rule covers them
                    continue
                if not prefix.startswith(PACKAGE + "."):
                    raise ValueError(f"{this}, line {node.lineno}: cannot tell which modules "
                                     "import_module loads; give them a constant prefix")
                found.update(m for m in _all_modules() if m.startswith(prefix) and m != this)
    return {n for n in found if n.split(".")[0] == PACKAGE and module_file(n) is not None}


@cache
def direct_imports(name: str) -> frozenset[str]:
    """The package modules that module ``name`` imports directly (with their parents)."""
    path = module_file(name)
    if path is None:
        raise KeyError(name)
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    found = _imported_names(tree, name, path.name == "__init__.py")
    for n in list(found):
        found.update(_parents(n))
    found.update(_parents(name))
    found.discard(name)
    return frozenset(found)


def closure(roots) -> set[str]:
    """Every package module reachable from ``roots`` by imports (roots included)."""
    seen: set[str] = set()
    todo = list(roots)
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        seen.add(name)
        for parent in _parents(name):
            todo.append(parent)
        todo.extend(direct_imports(name))
    return seen


def notebook_imports(path: Path) -> set[str]:
    """The package modules imported by a notebook's code cells (magics left out)."""
    nb = json.loads(path.read_text(encoding="utf-8"))
    lines = []
    for cell in nb.get("cells", []):
        if cell.get("cell_type") == "code":
            src = "".join(cell.get("source", []))
            lines += [ln for ln in src.splitlines() if not ln.lstrip().startswith(("%", "!"))]
    tree = ast.parse("\n".join(lines), filename=str(path))
    return _imported_names(tree, "__notebook__", False)


@cache
def _parser():
    from thesis_lib.cli import build_parser

    return build_parser()


def handler_module(words: list[str]) -> str:
    """The module whose function handles ``thesis WORDS...`` (``WORDS`` before any option)."""
    import argparse

    parser = _parser()
    for word in words:
        subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
        if not subs or word not in subs[0].choices:
            break
        parser = subs[0].choices[word]
    func = parser.get_default("func")
    if func is None:
        raise ValueError(f"'thesis {' '.join(words)}' names no subcommand")
    return func.__module__


def invocations(cmd: str) -> list[list[str]]:
    """The word lists after each ``thesis`` in a stage's shell command."""
    words = shlex.split(re.sub(r"[;|&]", " ; ", cmd))
    out = []
    for k, w in enumerate(words):
        if w == "thesis":
            rest = []
            for v in words[k + 1:]:
                if v == ";" or v.startswith("-") or "$" in v:
                    break
                rest.append(v)
            out.append(rest)
    return out


def stage_modules(cmd: str) -> set[str]:
    """Every package module the stage command ``cmd`` can run."""
    roots = set()
    for words in invocations(cmd):
        roots.add(CLI)
        roots.add(handler_module(words))
        if words[:2] == ["notebook", "run"] and len(words) > 2:
            roots |= notebook_imports(paths.NOTEBOOKS / f"{words[2]}.ipynb")
    return closure(roots)


def stages(dvc_yaml: Path = DVC_YAML) -> dict[str, dict]:
    """The stages of ``dvc.yaml`` by name (``foreach`` stages once, under their own name)."""
    doc = yaml.safe_load(dvc_yaml.read_text(encoding="utf-8"))
    out = {}
    for name, st in doc["stages"].items():
        out[name] = st["do"] if "foreach" in st else st
    return out


def module_path(name: str) -> str:
    return module_file(name).relative_to(paths.ROOT).as_posix()


def required(dvc_yaml: Path = DVC_YAML) -> dict[str, list[str]]:
    """For every stage, the sorted source files (relative paths) of the modules it runs."""
    return {name: sorted(module_path(m) for m in stage_modules(st["cmd"]))
            for name, st in stages(dvc_yaml).items() if "thesis " in st["cmd"]}


def declared(stage: dict) -> set[str]:
    """The package source files a stage's ``deps`` cover (folders expanded)."""
    files = set()
    for dep in stage.get("deps", []):
        if not (dep == PACKAGE or dep.startswith(PACKAGE + "/")):
            continue
        p = paths.ROOT / dep
        if p.is_dir():
            files |= {q.relative_to(paths.ROOT).as_posix() for q in p.rglob("*.py")
                      if "__pycache__" not in q.parts}
        else:
            files.add(dep)
    return files


def differences(dvc_yaml: Path = DVC_YAML) -> dict[str, tuple[list[str], list[str]]]:
    """Stages whose deps differ from their imports: ``{stage: (missing, superfluous)}``."""
    st = stages(dvc_yaml)
    out = {}
    for name, req in required(dvc_yaml).items():
        have = declared(st[name])
        missing, extra = sorted(set(req) - have), sorted(have - set(req))
        if missing or extra:
            out[name] = (missing, extra)
    return out


def rewrite(text: str, req: dict[str, list[str]]) -> str:
    """``dvc.yaml``'s text with each stage's ``thesis_lib/`` deps replaced by ``req``.

    Line based, so comments and layout stay; a stage's deps must be a plain block list
    (no YAML anchors or aliases).
    """
    lines = text.splitlines()
    out: list[str] = []
    stage = None
    k = 0
    while k < len(lines):
        line = lines[k]
        m = re.match(r"^  (\w[\w-]*):\s*$", line)
        if m:
            stage = m.group(1)
        dm = re.match(r"^(\s+)deps:\s*$", line)
        if dm and stage in req:
            out.append(line)
            k += 1
            items = []
            while k < len(lines) and re.match(rf"^{dm.group(1)}  - ", lines[k]):
                items.append(lines[k])
                k += 1
            indent = dm.group(1) + "  - "
            kept = [it for it in items
                    if not it[len(indent):].strip().startswith(PACKAGE)]
            out += kept + [indent + f for f in req[stage]]
            continue
        if re.match(r"^\s+deps:\s*[&*]", line) and stage in req:
            raise ValueError(f"stage {stage}: deps use a YAML anchor; write them out")
        out.append(line)
        k += 1
    return "\n".join(out) + "\n"


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv == ["--write"]:
        text = DVC_YAML.read_text(encoding="utf-8")
        new = rewrite(text, required())
        if new != text:
            DVC_YAML.write_text(new, encoding="utf-8")
            print("dvc.yaml: stage deps rewritten from the commands' imports")
        else:
            print("dvc.yaml: stage deps already match the commands' imports")
        return 0
    diff = differences()
    for name, (missing, extra) in diff.items():
        for f in missing:
            print(f"{name}: missing {f}")
        for f in extra:
            print(f"{name}: not imported {f}")
    print(f"{len(diff)} stages differ from their imports"
          + (" (fix: python -m thesis_lib.pipeline_deps --write)" if diff else ""))
    return 1 if diff else 0


if __name__ == "__main__":
    raise SystemExit(main())
