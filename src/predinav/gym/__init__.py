"""Gymnasium integration: ``predinav/BlockWorld-v0``, registered when this is imported.

    import gymnasium as gym
    import predinav.gym  # registers the environment
    env = gym.make("predinav/BlockWorld-v0", scenario="loop", render_mode="rgb_array")

(or, without the import, ``gym.make("predinav.gym:predinav/BlockWorld-v0")``). The package also
declares ``register_envs`` as its ``gymnasium.envs`` entry point (pyproject.toml), Gymnasium's
convention for third-party environments: the Gymnasium releases that load those entry points
(0.26 to 0.29) register the environment on ``import gymnasium``; Gymnasium 1.x no longer loads
them, and there the import above or the ``module:id`` form is needed. Gymnasium is an optional
extra: ``pip install "predinav[gym]"``. Importing ``predinav`` itself registers nothing.
"""

from __future__ import annotations

from predinav.errors import DependencyMissing

try:
    import gymnasium  # noqa: F401 - fail early, with the extra to install
except ImportError as exc:  # pragma: no cover - exercised only without the extra
    raise DependencyMissing(
        f"predinav.gym needs gymnasium, which is not installed ({exc}); "
        'run pip install "predinav[gym]"'
    ) from None

ENV_ID = "predinav/BlockWorld-v0"
"""The id of the block-world environment."""

MAX_EPISODE_STEPS = 2000
"""Steps before an episode is truncated (about one lap of the ``loop`` route at 0.05 BU/step)."""


def register_envs() -> None:
    """Register ``predinav/BlockWorld-v0`` (once): the ``gymnasium.envs`` entry point.

    Gymnasium calls it while ``gymnasium`` itself is still being imported, in the namespace
    named by the entry point ("predinav"), so the registry is taken from
    ``gymnasium.envs.registration``, complete by then, rather than from ``gymnasium``.
    """
    from gymnasium.envs.registration import register, registry

    if ENV_ID not in registry:
        register(
            id=ENV_ID,
            entry_point="predinav.gym.env:BlockWorldEnv",
            max_episode_steps=MAX_EPISODE_STEPS,
        )


register_envs()


def __getattr__(name: str):
    if name == "BlockWorldEnv":
        from predinav.gym.env import BlockWorldEnv

        return BlockWorldEnv
    raise AttributeError(f"module 'predinav.gym' has no attribute {name!r}")


__all__ = ["ENV_ID", "MAX_EPISODE_STEPS", "BlockWorldEnv", "register_envs"]
