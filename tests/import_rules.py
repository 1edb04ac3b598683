"""The import rule of the package, checked on its source with :mod:`ast` (nothing is imported).

Stages import only down the data flow (``TIERS``, lowest first); packages in one tier do not
import each other; no two files import each other in a circle, whether the import is at the
top of a file or inside a function. Imports under ``if TYPE_CHECKING:`` never run, so they
count for the direction rule but not for cycles, except in a package's ``__init__.py``, whose
``TYPE_CHECKING`` imports are its lazy re-exports (:mod:`corobot_env.core.lazy`) and run on
first attribute access.
"""

from __future__ import annotations

import ast
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

#: The stages, lowest first. The package's own ``__init__.py`` counts as ``core``.
TIERS: tuple[tuple[str, ...], ...] = (
    ("core",),
    ("data",),
    ("fusion",),
    ("terrain",),
    ("worlds",),
    ("envs",),
    ("baselines",),
    ("evaluation", "hardware"),
    ("demo",),
    ("cli",),
)


@dataclass(frozen=True)
class Import:
    """One import statement's target, resolved to a module of the package."""

    source: str
    target: str
    line: int
    type_only: bool


def modules(root: Path) -> dict[str, Path]:
    """Dotted name → file, for every ``.py`` file under the package folder ``root``."""
    found: dict[str, Path] = {}
    for path in sorted(root.rglob("*.py")):
        parts = list(path.relative_to(root.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        found[".".join(parts)] = path
    return found


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _statements(tree: ast.AST, type_only: bool = False) -> Iterator[tuple[ast.stmt, bool]]:
    for node in ast.iter_child_nodes(tree):
        if isinstance(node, ast.If) and _is_type_checking(node.test):
            for child in node.body:
                yield child, True
                yield from _statements(child, True)
            for child in node.orelse:
                yield child, type_only
                yield from _statements(child, type_only)
            continue
        if isinstance(node, ast.stmt):
            yield node, type_only
        yield from _statements(node, type_only)


def imports(name: str, path: Path, known: dict[str, Path]) -> list[Import]:
    """The package-internal imports of module ``name`` (file ``path``)."""
    package = name.split(".")[0]
    is_init = path.name == "__init__.py"
    found: list[Import] = []
    for node, type_only in _statements(ast.parse(path.read_text(encoding="utf-8"))):
        targets: list[str] = []
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = name.split(".") if is_init else name.split(".")[:-1]
                base = base[: len(base) - (node.level - 1)]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            for alias in node.names:
                sub = f"{module}.{alias.name}"
                targets.append(sub if sub in known else module)
        for target in targets:
            if target.split(".")[0] != package:
                continue
            while target not in known and "." in target:
                target = target.rsplit(".", 1)[0]
            if target != name:
                found.append(Import(name, target, node.lineno, type_only and not is_init))
    return found


def tier_of(module: str, tiers: Sequence[Sequence[str]] = TIERS) -> tuple[int, str]:
    """``(tier index, stage)`` of a dotted module name; the package root is the lowest stage."""
    parts = module.split(".")
    stage = parts[1] if len(parts) > 1 else tiers[0][0]
    for i, tier in enumerate(tiers):
        if stage in tier:
            return i, stage
    raise LookupError(f"{module}: stage {stage!r} is in no tier of the import rule")


def upward(all_imports: list[Import], tiers: Sequence[Sequence[str]] = TIERS) -> list[str]:
    """Imports that go up the data flow, or sideways between stages of one tier."""
    bad = []
    for imp in all_imports:
        (ts, ss), (tt, st) = tier_of(imp.source, tiers), tier_of(imp.target, tiers)
        if tt > ts or (tt == ts and ss != st):
            bad.append(f"{imp.source}:{imp.line} imports {imp.target} ({ss} may not import {st})")
    return bad


def cycles(all_imports: list[Import]) -> list[list[str]]:
    """Sets of files that import each other in a circle (strongly connected parts of the graph)."""
    runtime = [imp for imp in all_imports if not imp.type_only]
    names = sorted({imp.source for imp in runtime} | {imp.target for imp in runtime})
    at = {name: i for i, name in enumerate(names)}
    rows = [at[imp.source] for imp in runtime]
    cols = [at[imp.target] for imp in runtime]
    graph = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(len(names), len(names)))
    _, labels = connected_components(graph, directed=True, connection="strong")
    parts = [
        sorted(n for n, label in zip(names, labels, strict=True) if label == k) for k in set(labels)
    ]
    return sorted(part for part in parts if len(part) > 1)


def check(root: Path, tiers: Sequence[Sequence[str]] = TIERS) -> list[str]:
    """Every breach of the rule in the package folder ``root``, as readable lines."""
    known = modules(root)
    found = [imp for name, path in known.items() for imp in imports(name, path, known)]
    problems = upward(found, tiers)
    problems += [f"import cycle: {' -> '.join(part)}" for part in cycles(found)]
    return problems
