"""The package's import graph has no cycle: neither between modules nor between its subpackages.

Every import counts, also those inside functions: a lazy import hides a cycle from the interpreter, not
from the reader who has to understand one module before the other.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"
PACKAGE = "bayesdrive"


def module_name(path: Path) -> str:
    parts = list(path.relative_to(SRC).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports(path: Path, modules: set[str]) -> set[str]:
    """The package's modules that `path` imports (a `from pkg import name` of a submodule counts as it)."""
    name = module_name(path)
    is_package = path.name == "__init__.py"
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = name.split(".")[: len(name.split(".")) - node.level + (1 if is_package else 0)]
                base = ".".join([*anchor, base] if base else anchor)
            found |= {base} | {f"{base}.{a.name}" for a in node.names}
    return {m for m in found if m in modules and m != name}


def graph(level: int | None = None) -> dict[str, set[str]]:
    """Module -> modules it imports; with `level`, names cut to that many parts (2: subpackages)."""
    paths = sorted(p for p in (SRC / PACKAGE).rglob("*.py"))
    modules = {module_name(p) for p in paths}
    cut = (lambda m: ".".join(m.split(".")[:level])) if level else (lambda m: m)
    edges: dict[str, set[str]] = {}
    for path in paths:
        src = cut(module_name(path))
        edges.setdefault(src, set()).update(cut(m) for m in imports(path, modules) if cut(m) != src)
    return edges


def cycle(edges: dict[str, set[str]]) -> list[str] | None:
    """One cycle of the graph as a path, or None (depth-first search with colours)."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(edges.get(node, ())):
            if state.get(nxt) == 1:
                return [*stack[stack.index(nxt) :], nxt]
            if nxt not in state and (found := visit(nxt)):
                return found
        state[node] = 2
        stack.pop()
        return None

    for node in sorted(edges):
        if node not in state and (found := visit(node)):
            return found
    return None


def test_the_modules_import_no_cycle() -> None:
    found = cycle(graph())
    assert found is None, " -> ".join(found)


def test_the_subpackages_import_no_cycle() -> None:
    edges = graph(level=2)
    edges.pop(PACKAGE, None)  # the package's own __init__ (a version string) is no subpackage
    found = cycle(edges)
    assert found is None, " -> ".join(found)


def test_the_checker_finds_a_planted_cycle() -> None:
    assert cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert cycle({"a": {"b"}, "b": set()}) is None


def test_the_analysis_and_conformal_layers_import_no_torch() -> None:
    """`python -m bayesdrive.analysis` reads finished jobs' files, and the conformal trackers run beside a
    car's predictor on arrays: numpy, not torch and the sampler."""
    code = (
        "import sys, bayesdrive.analysis.__main__, bayesdrive.analysis.ensemble, bayesdrive.analysis.report\n"
        "import bayesdrive.conformal\n"
        "print(sorted(m for m in sys.modules if m == 'torch' or m.startswith('torch.')))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
