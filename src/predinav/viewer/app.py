"""The pygame application: events -> ViewerState, ViewerState -> Renderer -> window (or file).

``App`` maps keys and clicks to the state's controls, advances it once per frame, draws and
optionally records. With ``headless=True`` nothing is opened on screen: frames are drawn to an
off-screen surface (for ``--headless --record`` replays and CI).
"""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from predinav.viewer._deps import require_pygame
from predinav.viewer.draw import Renderer
from predinav.viewer.layout import Layout
from predinav.viewer.record import Recorder
from predinav.viewer.state import Drive, Mode, ViewerState

if TYPE_CHECKING:
    from predinav.session import Session
    from predinav.sim.scenario import Scenario

DEFAULT_SIZE = (1280, 768)


class App:
    """One viewer window (or off-screen surface) over a ViewerState.

    - ``record``: a .gif or .mp4 path; every drawn frame is added to it.
    - ``map_path``: where Ctrl+S saves the map when none is attached (default
      ``SCENARIO-map.sqlite``); with ``--map`` every step is committed to the attached map.
    - ``screenshot_dir``: where P writes ``predinav-STEP.png``.
    - ``fps``: the frame rate the window is held to (and the recording's rate).
    """

    def __init__(
        self,
        state: ViewerState,
        *,
        headless: bool = False,
        record: str | Path | None = None,
        map_path: str | Path | None = None,
        screenshot_dir: str | Path = ".",
        fps: float = 30.0,
        size: tuple[int, int] = DEFAULT_SIZE,
    ) -> None:
        self.pg = pg = require_pygame()
        self.state = state
        self.headless = headless
        world = state.sim.world
        self.layout = Layout.for_world(world.width, world.height, *size)
        self.fps = float(fps)
        self.map_path = Path(map_path) if map_path is not None else None
        self.screenshot_dir = Path(screenshot_dir)
        self.recorder = Recorder(record, fps) if record is not None else None
        size = (self.layout.width, self.layout.height)
        if headless:
            pg.font.init()
            self.surface = pg.Surface(size)
        else:
            pg.display.init()
            pg.font.init()
            pg.display.set_caption(f"predinav: {state.scenario.label}")
            self.surface = pg.display.set_mode(size)
            pg.key.set_repeat()  # held keys are tracked, not repeated
        self.renderer = Renderer(self.layout, pg)
        self.clock = pg.time.Clock()
        self.running = True
        self.frames = 0
        self.recorded: Path | None = None
        self._frame_times: list[float] = []
        self.elapsed_s = 0.0
        """Wall time of the last ``run`` (its frame rate: ``frames / elapsed_s``)."""
        self._keys = {
            pg.K_UP: Drive.FORWARD,
            pg.K_DOWN: Drive.BACKWARD,
            pg.K_LEFT: Drive.LEFT,
            pg.K_RIGHT: Drive.RIGHT,
        }

    # events ---

    @classmethod
    def for_session(cls, session: Session, scenario: Scenario, **options: Any) -> App:
        """An App showing an existing run loop (e.g. a Gymnasium environment's episode): the
        session keeps being stepped by its owner; the App only draws it."""
        return cls(ViewerState(scenario, session=session), **options)

    def handle(self, event) -> None:
        """Apply one pygame event to the state."""
        pg = self.pg
        st = self.state
        if event.type == pg.QUIT:
            self.running = False
        elif event.type == pg.KEYDOWN:
            key, ctrl = event.key, bool(event.mod & pg.KMOD_CTRL)
            if key in self._keys:
                st.press(self._keys[key])
            elif key == pg.K_ESCAPE:
                self.running = False
            elif key == pg.K_s and ctrl:
                self.save_map()
            elif key == pg.K_s:
                st.start_task(Mode.SHORTCUT)
            elif key == pg.K_r:
                st.start_task(Mode.REPEAT)
            elif key == pg.K_h:
                st.start_task(Mode.HOMING)
            elif key == pg.K_f:
                st.follow_route()
            elif key == pg.K_u:
                st.toggle_context_update()
            elif key == pg.K_SPACE:
                st.toggle_pause()
            elif key in (pg.K_PLUS, pg.K_EQUALS, pg.K_KP_PLUS):
                st.faster()
            elif key in (pg.K_MINUS, pg.K_KP_MINUS):
                st.slower()
            elif key == pg.K_p:
                self.screenshot()
        elif event.type == pg.KEYUP and event.key in self._keys:
            st.release(self._keys[event.key])
        elif event.type == pg.MOUSEBUTTONDOWN and event.button == 1:
            xy = self.layout.to_world(event.pos)
            if xy is not None:
                st.select_cell_at(xy)
                return
            for (x, y, w, h), cid in self.renderer.bars:  # a click on a place cell's bar
                if x <= event.pos[0] < x + w and y <= event.pos[1] < y + h:
                    st.select_cell(cid)

    def save_map(self) -> None:
        """Ctrl+S: the map to ``map_path`` (the failure, if any, goes to the status line)."""
        from predinav.errors import PredinavError

        path = self.map_path or Path(f"{self.state.scenario.name}-map.sqlite")
        try:
            self.state.save_map(path)
        except PredinavError as exc:
            self.state.message = str(exc)

    # frames ---
    def render(self):
        """Draw the current state onto the surface (and return it)."""
        data = replace(self.state.display(), fps=self.measured_fps)
        self.renderer.draw(self.surface, data)
        return self.surface

    @property
    def measured_fps(self) -> float:
        """Frames per second over the last second of frames (wall clock)."""
        t = self._frame_times
        if len(t) < 2 or t[-1] <= t[0]:
            return 0.0
        return (len(t) - 1) / (t[-1] - t[0])

    def frame_array(self) -> np.ndarray:
        """The surface as an (H, W, 3) uint8 array."""
        w, h = self.surface.get_size()
        raw = self.pg.image.tobytes(self.surface, "RGB")
        return np.frombuffer(raw, np.uint8).reshape(h, w, 3).copy()

    def screenshot(self, path: str | Path | None = None) -> Path:
        """P: the current frame as a PNG."""
        if path is None:
            path = self.screenshot_dir / f"predinav-{self.state.step_count:06d}.png"
        path = Path(path)
        self.pg.image.save(self.surface, str(path))
        self.state.message = f"screenshot {path}"
        return path

    def pump(self) -> None:
        """Show the drawn frame in the window without handling keys (the Gymnasium env's
        "human" mode), held to ``fps``."""
        if not self.headless:
            self.pg.event.pump()
            self.pg.display.flip()
            self.clock.tick(self.fps)

    def tick(self) -> bool:
        """One frame: events, steps, drawing, recording. Returns whether the app goes on."""
        pg = self.pg
        if not self.headless:
            for event in pg.event.get():
                self.handle(event)
        if not self.running:
            return False
        self.state.advance()
        now = time.perf_counter()
        self._frame_times.append(now)
        while self._frame_times and now - self._frame_times[0] > 1.0:
            self._frame_times.pop(0)
        self.render()
        if not self.headless:
            pg.display.flip()
            self.clock.tick(self.fps)
        if self.recorder is not None:
            self.recorder.add(self.frame_array())
        self.frames += 1
        return True

    def run(self, steps: int | None = None) -> int:
        """Frames until Esc or the window is closed, or until ``steps`` model steps (headless: also
        when the route ends). Returns the number of frames drawn (headless, they are drawn
        offscreen: the frame rate it reports is the window's, less the display)."""
        t0 = time.perf_counter()
        try:
            while self.tick():
                if steps is not None and self.state.step_count >= steps:
                    break
                if self.headless and self.state.finished:
                    break
        except BaseException:
            self.close(interrupted=True)  # keep what was recorded and committed, then re-raise
            raise
        finally:
            self.elapsed_s = time.perf_counter() - t0
        self.close()
        return self.frames

    def close(self, interrupted: bool = False) -> Path | None:
        """Finish the recording (if any), commit the map (if any) and release the display.
        ``interrupted``: after an error, a recording without frames is dropped silently."""
        out = None
        if self.recorder is not None:
            rec, self.recorder = self.recorder, None
            if rec.frames or not interrupted:
                out = rec.close()
                self.recorded = out
        self.state.close()
        if not self.headless:
            self.pg.display.quit()
        return out
