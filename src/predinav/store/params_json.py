"""Frozen parameter dataclasses to and from JSON, exactly (floats round-trip through repr).

A map file keeps the NavigatorParams it was built with, so that it is continued with the same
model. Reading is strict about unknown fields (a typo or a field this predinav does not have is an
error naming it) and lenient about missing ones (a field added since takes its default).
"""

from __future__ import annotations

import dataclasses
import json
import types
import typing
from typing import Any, TypeVar

from predinav.errors import PredinavError

T = TypeVar("T")


class ParamsJSONError(PredinavError, ValueError):
    """Stored parameters do not fit the dataclass they should build."""


def to_jsonable(obj: Any) -> Any:
    """Dataclasses to dicts, tuples to lists; everything else as JSON takes it."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: to_jsonable(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, tuple | list):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    return obj


def dumps(obj: Any) -> str:
    """Canonical JSON of a parameter dataclass (sorted keys, exact floats)."""
    return json.dumps(to_jsonable(obj), sort_keys=True, allow_nan=False)


def from_jsonable(cls: type[T], data: Any, where: str = "") -> T:
    """Build ``cls`` (a dataclass, or a type annotation) from JSON data, recursively."""
    return _build(cls, data, where or getattr(cls, "__name__", str(cls)))


def loads(cls: type[T], text: str) -> T:
    """Inverse of ``dumps``."""
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ParamsJSONError(f"stored parameters are not valid JSON: {exc}") from None
    return from_jsonable(cls, data)


def _build(tp: Any, data: Any, where: str) -> Any:
    if isinstance(tp, type) and dataclasses.is_dataclass(tp):
        if not isinstance(data, dict):
            raise ParamsJSONError(f"{where} must be an object, got {type(data).__name__}")
        renamed = getattr(tp, "__renamed_fields__", {})
        if renamed:  # parameters saved under a field's former name
            data = {renamed.get(k, k): v for k, v in data.items()}
        absent = getattr(tp, "__absent_defaults__", {})
        if absent:  # saved before a field existed: the model they were saved by had it off
            data = {**absent, **data}
        hints = typing.get_type_hints(tp)
        names = {f.name for f in dataclasses.fields(tp) if f.init}
        unknown = sorted(set(data) - names)
        if unknown:
            raise ParamsJSONError(f"{where} has unknown field(s) {unknown}")
        kwargs = {k: _build(hints[k], v, f"{where}.{k}") for k, v in data.items()}
        try:
            return tp(**kwargs)
        except PredinavError:
            raise
        except (TypeError, ValueError) as exc:
            raise ParamsJSONError(f"{where}: {exc}") from None
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin is tuple:
        if not isinstance(data, list):
            raise ParamsJSONError(f"{where} must be a list, got {type(data).__name__}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_build(args[0], v, f"{where}[{i}]") for i, v in enumerate(data))
        if args and len(args) != len(data):
            raise ParamsJSONError(f"{where} must have {len(args)} items, got {len(data)}")
        if not args:
            return tuple(data)
        return tuple(
            _build(a, v, f"{where}[{i}]") for i, (a, v) in enumerate(zip(args, data, strict=True))
        )
    if origin in (typing.Union, types.UnionType):
        if data is None and type(None) in args:
            return None
        for a in args:
            if a is type(None):
                continue
            try:
                return _build(a, data, where)
            except ParamsJSONError:
                continue
        raise ParamsJSONError(f"{where}: {data!r} fits none of {args}")
    if origin is typing.Literal:
        if data not in args:
            raise ParamsJSONError(f"{where} must be one of {list(args)}, got {data!r}")
        return data
    if tp is float:
        if isinstance(data, bool) or not isinstance(data, int | float):
            raise ParamsJSONError(f"{where} must be a number, got {data!r}")
        return data  # ints stay ints, as the dataclass was given them
    if tp is int:
        if isinstance(data, bool) or not isinstance(data, int):
            raise ParamsJSONError(f"{where} must be an integer, got {data!r}")
        return data
    if tp is bool:
        if not isinstance(data, bool):
            raise ParamsJSONError(f"{where} must be true or false, got {data!r}")
        return data
    if tp is str:
        if not isinstance(data, str):
            raise ParamsJSONError(f"{where} must be a string, got {data!r}")
        return data
    return data
