"""The project's modules import each other without cycles: the module-level imports between
``perception``, ``planner`` and ``jarvis_mj`` modules form a directed acyclic graph (imports
inside functions and under ``TYPE_CHECKING`` are not module-level and are left out), and
``perception`` and ``planner`` never import ``jarvis_mj`` (data flows one way)."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("perception", "planner", "jarvis_mj")


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py")}


def _edges(name: str, path: Path, known: set[str]) -> set[str]:
    out: set[str] = set()
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            # `from a import b` names the submodule a.b when there is one
            targets = [f"{node.module}.{a.name}" for a in node.names] + [node.module]
        else:
            continue
        out |= {t for t in targets if t in known and t != name}
    return out


def _graph() -> dict[str, set[str]]:
    mods = _modules()
    known = set(mods)
    graph = {}
    for name, path in mods.items():
        edges = _edges(name, path, known)
        # `from a import b` with a.b a module depends on a.b, not on a's __init__ as well
        graph[name] = {
            e for e in edges if not any(o.startswith(e + ".") and o in edges for o in edges)
        }
    return graph


def _find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(n: str) -> list[str] | None:
        state[n] = 1
        stack.append(n)
        for m in sorted(graph[n]):
            if state.get(m) == 1:
                return [*stack[stack.index(m) :], m]
            if m not in state and (c := visit(m)):
                return c
        stack.pop()
        state[n] = 2
        return None

    for n in sorted(graph):
        if n not in state and (c := visit(n)):
            return c
    return None


def test_module_imports_have_no_cycle() -> None:
    graph = _graph()
    assert len(graph) > 60 and sum(map(len, graph.values())) > 150, "the graph looks empty"
    cycle = _find_cycle(graph)
    assert cycle is None, "import cycle: " + " -> ".join(cycle or [])


def test_the_cycle_finder_finds_a_cycle() -> None:
    assert _find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _find_cycle({"a": {"b"}, "b": set()}) is None


def test_perception_and_planner_never_import_jarvis_mj() -> None:
    graph = _graph()
    bad = sorted(
        f"{n} -> {m}"
        for n, ms in graph.items()
        if not n.startswith("jarvis_mj")
        for m in ms
        if m.startswith("jarvis_mj")
    )
    assert not bad, bad
