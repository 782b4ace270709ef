"""Fuzz tests: a bounded number of examples per target in CI, more for a long local run.

``PREDINAV_FUZZ_EXAMPLES=20000 python -m pytest tests/fuzz`` raises the count of every target.
The contract they all check: a predinav error with a one-line message, or a valid result;
never another exception, never a changed input file.
"""

from __future__ import annotations

import os

from hypothesis import HealthCheck, settings

FUZZ_EXAMPLES = int(os.environ.get("PREDINAV_FUZZ_EXAMPLES", "200"))

FUZZ = settings(
    max_examples=FUZZ_EXAMPLES,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                           HealthCheck.filter_too_much],
)  # fmt: skip
"""The settings of every fuzz target."""


def assert_one_line(exc: BaseException) -> None:
    """The error's message is one line of reasonable length, with no traceback in it."""
    msg = str(exc)
    assert msg and "\n" not in msg and "\r" not in msg and len(msg) < 2000, repr(msg[:300])
