"""No module writes another object's private state or replaces another object's methods.

Ruff has no rule for it, so this reads every module of ``src/predinav`` with ``ast``:

- ``X._name = ...``, ``X._name += ...``, ``del X._name``, ``setattr(X, "_name", ...)`` where X is
  not ``self`` or ``cls``: a private name belongs to its class. Allowed when the same module
  assigns ``self._name`` or ``cls._name`` itself (a class writing its own kind's state, as a
  copy constructor does); dunders (``__doc__``) are not private names.
- ``X.name = ...`` / ``del X.name`` / ``setattr(X, "name", ...)`` where ``name`` is a method of
  a predinav class and nowhere a data attribute (never assigned through ``self`` or ``cls``, not
  a class-level field, not a property): replacing a method on a live instance (monkey-patching)
  changes it for every other holder of the object, and no one can see it from the class.
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from functools import cache
from pathlib import Path

import predinav

SRC = Path(predinav.__file__).resolve().parent
OWN = {"self", "cls"}
SETTERS = {"setattr", "delattr", "object.__setattr__", "object.__delattr__"}


@cache
def _trees() -> dict[str, ast.Module]:
    return {
        str(p.relative_to(SRC.parent)): ast.parse(p.read_text(encoding="utf-8"), str(p))
        for p in sorted(SRC.rglob("*.py"))
    }


def _flat(target: ast.expr) -> Iterator[ast.expr]:
    """The single targets of an assignment target (tuples and starred names unpacked)."""
    if isinstance(target, ast.Tuple | ast.List):
        for elt in target.elts:
            yield from _flat(elt)
    elif isinstance(target, ast.Starred):
        yield from _flat(target.value)
    else:
        yield target


def _writes(tree: ast.Module) -> Iterator[tuple[int, ast.expr, str, str]]:
    """(line, object, attribute name, how) of every attribute write in a module."""
    for node in ast.walk(tree):
        if isinstance(node, ast.Assign | ast.Delete):
            targets = node.targets
        elif isinstance(node, ast.AugAssign | ast.AnnAssign):
            targets = [node.target]
        else:
            targets = []
        for target in targets:
            for t in _flat(target):
                if isinstance(t, ast.Attribute):
                    how = "del" if isinstance(node, ast.Delete) else "="
                    yield node.lineno, t.value, t.attr, how
        if (
            isinstance(node, ast.Call)
            and ast.unparse(node.func) in SETTERS
            and len(node.args) >= 2
            and isinstance(node.args[1], ast.Constant)
            and isinstance(node.args[1].value, str)
        ):
            yield node.lineno, node.args[0], node.args[1].value, ast.unparse(node.func)


def _is_own(obj: ast.expr) -> bool:
    return isinstance(obj, ast.Name) and obj.id in OWN


def _is_private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


@cache
def _methods_and_data() -> tuple[dict[str, set[str]], set[str]]:
    """Plain methods of predinav classes (name -> where), and every name used as data."""
    methods: dict[str, set[str]] = {}
    data: set[str] = set()
    for path, tree in _trees().items():
        for cls in (n for n in ast.walk(tree) if isinstance(n, ast.ClassDef)):
            for stmt in cls.body:
                if isinstance(stmt, ast.FunctionDef | ast.AsyncFunctionDef):
                    decorators = " ".join(ast.unparse(d) for d in stmt.decorator_list)
                    if "property" in decorators or "setter" in decorators:
                        data.add(stmt.name)
                    else:
                        methods.setdefault(stmt.name, set()).add(f"{path}:{cls.name}")
                elif isinstance(stmt, ast.AnnAssign) and isinstance(stmt.target, ast.Name):
                    data.add(stmt.target.id)
                elif isinstance(stmt, ast.Assign):
                    data.update(
                        t.id for tg in stmt.targets for t in _flat(tg) if isinstance(t, ast.Name)
                    )
        data.update(name for _, obj, name, _ in _writes(tree) if _is_own(obj))
    return methods, data


def _foreign_private_writes() -> list[str]:
    found = []
    for path, tree in _trees().items():
        writes = list(_writes(tree))
        own = {name for _, obj, name, _ in writes if _is_own(obj)}
        for line, obj, name, how in writes:
            if not _is_own(obj) and _is_private(name) and name not in own:
                found.append(f"{path}:{line}: {how} {ast.unparse(obj)}.{name}")
    return found


def _method_replacements() -> list[str]:
    methods, data = _methods_and_data()
    found = []
    for path, tree in _trees().items():
        for line, obj, name, how in _writes(tree):
            if not _is_own(obj) and name in methods and name not in data:
                where = ", ".join(sorted(methods[name]))
                found.append(f"{path}:{line}: {how} {ast.unparse(obj)}.{name} (method of {where})")
    return found


def test_the_scan_finds_what_it_is_meant_to_find():
    # the scan itself, on source with one case of each kind and the allowed look-alikes
    tree = ast.parse(
        "class A:\n"
        "    def __init__(self):\n"
        "        self._mine = 1\n"
        "        self.size = 2\n"
        "    def go(self):\n"
        "        return 1\n"
        "    @property\n"
        "    def shown(self):\n"
        "        return 3\n"
        "def f(a, b):\n"
        "    a._theirs = 1\n"
        "    b._mine = 2\n"
        "    a.go = len\n"
        "    a.size = 3\n"
        "    a.__doc__ = ''\n"
        "    setattr(a, '_hidden', 4)\n"
        "    del a.go\n"
    )
    writes = [(line, ast.unparse(obj), name, how) for line, obj, name, how in _writes(tree)]
    assert (11, "a", "_theirs", "=") in writes and (16, "a", "_hidden", "setattr") in writes
    assert (17, "a", "go", "del") in writes and (3, "self", "_mine", "=") in writes
    private = [
        name for _, obj, name, _ in _writes(tree) if not _is_own(obj) and _is_private(name)
    ]
    assert private == ["_theirs", "_mine", "_hidden"]  # _mine is then allowed: A's own
    assert not _is_private("__doc__")
    methods, data = _methods_and_data()
    assert "neighbours" in methods and "step" in methods  # NavigationGraph's, Navigator's
    assert {"params", "graph"} <= data  # assigned through self: data, not methods


def test_no_module_writes_another_objects_private_names():
    assert _foreign_private_writes() == []


def test_no_module_replaces_another_objects_methods():
    assert _method_replacements() == []
