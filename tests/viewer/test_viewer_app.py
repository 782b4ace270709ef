"""The pygame app under SDL_VIDEODRIVER=dummy: keys, panels' pixels, screenshots, recording."""

import sys

import numpy as np
import pytest

from predinav.cli import main
from predinav.context import CueType
from predinav.errors import DependencyMissing, PredinavError
from predinav.sim import load_scenario
from predinav.viewer import draw
from predinav.viewer.app import App
from predinav.viewer.record import Recorder
from predinav.viewer.state import Mode, ViewerState

pygame = pytest.importorskip("pygame")  # in the test and viewer extras
Image = pytest.importorskip("PIL.Image")


@pytest.fixture(scope="module")
def loop():
    return load_scenario("loop")


def key(kind, k, mod=0):
    pygame.event.post(pygame.event.Event(kind, key=k, mod=mod))


def region(frame, rect):
    x, y, w, h = rect
    return frame[y : y + h, x : x + w]


def count(pixels, colour, tol=0):
    """Pixels within ``tol`` (max channel difference) of ``colour``."""
    diff = np.abs(pixels.astype(int) - np.array(colour, int)).max(axis=-1)
    return int(np.count_nonzero(diff <= tol))


def test_posted_arrow_keys_drive_the_agent(loop):
    app = App(ViewerState(loop), fps=1000)
    try:
        st = app.state
        p0 = st.true_pose
        key(pygame.KEYDOWN, pygame.K_UP)
        assert app.tick()
        p1 = st.true_pose
        assert p1.y == pytest.approx(p0.y + loop.speed, abs=1e-12) and p1.x == p0.x
        assert app.tick()  # still held: moves again
        assert st.true_pose.y == pytest.approx(p0.y + 2 * loop.speed, abs=1e-12)
        key(pygame.KEYUP, pygame.K_UP)
        assert app.tick()
        steps = st.step_count
        assert app.tick()  # released: the agent and the model wait
        assert st.step_count == steps and st.true_pose.y == pytest.approx(p0.y + 2 * loop.speed)
        key(pygame.KEYDOWN, pygame.K_LEFT)
        app.tick()
        key(pygame.KEYUP, pygame.K_LEFT)
        assert st.true_pose.heading == pytest.approx(p0.heading + loop.turn_rate, abs=1e-12)
        key(pygame.KEYDOWN, pygame.K_RIGHT)
        app.tick()
        key(pygame.KEYUP, pygame.K_RIGHT)
        key(pygame.KEYDOWN, pygame.K_DOWN)
        app.tick()
        key(pygame.KEYUP, pygame.K_DOWN)
        assert st.true_pose.heading == pytest.approx(p0.heading, abs=1e-12)
        assert st.true_pose.y == pytest.approx(p0.y + loop.speed, abs=1e-12)
        key(pygame.KEYDOWN, pygame.K_ESCAPE)
        assert app.tick() is False
    finally:
        app.close()


def test_control_keys_and_click(loop, tmp_path):
    st = ViewerState(loop, mode=Mode.ROUTE)
    for _ in range(150):
        st.step()
    app = App(st, fps=1000, screenshot_dir=tmp_path, map_path=tmp_path / "loop.sqlite")
    try:
        key(pygame.KEYDOWN, pygame.K_SPACE)
        app.tick()
        assert st.paused
        n = st.step_count
        app.tick()
        assert st.step_count == n
        key(pygame.KEYDOWN, pygame.K_SPACE)
        key(pygame.KEYDOWN, pygame.K_EQUALS)
        key(pygame.KEYDOWN, pygame.K_KP_PLUS)
        app.tick()
        assert not st.paused and st.steps_per_frame == 4 and st.step_count == n + 4
        key(pygame.KEYDOWN, pygame.K_MINUS)
        key(pygame.KEYDOWN, pygame.K_u)
        app.tick()
        assert st.steps_per_frame == 2 and st.context_update is False
        # a click on a place cell selects it as the goal
        cells = app.state.global_estimator.world_cell_positions(st.navigator.graph)
        px = app.layout.to_screen(cells[1])
        pygame.event.post(
            pygame.event.Event(pygame.MOUSEBUTTONDOWN, button=1, pos=(int(px[0]), int(px[1])))
        )
        app.tick()
        assert st.selected_cell == 1
        # ... and so does a click on its bar in the place cells' panel
        (bx, by, bw, bh), cid = app.renderer.bars[3]
        pygame.event.post(
            pygame.event.Event(pygame.MOUSEBUTTONDOWN, button=1, pos=(bx + bw // 2, by + bh // 2))
        )
        app.tick()
        assert st.selected_cell == cid == st.navigator.graph.ids[3]
        # P: a screenshot of what is shown
        key(pygame.KEYDOWN, pygame.K_p)
        app.tick()
        shots = list(tmp_path.glob("predinav-*.png"))
        assert len(shots) == 1
        with Image.open(shots[0]) as im:
            assert im.size == (app.layout.width, app.layout.height)
        # Ctrl+S: the map file, holding every place cell of the graph
        key(pygame.KEYDOWN, pygame.K_s, pygame.KMOD_LCTRL)
        app.tick()
        assert (tmp_path / "loop.sqlite").is_file(), st.message
        from predinav.store import MapStore

        with MapStore.open(tmp_path / "loop.sqlite", readonly=True) as store:
            assert store.info().place_cells == len(st.navigator.graph)
        # F: back on the scenario's route
        key(pygame.KEYDOWN, pygame.K_f)
        app.tick()
        assert st.mode is Mode.ROUTE
    finally:
        app.close()


def test_a_frame_shows_every_panel(loop):
    st = ViewerState(loop, mode=Mode.ROUTE)
    for _ in range(330):  # north, past the first place cells
        st.step()
    st.select_cell_at(st.global_estimator.world_cell_positions(st.navigator.graph)[2])
    app = App(st, headless=True)
    blank = app.frame_array()  # nothing drawn yet
    assert np.all(blank == 0)
    app.render()
    frame = app.frame_array()
    lay = app.layout
    green = draw.BLOCKS[int(CueType.GREEN)]
    red = draw.BLOCKS[int(CueType.RED)]

    top = region(frame, lay.map_rect)
    assert count(top, green) > 20_000  # the walls
    assert count(top, red) > 300  # the red markers
    assert count(top, draw.FLOOR) > 20_000
    assert count(top, draw.AGENT) > 30  # the true agent
    assert count(top, draw.TRUE_PATH) > 100  # its path so far
    assert count(top, draw.ESTIMATE) > 100  # the estimated path and pose
    assert count(top, draw.PLACE_CELL, tol=30) + count(top, draw.FIRING, tol=30) > 100
    assert count(top, draw.ACTIVE, tol=40) > 10  # the active place cell's circle
    assert count(top, draw.SELECTED, tol=10) > 10  # the goal's circle

    polar = region(frame, lay.polar)
    assert count(polar, green) > 3000  # the walls, seen
    assert count(polar, draw.FLOOR) > 3000  # free space before them
    punctual = [draw.CUES[int(t)] for t in draw.PUNCTUAL]
    assert sum(count(polar, c, tol=40) for c in punctual) > 50  # the corners' circles

    grid = region(frame, lay.grid)
    colours = {tuple(c) for c in grid.reshape(-1, 3)}
    heat = {tuple(int(v) for v in c) for c in draw.colormap(np.linspace(0, 1, 256))}
    assert len(colours & heat) >= 8  # an activity map, not a flat square
    assert count(grid, (255, 255, 255)) > 20  # the most active cell's outline

    hd = region(frame, lay.head_direction)
    assert count(hd, draw.ESTIMATE) > 40 and count(hd, draw.TRUE_PATH) > 40
    assert len({tuple(c) for c in hd.reshape(-1, 3)} & heat) >= 5  # the activity ring

    places = region(frame, lay.places)
    assert count(places, draw.FIRING) + count(places, draw.PLACE_CELL) > 50  # the bars
    assert count(places, draw.ACTIVE) > 10  # the active place cell's bar

    status = region(frame, lay.status)
    assert count(status, draw.TEXT, tol=60) > 200  # text
    assert count(status, draw.TRUE_PATH, tol=60) > 50  # the error, in the truth's colour
    app.close()


def test_headless_record_writes_a_gif_whose_frames_differ(tmp_path, capsys):
    out = tmp_path / "run.gif"
    code = main(["view", "loop", "--headless", "--steps", "40", "--speed", "4",
                 "--record", str(out)])  # fmt: skip
    assert code == 0
    assert "recorded" in capsys.readouterr().out
    with Image.open(out) as im:
        assert im.n_frames == 10
        im.seek(0)
        first = np.asarray(im.convert("RGB"))
        im.seek(im.n_frames - 1)
        last = np.asarray(im.convert("RGB"))
    assert first.shape == (768, 1280, 3)
    changed = np.any(first != last, axis=-1)
    assert np.count_nonzero(changed) > 500


def test_recorder_refuses_bad_targets(tmp_path, monkeypatch):
    with pytest.raises(PredinavError, match=r"\.gif or \.mp4"):
        Recorder(tmp_path / "x.avi")
    with pytest.raises(PredinavError, match="no folder"):
        Recorder(tmp_path / "missing" / "x.gif")
    monkeypatch.setattr("shutil.which", lambda name: None)
    with pytest.raises(DependencyMissing, match="ffmpeg"):
        Recorder(tmp_path / "x.mp4")
    rec = Recorder(tmp_path / "x.gif")
    with pytest.raises(PredinavError, match="nothing was recorded"):
        rec.close()


def test_missing_pygame_gives_the_extra_to_install(monkeypatch):
    from predinav.viewer._deps import require_pygame

    monkeypatch.setitem(sys.modules, "pygame", None)
    with pytest.raises(DependencyMissing, match=r'pip install "predinav\[viewer\]"'):
        require_pygame()


def test_view_map_option_creates_then_continues_the_map(tmp_path, capsys):
    from predinav.store import MapStore

    path = tmp_path / "loop.sqlite"
    args = ["view", "loop", "--headless", "--steps", "100", "--speed", "50", "--map", str(path)]
    assert main(args) == 0
    with MapStore.open(path, readonly=True) as store:
        first = store.info().place_cells
        ids_first = [c.id for c in store.cells()]
    assert first >= 2  # committed as the run went, without Ctrl+S
    assert main(args) == 0  # the same route again, continuing the map from its first cell
    with MapStore.open(path, readonly=True) as store:
        info = store.info()
        ids = [c.id for c in store.cells()]
    assert ids[: len(ids_first)] == ids_first
    assert info.place_cells >= first
    out = capsys.readouterr().out
    assert out.count("predinav view: loop, 100 steps") == 2


def test_view_without_pygame_is_one_clear_error(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "pygame", None)
    assert main(["view", "loop", "--headless", "--steps", "1"]) == 1
    err = capsys.readouterr().err
    assert 'pip install "predinav[viewer]"' in err and "Traceback" not in err


def test_gif_stream_round_trips_frames_exactly(tmp_path):
    rng = np.random.default_rng(0)
    frames = []
    rec = Recorder(tmp_path / "t.gif", fps=20)
    for k in range(6):
        f = np.zeros((60, 80, 3), np.uint8)
        f[:] = draw.BACKGROUND
        f[10 + 5 * k : 20 + 5 * k, 5:50] = draw.TRUE_PATH
        f[30:40, 10 * k : 10 * k + 8] = rng.integers(0, 256, 3)
        frames.append(f)
        rec.add(f)
    with pytest.raises(PredinavError, match="differs"):
        rec.add(np.zeros((10, 10, 3), np.uint8))
    rec.close()
    with Image.open(tmp_path / "t.gif") as im:
        assert im.n_frames == 6 and im.info["loop"] == 0 and im.info["duration"] == 50
        for k in range(6):
            im.seek(k)
            np.testing.assert_array_equal(np.asarray(im.convert("RGB")), frames[k])
