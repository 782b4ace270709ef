"""A command refused in one line, before any work: the check the CLI tests share."""

from __future__ import annotations

import time

from predinav.cli import main


def one_line_error(capsys, argv: list[str], *needles: str) -> str:
    """Run ``predinav argv``: it must exit 1 within seconds with one ``predinav: error:`` line
    holding every needle, and no traceback. Returns that line."""
    t0 = time.perf_counter()
    assert main(argv) == 1
    captured = capsys.readouterr()
    assert time.perf_counter() - t0 < 10.0  # refused before any work
    err = captured.err
    assert err.startswith("predinav: error: ") and err.count("\n") == 1, err
    assert "Traceback" not in err + captured.out
    for needle in needles:
        assert needle in err, (needle, err)
    return err
