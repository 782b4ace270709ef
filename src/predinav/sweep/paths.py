"""Parameters named by their dotted path in the frozen parameter dataclasses.

``grid_modules.0.spacing`` walks ``NavigatorParams.grid_modules[0].spacing``; a number names an
item of a tuple of dataclasses. A path is checked against the dataclasses' fields and type hints
(not against a list kept here), so that a field added to the model can be swept at once and a
misspelt one fails before anything runs.
"""

from __future__ import annotations

import dataclasses
import math
import types
from typing import Any, Literal, Union, get_args, get_origin, get_type_hints

NONE = "none"
"""TOML has no null: the string "none" stands for None where a parameter may be None."""


class PathError(ValueError):
    """A dotted path or a value does not fit the parameter dataclasses; the message says why
    (the caller adds the spec key)."""


def _fields(obj: Any) -> dict[str, Any]:
    """The public fields of a dataclass instance and their resolved type hints."""
    hints = get_type_hints(type(obj))
    return {f.name: hints[f.name] for f in dataclasses.fields(obj) if not f.name.startswith("_")}


def leaf_hint(root: Any, path: str) -> Any:
    """The type hint of the parameter at ``path`` under the dataclass instance ``root``.

    Tuple indices are checked against ``root`` itself (``grid_modules.1`` needs two modules).
    """
    parts = path.split(".")
    if not all(parts):
        raise PathError(f"malformed parameter path {path!r}")
    obj, hint = root, type(root)
    walked: list[str] = []
    for part in parts:
        here = ".".join(walked) or type(root).__name__
        if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
            fields = _fields(obj)
            if part not in fields:
                raise PathError(
                    f"unknown parameter {part!r} in {here} ({type(obj).__name__} has: "
                    f"{', '.join(fields)})"
                )
            obj, hint = getattr(obj, part), fields[part]
        elif isinstance(obj, tuple) and obj and dataclasses.is_dataclass(obj[0]):
            if not part.isdigit() or int(part) >= len(obj):
                raise PathError(
                    f"{here} is a tuple of {len(obj)} {type(obj[0]).__name__}: name an index "
                    f"0-{len(obj) - 1}, not {part!r}"
                )
            obj, hint = obj[int(part)], type(obj[int(part)])
        else:
            raise PathError(f"{here} is a value, it has no {part!r}")
        walked.append(part)
    if dataclasses.is_dataclass(obj) or (
        isinstance(obj, tuple) and obj and dataclasses.is_dataclass(obj[0])
    ):
        raise PathError(f"{path} is a group of parameters: name one of its fields")
    return hint


def coerce(value: Any, hint: Any) -> Any:
    """``value`` (as TOML gives it) converted to the type ``hint``, or PathError saying what was
    expected. bool and int are kept apart (TOML's ``true`` is no number), ints become floats
    where a float is expected, lists become tuples, "none" is None where None is allowed."""
    origin, args = get_origin(hint), get_args(hint)
    if hint is bool:
        if isinstance(value, bool):
            return value
        raise PathError(f"expected true or false, got {value!r}")
    if hint is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        raise PathError(f"expected an integer, got {value!r}")
    if hint is float:
        if isinstance(value, int | float) and not isinstance(value, bool):
            if not math.isfinite(value):
                raise PathError(f"expected a finite number, got {value!r}")
            return float(value)
        raise PathError(f"expected a number, got {value!r}")
    if hint is str:
        if isinstance(value, str):
            return value
        raise PathError(f"expected a string, got {value!r}")
    if origin is Literal:
        if value in args and type(value) in {type(a) for a in args}:
            return value
        raise PathError(f"expected one of {', '.join(repr(a) for a in args)}, got {value!r}")
    if origin in (Union, types.UnionType):
        options = [a for a in args if a is not type(None)]
        if type(None) in args and value == NONE:
            return None
        for option in options:
            try:
                return coerce(value, option)
            except PathError:
                continue
        names = " or ".join(_describe(o) for o in options)
        extra = f' or "{NONE}"' if type(None) in args else ""
        raise PathError(f"expected {names}{extra}, got {value!r}")
    if origin is tuple:
        if not isinstance(value, list | tuple):
            raise PathError(f"expected a list ({_describe(hint)}), got {value!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(coerce(v, args[0]) for v in value)
        if len(value) != len(args):
            raise PathError(f"expected a list of {len(args)} ({_describe(hint)}), got {value!r}")
        return tuple(coerce(v, a) for v, a in zip(value, args, strict=True))
    raise PathError(f"parameters of type {_describe(hint)} cannot be set from a spec")


def _describe(hint: Any) -> str:
    if hint in (bool, int, float, str):
        return {bool: "true/false", int: "an integer", float: "a number", str: "a string"}[hint]
    return str(hint).replace("typing.", "")


def with_value(root: Any, path: str, value: Any) -> Any:
    """A copy of the frozen dataclass ``root`` with the parameter at ``path`` replaced
    (``dataclasses.replace`` at each level, so every ``__post_init__`` checks its own)."""
    part, _, rest = path.partition(".")
    if isinstance(root, tuple):
        i = int(part)
        return (*root[:i], with_value(root[i], rest, value) if rest else value, *root[i + 1 :])
    child = with_value(getattr(root, part), rest, value) if rest else value
    return dataclasses.replace(root, **{part: child})


def value_at(root: Any, path: str) -> Any:
    """The value of the parameter at ``path`` (for defaults in reports)."""
    obj = root
    for part in path.split("."):
        obj = obj[int(part)] if isinstance(obj, tuple) else getattr(obj, part)
    return obj


__all__ = ["NONE", "PathError", "coerce", "leaf_hint", "value_at", "with_value"]
