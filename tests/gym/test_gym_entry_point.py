"""The ``gymnasium.envs`` entry point: declared in pyproject.toml, and registering
``predinav/BlockWorld-v0`` when called the way Gymnasium's plugin loader (0.26-0.29) calls it,
inside the namespace named by the entry point, while ``gymnasium`` is still being imported."""

from __future__ import annotations

import importlib
import subprocess
import sys
import tomllib
from pathlib import Path

PYPROJECT = Path(__file__).parents[2] / "pyproject.toml"


def _entry_point() -> tuple[str, str]:
    eps = tomllib.loads(PYPROJECT.read_text())["project"]["entry-points"]["gymnasium.envs"]
    ((name, value),) = eps.items()
    return name, value


def test_the_entry_point_is_declared():
    name, value = _entry_point()
    assert name == "predinav" and value == "predinav.gym:register_envs"
    module, attr = value.split(":")
    assert callable(getattr(importlib.import_module(module), attr))


def test_the_entry_point_registers_during_gymnasiums_own_import():
    """A fresh interpreter where ``gymnasium.envs`` calls the entry point at the end of its own
    import, in the entry point's namespace (what the 0.26-0.29 loader does): then ``make``
    finds the environment with no import of predinav by the user."""
    name, value = _entry_point()
    module, attr = value.split(":")
    code = (
        "import importlib, sys\n"
        "import gymnasium.envs.registration as reg\n"
        f"with reg.namespace({name!r}):\n"
        f"    getattr(importlib.import_module({module!r}), {attr!r})()\n"
        "import gymnasium as gym\n"
        "env = gym.make('predinav/BlockWorld-v0')\n"
        "obs, info = env.reset(seed=0)\n"
        "print(env.spec.id, type(env.unwrapped).__name__, int(obs['cue_count']) > 0)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, timeout=300)  # fmt: skip
    assert out.stdout.split() == ["predinav/BlockWorld-v0", "BlockWorldEnv", "True"]
