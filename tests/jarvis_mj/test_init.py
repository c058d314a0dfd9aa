"""jarvis_mj's public surface: ``__all__`` resolves, has no duplicates, and covers every public
name that jarvis_mj/__init__.py re-exports."""

from __future__ import annotations

import ast
from pathlib import Path
from types import ModuleType

import jarvis_mj


def _imported_public_names(pkg: ModuleType) -> set[str]:
    """The public names bound by ``from ... import ...`` at the top of the package's __init__."""
    tree = ast.parse(Path(pkg.__file__ or "").read_text())
    names: set[str] = set()
    for node in tree.body:
        if isinstance(node, ast.ImportFrom) and node.module != "__future__":
            names |= {a.asname or a.name for a in node.names}
    return {n for n in names if not n.startswith("_")}


def test_every_name_in_all_resolves() -> None:
    missing = [name for name in jarvis_mj.__all__ if not hasattr(jarvis_mj, name)]
    assert not missing, f"jarvis_mj.__all__ names that jarvis_mj does not define: {missing}"


def test_all_has_no_duplicates() -> None:
    dupes = sorted({n for n in jarvis_mj.__all__ if jarvis_mj.__all__.count(n) > 1})
    assert not dupes, f"duplicated in jarvis_mj.__all__: {dupes}"


def test_every_public_import_is_exported() -> None:
    # jarvis_mj/__init__.py re-exports nothing today (only __version__); this keeps any
    # future ``from jarvis_mj.x import Y`` there honest.
    unexported = sorted(_imported_public_names(jarvis_mj) - set(jarvis_mj.__all__))
    assert not unexported, f"imported in jarvis_mj/__init__.py but not in __all__: {unexported}"
