"""Lazy re-exports for a package's ``__init__``: listed once, typed for mypy, imported on use.

A package lists the names it re-exports lazily as ordinary imports under
``if TYPE_CHECKING:``, so mypy (and an editor) sees their real types, then asks this module
for the ``__getattr__`` that imports them on first access::

    from typing import TYPE_CHECKING

    from corobot_env.core.lazy import lazy_exports

    if TYPE_CHECKING:
        from corobot_env.worlds.load import load_world

    __getattr__, __dir__ = lazy_exports(__name__, __file__)
    __all__ = ["load_world"]

:func:`lazy_exports` reads that block from the package's own source (``ast``, nothing is
imported), so the names are written in one place. ``import corobot_env.worlds`` stays cheap;
``corobot_env.worlds.load_world`` imports :mod:`corobot_env.worlds.load` the first time.
"""

from __future__ import annotations

import ast
import importlib
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

__all__ = ["lazy_exports", "type_checking_imports"]


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def type_checking_imports(package: str, source: str) -> dict[str, tuple[str, str]]:
    """``{exported name: (module, attribute)}`` of the ``if TYPE_CHECKING:`` imports in ``source``.

    ``package`` is the dotted name of the package whose ``__init__`` ``source`` is (relative
    imports resolve against it). Only ``from module import name [as alias]`` lines count.
    """
    found: dict[str, tuple[str, str]] = {}
    for node in ast.parse(source).body:
        if not (isinstance(node, ast.If) and _is_type_checking(node.test)):
            continue
        for stmt in node.body:
            if not isinstance(stmt, ast.ImportFrom):
                continue
            base = package.split(".")[: len(package.split(".")) - max(stmt.level - 1, 0)]
            module = ".".join(base + [stmt.module or ""]) if stmt.level else str(stmt.module)
            for alias in stmt.names:
                found[alias.asname or alias.name] = (module.rstrip("."), alias.name)
    return found


def lazy_exports(
    package: str, init_file: str
) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """``(__getattr__, __dir__)`` for the package ``package`` (``init_file``: its ``__init__``).

    ``__getattr__`` imports a name's module on first access and keeps that module's names in
    the package's namespace (later accesses are plain attribute reads); any other name raises
    ``AttributeError`` naming the package.
    """
    table = type_checking_imports(package, Path(init_file).read_text(encoding="utf-8"))

    def __getattr__(name: str) -> Any:  # noqa: N807 (the module hook's name)
        try:
            module, attribute = table[name]
        except KeyError:
            raise AttributeError(f"module {package!r} has no attribute {name!r}") from None
        loaded = importlib.import_module(module)
        # Bind every name this module provides: importing a submodule binds its own name on
        # the package (``rl.train`` the module), which must not hide a function of that name.
        for other, (source, attr) in table.items():
            if source == module:
                setattr(sys.modules[package], other, getattr(loaded, attr))
        return getattr(loaded, attribute)

    def __dir__() -> list[str]:  # noqa: N807
        return sorted(set(vars(sys.modules[package])) | set(table))

    return __getattr__, __dir__
