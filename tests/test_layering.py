"""The arrows point one way: the model never imports the simulator, the simulator never imports
the model (so real sensors can feed the model, and the world stays model-free)."""

from __future__ import annotations

import subprocess
import sys

import pytest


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


@pytest.mark.parametrize("module", ["predinav.sim", "predinav.perception"])
def test_simulator_does_not_import_the_model(module):
    loaded = _loaded(module)
    assert module in loaded
    assert not {m for m in loaded if m.startswith("predinav.model")}
