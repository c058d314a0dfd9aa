"""perception's public surface: ``__all__`` resolves, has no duplicates, and covers every
public name that perception/__init__.py re-exports."""

from __future__ import annotations

import ast
from pathlib import Path
from types import ModuleType

import perception


def _imported_public_names(pkg: ModuleType) -> set[str]:
    """The public names bound by ``from ... import ...`` at the top of the package's __init__."""
    tree = ast.parse(Path(pkg.__file__ or "").read_text())
    names: set[str] = set()
    for node in tree.body:
        if isinstance(node, ast.ImportFrom) and node.module != "__future__":
            names |= {a.asname or a.name for a in node.names}
    return {n for n in names if not n.startswith("_")}


def test_every_name_in_all_resolves() -> None:
    missing = [name for name in perception.__all__ if not hasattr(perception, name)]
    assert not missing, f"perception.__all__ names that perception does not define: {missing}"


def test_all_has_no_duplicates() -> None:
    dupes = sorted({n for n in perception.__all__ if perception.__all__.count(n) > 1})
    assert not dupes, f"duplicated in perception.__all__: {dupes}"


def test_every_public_import_is_exported() -> None:
    imported = _imported_public_names(perception)
    assert imported, "found no imports in perception/__init__.py; the check would be vacuous"
    unexported = sorted(imported - set(perception.__all__))
    assert not unexported, f"imported in perception/__init__.py but not in __all__: {unexported}"
