"""The arrows point one way: the model never imports the simulator, the simulator never imports
the model (so real sensors can feed the model, and the world stays model-free); experiments never
draw; no two modules, and no two top-level parts of predinav, import each other.

The first tests import for real (what a process loads); the others read every module's source
with ``ast``, so that an import hidden inside a function (a lazy one) counts as much as one at the
top. Imports under ``if TYPE_CHECKING:`` do not count (they never run). An import of a submodule
counts as an import of that submodule, not of the packages above it (import-linter's reading).
"""

from __future__ import annotations

import ast
import subprocess
import sys
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import pytest

import predinav

SRC = Path(predinav.__file__).resolve().parent


def _loaded(module: str) -> set[str]:
    code = (
        f"import sys, {module}\n"
        "print('\\n'.join(m for m in sys.modules if m.startswith('predinav.')))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return set(out.stdout.split())


@pytest.mark.parametrize(
    "module",
    [
        "predinav.model",
        "predinav.model.navigator",
        "predinav.model.recognition",
        "predinav.model.posegraph",
    ],
)
def test_model_does_not_import_the_simulator(module):
    loaded = _loaded(module)
    assert module in loaded
    assert not {m for m in loaded if m.startswith(("predinav.sim", "predinav.plotting"))}


@pytest.mark.parametrize("module", ["predinav.sim", "predinav.perception", "predinav.sim.generate"])
def test_simulator_does_not_import_the_model(module):
    loaded = _loaded(module)
    assert module in loaded
    assert not {m for m in loaded if m.startswith("predinav.model")}


# --------------------------------------------------------------------------------------------
# the static import graph
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Import:
    """One import statement's target module, where it is, and whether it runs at import time."""

    source: str
    target: str
    line: int
    lazy: bool
    """Inside a function (runs when the function is called, not when the module is imported)."""


def _module_name(path: Path) -> str:
    parts = ["predinav", *path.relative_to(SRC).with_suffix("").parts]
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


@cache
def _modules() -> dict[str, Path]:
    return {_module_name(p): p for p in sorted(SRC.rglob("*.py"))}


def _resolve(name: str) -> str | None:
    """The longest predinav module that ``name`` is or lies in (an attribute of it), or None."""
    known = _modules()
    while name and name not in known:
        name = name.rpartition(".")[0]
    return name or None


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _literal_import(node: ast.Call) -> str | None:
    """The module of ``importlib.import_module("...")`` / ``__import__("...")`` with a literal."""
    name = node.func.attr if isinstance(node.func, ast.Attribute) else getattr(node.func, "id", "")
    if name in ("import_module", "__import__") and node.args:
        arg = node.args[0]
        if isinstance(arg, ast.Constant) and isinstance(arg.value, str):
            return arg.value
    return None


def _imports_of(module: str) -> list[Import]:
    """Every predinav module that ``module``'s source imports, lazily or not."""
    found = []
    for i in _raw_imports(module):
        target = _resolve(i.target) if i.target.startswith("predinav") else None
        if target is not None and target != module:
            found.append(Import(module, target, i.line, i.lazy))
    return found


@cache
def _raw_imports(module: str) -> tuple[Import, ...]:
    """Every module name that ``module``'s source imports (any package), lazily or not."""
    path = _modules()[module]
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found: list[Import] = []

    def add(name: str | None, node: ast.AST, lazy: bool) -> None:
        if name:
            found.append(Import(module, name, node.lineno, lazy))

    def visit(node: ast.AST, lazy: bool) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and _is_type_checking(child.test):
                for stmt in child.orelse:
                    visit_node(stmt, lazy)
                continue
            visit_node(child, lazy)

    def visit_node(node: ast.AST, lazy: bool) -> None:
        if isinstance(node, ast.Import):
            for alias in node.names:
                add(alias.name, node, lazy)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                base = ".".join(up + ([node.module] if node.module else []))
            for alias in node.names:
                # ``from pkg import sub`` imports the submodule pkg.sub when there is one
                full = f"{base}.{alias.name}"
                add(full if full in _modules() else base, node, lazy)
        elif isinstance(node, ast.Call):
            add(_literal_import(node), node, lazy)
        visit(node, lazy or isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda))

    visit(ast.parse(path.read_text(encoding="utf-8"), str(path)), False)
    return tuple(found)


@cache
def _graph() -> dict[str, frozenset[str]]:
    return {m: frozenset(i.target for i in _imports_of(m)) for m in _modules()}


def _chain(graph: dict[str, frozenset[str]], start: str, goal: str) -> list[str] | None:
    """A chain of imports from ``start`` to ``goal`` (directly or through other modules), or
    None when ``start`` never imports ``goal``."""
    came_from: dict[str, str] = {}
    todo = [start]
    while todo:
        node = todo.pop(0)
        for nxt in sorted(graph.get(node, ())):
            if nxt in came_from or nxt == start:
                continue
            came_from[nxt] = node
            if nxt == goal:
                chain = [goal]
                while chain[-1] != start:
                    chain.append(came_from[chain[-1]])
                return chain[::-1]
            todo.append(nxt)
    return None


def _mutual(a: str, b: str) -> str | None:
    """How modules a and b import each other ("a -> ... -> b; b -> ... -> a"), or None."""
    graph = _graph()
    there, back = _chain(graph, a, b), _chain(graph, b, a)
    if there is None or back is None:
        return None
    return f"{' -> '.join(there)}; {' -> '.join(back)}"


def _cycles(graph: dict[str, frozenset[str]]) -> set[frozenset[str]]:
    """The strongly connected components of more than one node (Tarjan): each holds a cycle."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: set[frozenset[str]] = set()

    def connect(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                connect(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = set()
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.add(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.add(frozenset(comp))

    for v in sorted(graph):
        if v not in index:
            connect(v)
    return out


def _top(module: str) -> str:
    """The top-level part of predinav a module belongs to (predinav.model, predinav.cli, ...)."""
    return ".".join(module.split(".")[:2])


def _top_level_graph() -> dict[str, frozenset[str]]:
    edges: dict[str, set[str]] = {}
    for source, targets in _graph().items():
        for target in targets:
            if _top(source) != _top(target):
                edges.setdefault(_top(source), set()).add(_top(target))
    return {k: frozenset(v) for k, v in edges.items()}


def test_the_static_reader_sees_lazy_imports_and_skips_type_checking_blocks():
    # the reader itself, on a module whose imports are known: plotting.killian imports the
    # experiment's types under TYPE_CHECKING only; commands.dataset imports the experiment and
    # the plotting lazily, inside its functions
    assert "predinav.experiments.killian" not in _graph()["predinav.plotting.killian"]
    dataset = {i.target: i.lazy for i in _imports_of("predinav.commands.dataset")}
    assert dataset["predinav.experiments.killian"] is True
    assert dataset["predinav.plotting.killian"] is True
    graph = {"a": frozenset({"b"}), "b": frozenset({"c"}), "c": frozenset({"a"}), "d": frozenset()}
    assert _cycles(graph) == {frozenset("abc")}
    assert _chain(graph, "b", "a") == ["b", "c", "a"] and _chain(graph, "a", "d") is None


def test_experiments_never_import_plotting():
    # an experiment computes and writes data; its figures are drawn by the CLI (commands/)
    bad = {
        f"{i.source}:{i.line} imports {i.target}"
        for m in _modules()
        if m.startswith("predinav.experiments")
        for i in _imports_of(m)
        if i.target.startswith("predinav.plotting")
    }
    assert not bad


def test_only_plotting_and_commands_draw():
    # matplotlib (outside TYPE_CHECKING) in plotting/, which draws, and commands/, which saves
    bad = {
        f"{i.source}:{i.line} imports {i.target}"
        for m in _modules()
        if not m.startswith(("predinav.plotting", "predinav.commands"))
        for i in _raw_imports(m)
        if i.target.split(".")[0] == "matplotlib"
    }
    assert not bad
    assert any(i.target == "matplotlib.pyplot" for i in _raw_imports("predinav.commands.dataset"))


def test_the_two_kernel_modules_do_not_import_each_other():
    kernels, fast = "predinav.model.kernels", "predinav.model.fast_kernels"
    assert _mutual(kernels, fast) is None
    # the one factory lives in kernels.py (which imports the compiled kernels when asked for);
    # fast_kernels.py needs nothing from it
    assert _chain(_graph(), fast, kernels) is None


def test_viewer_state_and_viewer_tasks_do_not_import_each_other():
    assert _mutual("predinav.viewer.state", "predinav.viewer.tasks") is None


def test_gym_imports_the_viewer_only_lazily_for_rendering():
    # the environment drives the model itself; the viewer's window is for render() alone
    # (its import of predinav.viewer.state has a test of its own, below)
    bad = {
        f"{i.source}:{i.line} imports {i.target}" + (" (lazily)" if i.lazy else "")
        for m in _modules()
        if m.startswith("predinav.gym")
        for i in _imports_of(m)
        if i.target.startswith("predinav.viewer")
        and i.target != "predinav.viewer.state"
        and not (i.target == "predinav.viewer.app" and i.lazy)
    }
    assert not bad


def test_gym_does_not_import_viewer_state():
    bad = {
        f"{i.source}:{i.line} imports {i.target}"
        for m in _modules()
        if m.startswith("predinav.gym")
        for i in _imports_of(m)
        if i.target == "predinav.viewer.state"
    }
    assert not bad


# Import cycles that exist and are known, each with its reason. Every entry must still be a
# cycle (a stale entry fails), so the lists shrink as the cycles are removed.
ALLOWED_TOP_LEVEL_CYCLES: frozenset[frozenset[str]] = frozenset()
"""Between the top-level parts of predinav (predinav.model, predinav.sim, predinav.cli, ...):
none."""

ALLOWED_MODULE_CYCLES: frozenset[frozenset[str]] = frozenset(
    {
        # none: a cycle that must be lived with is listed here with its reason
    }
)
"""Between any two modules."""


def test_no_import_cycle_between_the_top_level_parts_of_predinav():
    cycles = _cycles(_top_level_graph())
    assert cycles - ALLOWED_TOP_LEVEL_CYCLES == set()
    assert ALLOWED_TOP_LEVEL_CYCLES - cycles == set(), "a listed cycle is gone: remove it"


def test_no_import_cycle_between_modules():
    cycles = _cycles(_graph())
    assert cycles - ALLOWED_MODULE_CYCLES == set()
    assert ALLOWED_MODULE_CYCLES - cycles == set(), "a listed cycle is gone: remove it"
