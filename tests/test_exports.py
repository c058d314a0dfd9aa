"""Each package's public surface: ``__all__`` resolves, has no duplicates, and covers every
public name its ``__init__.py`` re-exports (mink once exported names that did not exist)."""

from __future__ import annotations

import ast
import importlib
from pathlib import Path
from types import ModuleType

import pytest

PACKAGES = (
    "perception",
    "planner",
    "planner.grasp_set",
    "jarvis_mj",
    "jarvis_mj.sim",
    "jarvis_mj.robot",
    "jarvis_mj.robot.camera_check",
    "jarvis_mj.episode",
    "jarvis_mj.config",
    "jarvis_mj.batch",
    "jarvis_mj.ros",
)


def _imported_public_names(pkg: ModuleType) -> set[str]:
    """The public names bound by ``from ... import ...`` at the top of the package's __init__."""
    tree = ast.parse(Path(pkg.__file__ or "").read_text())
    names: set[str] = set()
    body = list(tree.body)
    for node in tree.body:  # a lazy package names its exports under `if TYPE_CHECKING:`
        if isinstance(node, ast.If) and ast.unparse(node.test) == "TYPE_CHECKING":
            body += node.body
    for node in body:
        if isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[0] in PACKAGES:
            names |= {a.asname or a.name for a in node.names}
    return {n for n in names if not n.startswith("_")}


@pytest.mark.parametrize("name", PACKAGES)
def test_every_name_in_all_resolves(name: str) -> None:
    pkg = importlib.import_module(name)
    missing = [n for n in pkg.__all__ if not hasattr(pkg, n)]
    assert not missing, f"{name}.__all__ names that {name} does not define: {missing}"


@pytest.mark.parametrize("name", PACKAGES)
def test_all_has_no_duplicates(name: str) -> None:
    exported = importlib.import_module(name).__all__
    dupes = sorted({n for n in exported if exported.count(n) > 1})
    assert not dupes, f"duplicated in {name}.__all__: {dupes}"


@pytest.mark.parametrize("name", PACKAGES)
def test_every_public_import_is_exported(name: str) -> None:
    pkg = importlib.import_module(name)
    imported = _imported_public_names(pkg)
    if name != "jarvis_mj":  # jarvis_mj's __init__ re-exports nothing yet (only __version__)
        assert imported, f"found no imports in {name}/__init__.py; the check would be vacuous"
    unexported = sorted(imported - set(pkg.__all__))
    assert not unexported, f"imported in {name}/__init__.py but not in __all__: {unexported}"


def test_old_flat_module_names_import_the_moved_modules() -> None:
    from jarvis_mj._moved import MOVED

    for old, new in MOVED.items():
        assert importlib.import_module(old) is importlib.import_module(new), old


def test_episode_package_reexports_the_loop_lazily() -> None:
    import jarvis_mj.episode as episode
    from jarvis_mj.episode import loop

    for name in episode.__all__:
        assert getattr(episode, name) is getattr(loop, name), name
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        _ = episode.nope  # type: ignore[attr-defined]
