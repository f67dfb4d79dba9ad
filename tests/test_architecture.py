"""The shape of the code: layers, no import cycles, module and function sizes.

Every import in mgsim/ (module level and inside functions; type-checking-only imports
excepted) is read with ``ast``; a package may import only its own layer or the layers below.
"""

from __future__ import annotations

import ast
from collections import defaultdict
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "mgsim"

LAYERS: tuple[tuple[str, ...], ...] = (
    ("mgsim", "units", "interrupts", "atomic", "bundled", "threads", "text", "lazy"),
    ("physics",),
    ("scenario",),
    ("schedule",),
    ("model",),
    ("control", "secondary"),
    ("assembly",),
    ("series", "metrics", "protection"),
    ("results", "frequency", "switching_report"),
    ("engine", "resources"),
    (
        "results_file",
        "results_secondary",
        "results_switching",
        "results_genset",
        "results_read",
        "plots",
        "figure_set",
        "plot_rules",
        "plot_layout",
        "png_meta",
        "protection_plot",
        "switching_plot",
    ),
    ("analysis", "divergence", "sweep", "api", "stream", "acting"),
    ("diagnose", "inputs", "commands"),
    ("cli", "__main__"),
)
"""Top-level parts of mgsim, lowest first."""

RANK = {name: rank for rank, names in enumerate(LAYERS) for name in names}

LONG_FUNCTIONS = {
    # CLI commands: their bodies are the Typer option lists
    ("commands/run.py", "run"),
    ("commands/eig.py", "eig"),
    ("commands/sweep.py", "sweep"),
}
"""Functions allowed over 80 lines (declarative option lists)."""


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    skip: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            skip.update(id(n) for n in ast.walk(node))
    out: set[str] = set()
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("mgsim"):
            out.add(node.module)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names if a.name.startswith("mgsim"))
    return out


def _graph() -> dict[str, set[str]]:
    return {_module_name(p): _imports(p) for p in PACKAGE.rglob("*.py")}


def _part(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "mgsim"


def test_every_part_has_a_layer() -> None:
    parts = {_part(m) for m in _graph()}
    assert parts <= set(RANK), f"give these a layer: {sorted(parts - set(RANK))}"


def test_no_import_runs_up_a_layer() -> None:
    upward = [
        f"{mod} imports {dep}"
        for mod, deps in _graph().items()
        for dep in deps
        if RANK[_part(dep)] > RANK[_part(mod)]
    ]
    assert not upward, "\n".join(sorted(upward))


def test_no_import_cycles() -> None:
    graph = _graph()
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    cycles: list[list[str]] = []

    def visit(v: str) -> None:  # Tarjan's strongly connected components
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                cycles.append(comp)

    for v in sorted(graph):
        if v not in index:
            visit(v)
    assert not cycles, cycles


def test_the_control_registry_does_not_import_its_laws() -> None:
    assert not any(
        "consensus_fbl" in m or ".pi" in m for m in _imports(PACKAGE / "control/base.py")
    )


@pytest.mark.parametrize("path", sorted(PACKAGE.rglob("*.py")), ids=lambda p: p.name)
def test_modules_and_functions_are_small(path: Path) -> None:
    text = path.read_text(encoding="utf-8")
    assert len(text.splitlines()) <= 400, f"{path} has {len(text.splitlines())} lines"
    rel = path.relative_to(PACKAGE).as_posix()
    for node in ast.walk(ast.parse(text)):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            assert node.end_lineno is not None
            length = node.end_lineno - node.lineno + 1
            if (rel, node.name) not in LONG_FUNCTIONS:
                assert length <= 80, f"{rel}: {node.name} has {length} lines"


def test_no_hand_written_state_offsets_in_the_engine() -> None:
    """State addresses come from the StateLayout: no ``2 * n : 4 * n`` style slices."""
    offenders = defaultdict(list)
    for path in (PACKAGE / "engine").rglob("*.py"):
        for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            if "* n :" in line or ": 2 * n" in line or "4 * n]" in line:
                offenders[path.name].append(number)
    assert not offenders, dict(offenders)
