"""``predinav/BlockWorld-v0``: the block world and the navigation model as a Gymnasium environment.

An agent (a learner, a planner, a person) presses one of the four arrow keys per step, as the
paper's experimenter did ("manual control", Sec. 5.3). It observes what the model is given, the
context (Sec. 4.1: typed cues in the egocentric frame), as fixed-size padded arrays, and the
model's own pose estimate in the active place cell's frame (Sec. 4.4). Ground truth is only in
``info``. The reward is documented in ``BlockWorldEnv`` (the paper defines none).
"""

from __future__ import annotations

import math
from typing import Any, Literal

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from predinav.context import N_CUE_TYPES
from predinav.errors import PredinavError
from predinav.model.navigator import Event
from predinav.model.params import NavigatorParams
from predinav.session import DRIVES, Session, drive_commands
from predinav.sim.scenario import Scenario, load_scenario
from predinav.sim.simulation import Simulation
from predinav.sim.vision import VisionParams

Reward = Literal["exploration", "tracking", "none"]


class BlockWorldEnv(gym.Env):
    """The simulator of Sec. 5.1 and a Navigator, one arrow key per step.

    - ``scenario``: a bundled name (``loop``, ``arena``, ``loop:modified``...), a .toml path or a
      loaded Scenario. Each episode starts at the scenario's start pose with a new Navigator.
    - Actions, ``Discrete(4)``: 0 up (forward ``speed`` BU), 1 down (backward), 2 left (turn
      ``turn_rate`` counter-clockwise), 3 right (clockwise); a move into a block stops at contact.
    - Observations, a ``Dict``:
      ``cue_types`` (max_cues,) int64, the CueType of each cue, -1 where there is none;
      ``cue_xy`` (max_cues, 2) float32, egocentric positions (BU, x forward, y left), 0 where none;
      ``cue_mask`` (max_cues,) int8, 1 for a real cue; ``cue_count``, the number of cues seen
      (the nearest ``max_cues`` are kept when more are seen);
      ``estimate`` (3,) float32, the model's x, y (BU) and heading (rad, in (-pi, pi]) in the
      active place cell's frame (positions clipped to the world's size); ``estimate_valid``
      (1,) int8, 0 when the model could not match.
    - Reward (``reward``): "exploration" (default) +1 for every place cell the model creates
      (Sec. 4.5), so that covering new ground pays; "tracking" minus the position error (BU) of
      the model's global estimate against ground truth, so that moving where the model keeps
      track pays; "none" 0. An episode never terminates; registration truncates it after
      ``max_episode_steps``.
    - ``info``: ``true_pose`` (3,), ``global_estimate`` (3,), ``error_bu``, ``error_deg``,
      ``place_cell`` (id or -1), ``place_cells`` (count), ``events`` (tuple of str), ``blocked``.
    - Rendering: "rgb_array" returns the viewer's frame (H, W, 3) uint8; "human" shows it in a
      window at every step. Both need pygame (``pip install "predinav[viewer]"``).
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 30}

    def __init__(
        self,
        scenario: str | Scenario = "loop",
        *,
        render_mode: str | None = None,
        max_cues: int = 128,
        reward: Reward = "exploration",
        angle_noise_deg: float = 0.5,
        depth_noise: float = 0.01,
        vision: VisionParams | None = None,
        params: NavigatorParams | None = None,
        render_size: tuple[int, int] = (1280, 768),
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise PredinavError(
                f"render_mode must be one of {self.metadata['render_modes']} or None, "
                f"got {render_mode!r}"
            )
        if not isinstance(max_cues, int) or max_cues < 1:
            raise PredinavError(f"max_cues must be an int >= 1, got {max_cues!r}")
        if reward not in ("exploration", "tracking", "none"):
            raise PredinavError(
                f"reward must be 'exploration', 'tracking' or 'none', got {reward!r}"
            )
        self.scenario = load_scenario(scenario) if isinstance(scenario, str) else scenario
        self.vision = vision or VisionParams(
            angle_noise_deg=angle_noise_deg, depth_noise=depth_noise
        )
        self.params = params
        self.max_cues = max_cues
        self.reward_kind = reward
        self.render_mode = render_mode
        self.render_size = render_size
        bound = np.float32(1.5 * self.vision.max_range)
        self.cue_bound = float(bound)
        self.action_space = spaces.Discrete(len(DRIVES))
        # a position in a place cell's frame farther than the world is wide means nothing
        far = np.float32(max(self.scenario.world.width, self.scenario.world.height))
        self.estimate_bound = float(far)
        pi = np.float32(math.pi)
        self.observation_space = spaces.Dict(
            {
                "cue_types": spaces.Box(-1, N_CUE_TYPES - 1, (max_cues,), np.int64),
                "cue_xy": spaces.Box(-bound, bound, (max_cues, 2), np.float32),
                "cue_mask": spaces.Box(0, 1, (max_cues,), np.int8),
                "cue_count": spaces.Discrete(max_cues + 1),
                "estimate": spaces.Box(
                    np.array([-far, -far, -pi], np.float32),
                    np.array([far, far, pi], np.float32),
                    dtype=np.float32,
                ),
                "estimate_valid": spaces.Box(0, 1, (1,), np.int8),
            }
        )
        self.session: Session | None = None
        """The episode's run loop (simulation, Navigator, truth log)."""
        self._app = None
        self._last_blocked = False

    @property
    def state(self) -> Session | None:
        """Former name of ``session`` (deprecated): the episode's run loop."""
        import warnings

        warnings.warn("BlockWorldEnv.state is now BlockWorldEnv.session", DeprecationWarning,
                      stacklevel=2)  # fmt: skip
        return self.session

    # the Gymnasium API ---
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """A new episode: the agent at the scenario's start, a new Navigator (empty graph)."""
        super().reset(seed=seed)
        if self._app is not None:
            self._app.close()
            self._app = None
        rng = np.random.default_rng(self.np_random.integers(0, 2**63))
        self.session = Session(Simulation(self.scenario, self.vision, rng), params=self.params)
        self.session.perceive()
        self._last_blocked = False
        if self.render_mode == "human":
            self.render()
        return self._observation(), self._info()

    def step(self, action: int) -> tuple[dict[str, np.ndarray], float, bool, bool, dict]:
        """Press one arrow key for one step: the agent moves, sees, and the model steps."""
        if self.session is None:
            raise PredinavError("call reset() before step()")
        if not self.action_space.contains(action):
            raise PredinavError(
                f"action must be an int in 0..3 (up, down, left, right), got {action!r}"
            )
        st = self.session
        drive = DRIVES[int(action)]
        self._last_blocked = False
        for command in drive_commands({drive}, st.sim.agent.speed, st.sim.agent.turn_rate):
            self._last_blocked |= st.apply(command).blocked
        est = st.perceive()
        if self.reward_kind == "exploration":
            reward = float(sum(e is Event.CREATED for e in est.events))
        elif self.reward_kind == "tracking":
            err, _ = st.errors()
            reward = -float(err) if math.isfinite(err) else -float(self.cue_bound)
        else:
            reward = 0.0
        if self.render_mode == "human":
            self.render()
        return self._observation(), reward, False, False, self._info()

    def render(self) -> np.ndarray | None:
        """The viewer's frame: an array ("rgb_array") or a window ("human")."""
        if self.render_mode is None:
            gym.logger.warn("render() was called without a render_mode (see gymnasium.make)")
            return None
        if self.session is None:
            raise PredinavError("call reset() before render()")
        if self._app is None:
            from predinav.viewer.app import App

            self._app = App.for_session(
                self.session,
                self.scenario,
                headless=self.render_mode == "rgb_array",
                fps=self.metadata["render_fps"],
                size=self.render_size,
            )
        app = self._app
        app.render()
        if self.render_mode == "human":
            app.pump()
            return None
        return app.frame_array()

    def close(self) -> None:
        if self._app is not None:
            self._app.close()
            self._app = None

    # observation ---
    def _observation(self) -> dict[str, np.ndarray]:
        st = self.session
        assert st is not None
        ctx = st.observation.context
        n_seen = len(ctx)
        xy = np.asarray(ctx.xy, float)
        types = np.asarray(ctx.types, np.int64)
        if n_seen > self.max_cues:
            keep = np.sort(np.argsort(np.hypot(xy[:, 0], xy[:, 1]), kind="stable")[: self.max_cues])
            xy, types = xy[keep], types[keep]
        n = types.shape[0]
        cue_types = np.full(self.max_cues, -1, np.int64)
        cue_xy = np.zeros((self.max_cues, 2), np.float32)
        mask = np.zeros(self.max_cues, np.int8)
        cue_types[:n] = types
        cue_xy[:n] = np.clip(xy, -self.cue_bound, self.cue_bound)
        mask[:n] = 1
        est = st.estimate
        heading = float(np.clip(est.heading, -math.pi, math.pi))
        return {
            "cue_types": cue_types,
            "cue_xy": cue_xy,
            "cue_mask": mask,
            "cue_count": np.int64(n),
            "estimate": np.array(
                [*np.clip(est.position, -self.estimate_bound, self.estimate_bound), heading],
                np.float32,
            ),
            "estimate_valid": np.array([int(est.has_estimate)], np.int8),
        }

    def _info(self) -> dict[str, Any]:
        st = self.session
        assert st is not None
        p = st.true_pose
        err_bu, err_deg = st.errors()
        est = st.estimate
        return {
            "true_pose": np.array([p.x, p.y, p.heading]),
            "global_estimate": st.global_pose.copy(),
            "error_bu": err_bu,
            "error_deg": err_deg,
            "place_cell": -1 if est.place_cell is None else int(est.place_cell),
            "place_cells": len(st.navigator.graph),
            "events": tuple(str(e) for e in est.events),
            "blocked": bool(self._last_blocked),
        }
