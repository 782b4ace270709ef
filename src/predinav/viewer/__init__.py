"""The interactive viewer: watch the cells work and drive the agent with the arrow keys.

- ``ViewerState``: the logic (no pygame): drivers, stepping, what is shown (``DisplayData``).
- ``App``: the pygame window (or off-screen surface) over a state; ``run_viewer`` for the CLI.
- ``Recorder``: GIF / MP4 recording of the frames.

pygame is an optional extra (``pip install "predinav[viewer]"``) and is imported only when a
window or a frame is made; importing this package does not need it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from predinav.viewer.layout import Layout
from predinav.viewer.state import DRIVES, DisplayData, Drive, Mode, ViewerParams, ViewerState

if TYPE_CHECKING:
    from predinav.viewer.app import App

__all__ = [
    "DRIVES",
    "App",
    "DisplayData",
    "Drive",
    "Layout",
    "Mode",
    "ViewerParams",
    "ViewerState",
]


def __getattr__(name: str):
    if name == "App":
        from predinav.viewer.app import App

        return App
    raise AttributeError(f"module 'predinav.viewer' has no attribute {name!r}")
