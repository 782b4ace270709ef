"""Lazy imports of the viewer's optional dependencies, with the extra to install when missing."""

from __future__ import annotations

import os
from types import ModuleType

from predinav.errors import DependencyMissing

VIEWER_HINT = 'pip install "predinav[viewer]"'


def require_pygame() -> ModuleType:
    """pygame, imported on first use (it is in the optional ``viewer`` extra)."""
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    try:
        import pygame
    except ImportError as exc:
        raise DependencyMissing(
            f"the viewer needs pygame, which is not installed ({exc}); run {VIEWER_HINT}"
        ) from None
    return pygame


def require_pillow() -> ModuleType:
    """PIL.Image, imported on first use (GIF recording and screenshots from arrays)."""
    try:
        from PIL import Image
    except ImportError as exc:
        raise DependencyMissing(
            f"recording a GIF needs Pillow, which is not installed ({exc}); run {VIEWER_HINT}"
        ) from None
    return Image
