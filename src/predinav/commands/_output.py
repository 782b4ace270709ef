"""Output folders checked before a run, and results kept when they cannot be written after it.

A run can take minutes; finding only at its end that ``--out`` names a file, a path under a file
or a folder without write permission would throw its results away. ``prepare_out_dir`` checks
(and creates) the folder before the first step; ``write_or_keep`` still saves the results'
numbers when writing fails at the end (the disk filled, the folder was removed), in a file of
the temporary folder that the error message names.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

from predinav.errors import PredinavError

T = TypeVar("T")


def _reason(exc: OSError) -> str:
    return exc.strerror or type(exc).__name__


def prepare_out_dir(path: str | os.PathLike[str], flag: str = "--out") -> Path:
    """Create the folder ``path`` if needed and check that files can be written in it."""
    out = Path(path)
    shown = str(out) if len(str(out)) <= 200 else str(out)[:197] + "..."
    try:
        is_file = out.exists() and not out.is_dir()
    except OSError as exc:  # e.g. a name too long for the file system
        raise PredinavError(f"{flag} {shown}: unusable ({_reason(exc)})") from None
    if is_file:
        raise PredinavError(f"{flag} {shown}: is a file, not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise PredinavError(f"{flag} {shown}: a part of the path is a file, not a folder") from None
    except OSError as exc:
        raise PredinavError(f"{flag} {shown}: cannot create the folder ({_reason(exc)})") from None
    try:
        fd, probe = tempfile.mkstemp(prefix=".predinav-write-test-", dir=out)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise PredinavError(
            f"{flag} {shown}: cannot write in the folder ({_reason(exc)})"
        ) from None
    return out


def fallback_path(name: str) -> Path:
    """A new file in the temporary folder for results that could not be written elsewhere."""
    fd, path = tempfile.mkstemp(prefix=f"predinav-{name}-", suffix=".json")
    os.close(fd)
    return Path(path)


def write_or_keep(
    name: str, write: Callable[[], T], results: Callable[[], dict[str, Any]], where: str
) -> T:
    """``write()``; if it fails with an OSError, save ``results()`` as JSON in a temporary file
    and raise PredinavError naming both the failure and that file."""
    try:
        return write()
    except OSError as exc:
        target = exc.filename or where
        try:
            keep = fallback_path(name)
            keep.write_text(json.dumps(results(), indent=2) + "\n", encoding="utf-8")
        except OSError as exc2:
            raise PredinavError(
                f"cannot write the results to {target} ({_reason(exc)}), nor a copy to the "
                f"temporary folder ({_reason(exc2)})"
            ) from None
        raise PredinavError(
            f"cannot write the results to {target} ({_reason(exc)}); their numbers were saved "
            f"to {keep}"
        ) from None
