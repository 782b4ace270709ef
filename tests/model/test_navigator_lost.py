"""Lost and found: a kidnapped agent is declared lost, tracks on a place cell of its own, and
is relocalised at the place cell it really is in, on a synthetic world of known geometry."""

from dataclasses import replace
from functools import partial

import numpy as np
from model_synth import observe, scattered_cues

from predinav.model.navigator import Event, Navigator
from predinav.model.params import NavigatorParams, PlaceCellParams, RelocalisationParams

ON = replace(NavigatorParams(), relocalisation=RelocalisationParams(enabled=True))


def _walk(nav, types, xy, xs, y, rng, created):
    """Walk east along y at the given x; record where each new place cell was created."""
    events = []
    for x in xs:
        est = nav.step(observe(types, xy, (x, y, 0.0), rng, 0.5, 0.01))
        if Event.CREATED in est.events and not est.lost and Event.LOST not in est.events:
            created[est.linked] = x
        events.append((x, est))
    return events


def test_a_kidnap_raises_lost_then_relocalised_at_the_right_place_cell():
    rng = np.random.default_rng(11)
    types, xy = scattered_cues(np.random.default_rng(5), n=500, size=14.0, n_types=3)
    nav = Navigator(ON)
    created: dict[int, float] = {}
    first = _walk(nav, types, xy, np.arange(-6.0, 6.0, 0.05), 0.0, rng, created)
    assert not any(est.lost for _, est in first)  # an ordinary walk never gets lost
    assert len(created) > 5
    # kidnapped back to x = -3, walking east again
    after = _walk(nav, types, xy, np.arange(-3.0, 1.0, 0.05), 0.0, rng, {})
    lost = [k for k, (_, est) in enumerate(after) if Event.LOST in est.events]
    found = [k for k, (_, est) in enumerate(after) if Event.RELOCALISED in est.events]
    assert lost and lost[0] <= 3, "the jump must be noticed within a few steps"
    assert found and found[0] > lost[0]
    x_found, est = after[found[0]]
    assert est.linked in created  # a place cell of the map, not of the lost fragment
    # the recognised place cell's frame puts the agent where it truly is
    assert abs((created[est.linked] + est.position[0]) - x_found) < 0.5
    assert abs(est.position[1]) < 0.5 and abs(est.heading) < np.deg2rad(3.0)
    assert not est.lost and not nav.lost
    assert all(e.lost for _, e in after[lost[0] : found[0]])


def test_relocalisation_off_is_the_papers_model():
    rng = np.random.default_rng(11)
    types, xy = scattered_cues(np.random.default_rng(5), n=500, size=14.0, n_types=3)
    nav = Navigator(NavigatorParams.paper())  # the paper's model: off
    assert not nav.relocalisation
    _walk(nav, types, xy, np.arange(-6.0, 6.0, 0.05), 0.0, rng, {})
    after = _walk(nav, types, xy, np.arange(-3.0, 1.0, 0.05), 0.0, rng, {})
    assert not any(Event.LOST in e.events or e.lost for _, e in after)


def _two_identical_rooms():
    """Two rooms with the same cues, 30 BU apart, joined by a corridor of cues of its own: a
    view inside either room cannot tell which room it is."""
    room_types, room_xy = scattered_cues(np.random.default_rng(21), n=300, size=6.0, n_types=3)
    hall_types = np.random.default_rng(22).integers(0, 3, 250)
    hall_xy = np.random.default_rng(23).uniform([7.0, -6.0], [23.0, 6.0], (250, 2))
    types = np.concatenate([room_types, hall_types, room_types])
    xy = np.concatenate([room_xy, hall_xy, room_xy + [30.0, 0.0]])
    return types, xy


def test_an_alias_in_a_symmetric_world_is_not_relocalised():
    rng = np.random.default_rng(3)
    types, xy = _two_identical_rooms()
    nav = Navigator(ON)
    created: dict[int, float] = {}
    first = _walk(nav, types, xy, np.arange(-5.0, 34.0, 0.08), 0.0, rng, created)
    assert not any(est.lost for _, est in first)
    # both rooms are in the map, each with place cells of the same views
    assert any(x < 0 for x in created.values()) and any(x > 25 for x in created.values())
    # kidnapped back into the first room, walking east where only the room's cues are seen
    after = _walk(nav, types, xy, np.arange(-5.0, -1.0, 0.05), 0.0, rng, {})
    assert any(Event.LOST in est.events for _, est in after)
    # the travel is long enough to take a place (confirm_travel), but two places fit it
    assert 4.0 > RelocalisationParams().confirm_travel
    assert not any(Event.RELOCALISED in est.events for _, est in after)
    assert nav.lost


def _estimates(params, runtime_off=False, kidnap=False):
    rng = np.random.default_rng(11)
    types, xy = scattered_cues(np.random.default_rng(5), n=500, size=14.0, n_types=3)
    nav = Navigator(params)
    if runtime_off:
        nav.relocalisation = False
    xs = np.arange(-6.0, 6.0, 0.05)
    if kidnap:
        xs = np.concatenate([xs, np.arange(-3.0, 1.0, 0.05)])
    out = []
    for x in xs:
        est = nav.step(observe(types, xy, (x, 0.0, 0.0), rng, 0.5, 0.01))
        out.append((est.position.tobytes(), est.heading, est.place_cell, est.events, est.lost))
    return out


def test_same_seed_same_run_bit_for_bit_through_a_kidnap():
    a = _estimates(ON, kidnap=True)
    assert any(Event.RELOCALISED in e[3] for e in a)
    assert a == _estimates(ON, kidnap=True)


def test_relocalisation_that_never_triggers_leaves_the_run_unchanged():
    # a walk that never gets lost: switched on, off by parameter, or off at runtime, the
    # estimates are the same bits (the paper's model is what runs until a surprise)
    off = _estimates(NavigatorParams())
    assert _estimates(ON) == off
    assert _estimates(ON, runtime_off=True) == off


def test_new_parameters_are_checked():
    import pytest

    from predinav.model.params import ParameterError

    for bad in (
        {"ambiguity_ratio": 1.5},
        {"doubt_ratio": -0.1},
        {"max_hypotheses": 0},
        {"doubt_steps": 0},
        {"confirm_travel": -1.0},
        {"turn_distance": float("nan")},
        {"same_place_radius": 0.0},
        {"max_lost_travel": 0.0},
        {"twin_factor": 0},
    ):
        with pytest.raises(ParameterError, match=next(iter(bad))):
            RelocalisationParams(**bad)


def test_the_map_is_not_searched_beyond_max_lost_travel():
    # the kidnap of the first test relocalises; with the search limited to the first 0.5 BU of
    # being lost (less than a place needs to be taken) it never does, and the model stays lost
    rng = np.random.default_rng(11)
    types, xy = scattered_cues(np.random.default_rng(5), n=500, size=14.0, n_types=3)
    short = replace(ON, relocalisation=replace(ON.relocalisation, max_lost_travel=0.5))
    nav = Navigator(short)
    _walk(nav, types, xy, np.arange(-6.0, 6.0, 0.05), 0.0, rng, {})
    after = _walk(nav, types, xy, np.arange(-3.0, 1.0, 0.05), 0.0, rng, {})
    assert any(Event.LOST in est.events for _, est in after)
    assert not any(Event.RELOCALISED in est.events for _, est in after)
    assert nav.lost


def test_a_model_saved_while_lost_is_lost_when_reopened_and_finds_its_place(
    tmp_path, capsys, edit_map_state
):
    """The lost state is kept with a saved map: reopened mid-search, the model is still lost
    (its fragment's place cells not taken for the map's) and relocalises at the right place;
    saved after that, the fragment it left is remembered as abandoned. Without the lost state
    the reopened model would take the fragment for the map and never look."""
    import shutil

    from predinav.cli import main
    from predinav.store import open_or_create_map

    rng = np.random.default_rng(11)
    types, xy = scattered_cues(np.random.default_rng(5), n=500, size=14.0, n_types=3)
    path = tmp_path / "lost.map"
    nav, writer = open_or_create_map(path, ON)
    created: dict[int, float] = {}
    for x in np.arange(-6.0, 6.0, 0.05):
        est = nav.step(observe(types, xy, (x, 0.0, 0.0), rng, 0.5, 0.01))
        writer.after_step(nav, est)
        if Event.CREATED in est.events:
            created[est.linked] = x
    # kidnapped back to x = -3: walk on until lost, and a few steps more
    xs = list(np.arange(-3.0, 1.0, 0.05))
    k = 0
    while not nav.lost:
        writer.after_step(nav, nav.step(observe(types, xy, (xs[k], 0.0, 0.0), rng, 0.5, 0.01)))
        k += 1
    for _ in range(3):
        est = nav.step(observe(types, xy, (xs[k], 0.0, 0.0), rng, 0.5, 0.01))
        writer.after_step(nav, est)
        k += 1
        assert Event.RELOCALISED not in est.events
    saved = nav.lost_state
    writer.close(nav)
    assert saved.lost and nav.active_id in saved.fragment and saved.travel > 0.0
    assert not saved.fragment & set(created)
    assert main(["map", "info", str(path)]) == 0
    shown = [ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("lost & found")]
    assert len(shown) == 1 and f"lost for {saved.travel:.1f} BU" in shown[0]
    assert f"{len(saved.fragment)} place cell" in shown[0] and "made since" in shown[0]

    bare = tmp_path / "bare.map"
    shutil.copyfile(path, bare)
    # a new run from the map's origin (the command line's way) is not lost, but keeps the
    # fragment apart from the map, in the file too
    origin = tmp_path / "origin.map"
    shutil.copyfile(path, origin)
    for _ in range(2):
        nav_o, writer_o = open_or_create_map(origin)
        assert not nav_o.lost and nav_o.active_id == min(nav_o.graph.ids)
        assert saved.fragment | saved.abandoned <= nav_o.lost_state.abandoned
        writer_o.close(nav_o)
    nav2, writer2 = open_or_create_map(path, resume="last")
    assert nav2.lost and nav2.lost_state == saved
    found = None
    for x in xs[k:]:
        est = nav2.step(observe(types, xy, (x, 0.0, 0.0), rng, 0.5, 0.01))
        writer2.after_step(nav2, est)
        if Event.RELOCALISED in est.events:
            found = (x, est)
            break
        assert est.lost
    assert found is not None, "the reopened model goes on searching and finds its place"
    x_found, est = found
    assert est.linked in created
    assert abs((created[est.linked] + est.position[0]) - x_found) < 0.5
    writer2.close(nav2)
    nav3, writer3 = open_or_create_map(path, resume="last")
    assert not nav3.lost and saved.fragment <= nav3.lost_state.abandoned
    writer3.close(nav3)

    # the same map without its lost state: reopened, the model does not know it is lost
    edit_map_state(bare, lambda state: {k: v for k, v in state.items() if k != "lost"})
    nav4, writer4 = open_or_create_map(bare, resume="last")
    assert not nav4.lost
    walked = [nav4.step(observe(types, xy, (x, 0.0, 0.0), rng, 0.5, 0.01)) for x in xs[k:]]
    assert not any(Event.RELOCALISED in e.events or e.lost for e in walked)
    writer4.close(nav4)


def test_a_resumed_run_watches_for_surprises_as_the_uninterrupted_one(tmp_path):
    """N + M steps in one go, and N saved, reopened and continued for M: the same estimates and
    the same lost-and-found state, down to the running mean of the match quality."""
    from predinav.store import open_or_create_map

    types, xy = scattered_cues(np.random.default_rng(5), n=500, size=14.0, n_types=3)
    xs = np.arange(-6.0, 6.0, 0.05)

    def views(seed):
        rng = np.random.default_rng(seed)
        return [observe(types, xy, (x, 0.0, 0.0), rng, 0.5, 0.01) for x in xs]

    reference = Navigator(ON)
    ref = [reference.step(v) for v in views(2)]
    path = tmp_path / "r.map"
    nav, writer = open_or_create_map(path, ON)
    seen = views(2)
    n = 100
    for v in seen[:n]:
        writer.after_step(nav, nav.step(v))
    writer.close(nav)
    nav2, writer2 = open_or_create_map(path, resume="last")
    rest = [nav2.step(v) for v in seen[n:]]
    writer2.close(nav2)
    assert [(e.place_cell, *e.position, e.heading) for e in rest] == [
        (e.place_cell, *e.position, e.heading) for e in ref[n:]
    ]
    assert nav2.lost_state == reference.lost_state
    assert nav2.lost_state.recent_quality is not None


def test_a_lost_state_that_does_not_fit_the_map_is_refused():
    import pytest

    from predinav.errors import ContextError
    from predinav.model.navigator import LostState

    rng = np.random.default_rng(1)
    types, xy = scattered_cues(np.random.default_rng(5), n=500, size=14.0, n_types=3)
    nav = Navigator(ON)
    for x in np.arange(-6.0, -3.0, 0.05):
        nav.step(observe(types, xy, (x, 0.0, 0.0), rng, 0.5, 0.01))
    ids = set(nav.graph.ids)
    active = nav.active_id
    other = min(ids - {active})
    with pytest.raises(ContextError, match="which the map lacks"):
        nav.set_lost_state(LostState(abandoned=frozenset({max(ids) + 1})))
    with pytest.raises(ContextError, match="active place cell .* is abandoned"):
        nav.set_lost_state(LostState(abandoned=frozenset({active})))
    with pytest.raises(ContextError, match="not in the lost fragment"):
        nav.set_lost_state(LostState(lost=True, fragment=frozenset({other})))
    with pytest.raises(ContextError, match="fragment without being lost"):
        LostState(fragment=frozenset({active}))
    with pytest.raises(ContextError, match="travel"):
        LostState(lost=True, travel=float("inf"))
    for bad in ({"a"}, {-1}, {True}, 3, "12"):
        with pytest.raises(ContextError, match="abandoned must"):
            LostState(abandoned=bad)
    with pytest.raises(ContextError, match="recent_quality"):
        LostState(recent_quality=True)
    given = LostState(abandoned=[2, 1, 2])  # any iterable of ids: kept as a frozenset
    assert given.abandoned == frozenset({1, 2}) and hash(given) == hash(LostState(abandoned={1, 2}))
    before = nav.lost_state
    assert not before.lost and before.recent_quality is not None
    nav.set_lost_state(LostState(lost=True, travel=1.5, fragment=frozenset({active})))
    assert nav.lost and nav.lost_state.travel == 1.5


def _relocalised_after(confirm_misses: int, poor_every: int) -> tuple[int | None, bool]:
    """Kidnapped back to x = -3 and walking east, with every ``poor_every``-th view after the
    loss a poor one (twice its cues again in clutter): the steps to Event.RELOCALISED (None:
    not within the walk) and whether the place cell found is where the agent truly is."""
    from predinav.context import Context

    rng = np.random.default_rng(11)
    types, xy = scattered_cues(np.random.default_rng(5), n=500, size=14.0, n_types=3)
    params = replace(
        ON, relocalisation=replace(ON.relocalisation, confirm_misses=confirm_misses)
    )
    nav = Navigator(params)
    created: dict[int, float] = {}
    _walk(nav, types, xy, np.arange(-6.0, 6.0, 0.05), 0.0, rng, created)
    hide = np.random.default_rng(4)  # the clutter's own stream
    since_lost = None
    for k, x in enumerate(np.arange(-3.0, 3.0, 0.05)):
        view = observe(types, xy, (x, 0.0, 0.0), rng, 0.5, 0.01)
        if since_lost is not None and since_lost % poor_every == poor_every - 1:
            n = 2 * len(view)  # clutter: twice as many cues that fit nothing
            clutter_xy = hide.uniform([0.5, -5.0], [5.5, 5.0], (n, 2))
            view = Context(
                np.concatenate([view.types, hide.integers(0, 3, n)]),
                np.concatenate([view.xy, clutter_xy]),
            )
        est = nav.step(view)
        if since_lost is not None:
            since_lost += 1
        if Event.LOST in est.events:
            since_lost = 0
        if Event.RELOCALISED in est.events:
            right = abs((created[est.linked] + est.position[0]) - x) < 0.5
            return k, right
    return None, False


def test_a_followed_place_outlives_a_poor_view_but_is_taken_only_on_a_good_one():
    """With a poor view every 8 steps while lost, a place dropped at its first miss never
    gathers the travel it needs; allowed two misses in a row, it is followed through them and
    relocalised where the agent is. Without poor views the two agree."""
    strict, _ = _relocalised_after(0, poor_every=8)
    tolerant, right = _relocalised_after(2, poor_every=8)
    assert tolerant is not None and right
    assert strict is None or strict > tolerant
    plain0, right0 = _relocalised_after(0, poor_every=10**6)
    plain2, right2 = _relocalised_after(2, poor_every=10**6)
    assert plain0 is not None and right0 and right2 and plain2 <= plain0


def test_confirm_misses_is_validated():
    import pytest

    from predinav.model.params import ParameterError

    for bad in (-1, 1.5, True, "2"):
        with pytest.raises(ParameterError, match="confirm_misses must be an int >= 0"):
            RelocalisationParams(confirm_misses=bad)
    assert RelocalisationParams(confirm_misses=0).confirm_misses == 0


def test_a_place_is_taken_only_on_a_step_that_confirms_it():
    """However much travel and how many confirmations a followed place has gathered, the step
    at which it misses does not take it; the next step that confirms it does."""
    from predinav.model.navigator import _Hypothesis

    rng = np.random.default_rng(11)
    types, xy = scattered_cues(np.random.default_rng(5), n=500, size=14.0, n_types=3)
    nav = Navigator(ON)
    _walk(nav, types, xy, np.arange(-6.0, -2.0, 0.05), 0.0, rng, {})
    view = observe(types, xy, (-2.0, 0.0, 0.0), rng, 0.5, 0.01)
    cell = nav.active_id
    match = nav.primary.localise(view.types, view.xy, np.array([0.0]), np.array([0]),
                                 nav.position, None)  # fmt: skip
    held = _Hypothesis(cell, match, None, np.zeros(2), 0.0, count=100, travel=50.0)
    nav._new_hypotheses = lambda ctx, k=None: []  # no rival, no twin
    nav._fragment_fits = lambda best: True
    for misses, taken in ((1, False), (2, False), (0, True)):
        nav._follow_hypothesis = lambda ctx, hyp, m=misses: replace(held, misses=m)
        nav._hypotheses = [held]
        nav._twin_look = -(10**9)
        found = nav._search_map(view)
        assert (found is not None) == taken, misses
        if taken:
            assert found[0] == cell


def test_a_restored_surprise_streak_goes_on_where_it_was():
    """The lost state restored mid-streak: one surprising step after a restored surprise makes
    the model lost (``lost_steps`` 2), where a fresh streak needs two."""
    from predinav.model.navigator import LostState

    rng = np.random.default_rng(11)
    types, xy = scattered_cues(np.random.default_rng(5), n=500, size=14.0, n_types=3)
    other_types, other_xy = scattered_cues(np.random.default_rng(99), n=500, size=14.0, n_types=3)
    lost_at = {}
    for streak in (0, 1):
        nav = Navigator(ON)
        _walk(nav, types, xy, np.arange(-6.0, 0.0, 0.05), 0.0, rng, {})
        before = nav.lost_state
        nav.set_lost_state(replace(before, surprises=streak))
        assert nav.lost_state.surprises == streak
        for k in range(5):  # somewhere else entirely: every view a surprise
            est = nav.step(observe(other_types, other_xy, (0.05 * k, 0.0, 0.0), rng, 0.5, 0.01))
            if Event.LOST in est.events:
                lost_at[streak] = k
                break
    assert lost_at == {0: 1, 1: 0}
    assert LostState(surprises=1).surprises == 1


def _turn_while_lost(renew_quality: float):
    """Kidnapped to x = -3 facing west, turning on the spot (5 degrees a step) to face east, then
    walking east, among cues seen up to 20 BU away (the context update adds only those within
    8 BU, so it cannot keep the first fragment place cell up with the turn). Returns the
    estimates of the turn, the place cells linked while lost, and (steps after the turn, right
    place) of Event.RELOCALISED, or None."""
    rng = np.random.default_rng(11)
    types, xy = scattered_cues(np.random.default_rng(5), n=500, size=14.0, n_types=3)
    params = replace(ON, relocalisation=replace(ON.relocalisation, renew_quality=renew_quality),
                     renew_turn_deg=None)  # fmt: skip  # the fragment's renewal on the match alone
    nav = Navigator(params)
    created: dict[int, float] = {}
    seen = partial(observe, types, xy, rng=rng, angle_noise_deg=0.5, depth_noise=0.01,
                   max_range=20.0)  # fmt: skip
    for x in np.arange(-6.0, 6.0, 0.05):
        est = nav.step(seen((x, 0.0, 0.0)))
        if Event.CREATED in est.events and not est.lost:
            created[est.linked] = x
    turn = [nav.step(seen((-3.0, 0.0, h))) for h in np.deg2rad(np.arange(180.0, 0.0, -5.0))]
    linked = {(e.previous_place_cell, e.linked) for e in turn if Event.CREATED in e.events}
    for k, x in enumerate(np.arange(-3.0, 3.0, 0.05)):
        est = nav.step(seen((x, 0.0, 0.0)))
        if Event.RELOCALISED in est.events:
            right = abs((created[est.linked] + est.position[0]) - x) < 0.5
            return turn, nav, linked, (k, right)
    return turn, nav, linked, None


def test_a_lost_fragment_is_renewed_as_the_agent_turns_and_keeps_tracking():
    """Lost and turning on the spot, the view leaves what the fragment's place cell stored:
    renewed below ``renew_quality``, the fragment lays place cells linked one to the next and
    its match stays fair through the turn; without renewal the match fades toward nothing
    (tracked on such a match, the fragment's pose jumps and every followed place is lost). In
    both, the place seen on the walk after the turn is found where the agent is."""
    turn, nav, linked, found = _turn_while_lost(0.5)
    assert Event.LOST in turn[0].events or Event.LOST in turn[1].events
    after_loss = turn[2:]
    assert all(e.lost for e in after_loss)
    renewals = [(a, b) for a, b in linked if a is not None and nav.graph.has_edge(a, b)]
    assert len(renewals) >= 3  # new fragment place cells, each linked to the one before
    assert min(e.quality for e in after_loss) >= 0.4
    assert found is not None and found[1]
    plain_turn, _, _, plain_found = _turn_while_lost(0.0)
    qualities = [e.quality for e in plain_turn[2:] if Event.CREATED not in e.events]
    assert min(qualities) < 0.2  # the match fades as the turn goes on
    assert plain_found is not None and plain_found[1]


def test_renew_quality_is_validated():
    import pytest

    from predinav.model.params import ParameterError

    for bad in (-0.1, 1.5, float("nan")):
        with pytest.raises(ParameterError, match="renew_quality"):
            RelocalisationParams(renew_quality=bad)


def _door_views():
    """The views of a walk east past a door through which a room of many cues comes into view
    over 0.4 BU (each of its cues appears at its own point of the walk), and the x of each."""
    types, xy = scattered_cues(np.random.default_rng(5), n=400, size=10.0, n_types=3)
    room_types = np.random.default_rng(6).integers(0, 3, 600)
    room_xy = np.random.default_rng(7).uniform([1.0, -4.0], [5.0, 4.0], (600, 2))
    appears = -0.5 + 0.4 * np.random.default_rng(8).uniform(0.0, 1.0, 600)
    rng = np.random.default_rng(11)
    xs = np.arange(-3.0, 3.0, 0.05)
    views = []
    for x in xs:
        shown = appears < x
        views.append(
            observe(
                np.concatenate([types, room_types[shown]]),
                np.concatenate([xy, room_xy[shown]]),
                (x, 0.0, 0.0), rng, 0.5, 0.01,
            )
        )  # fmt: skip
    return views, xs


def _door_params(continuity_quality: float | None) -> NavigatorParams:
    return replace(
        NavigatorParams(),
        place_cell=PlaceCellParams(max_cues=1000),  # the room's cues all kept
        relocalisation=RelocalisationParams(
            enabled=True, continuity_quality=continuity_quality
        ),
    )


def _door_walk(continuity_quality: float | None):
    """Walk through the door (``_door_views``): the view leaves the active place cell's
    context far faster than a border cell is reached, and each view still fits the one before.
    Returns (x of each LOST, x of each CREATED, the navigator, the last x)."""
    views, xs = _door_views()
    nav = Navigator(_door_params(continuity_quality))
    lost, created = [], []
    for x, view in zip(xs, views, strict=True):
        est = nav.step(view)
        if Event.LOST in est.events:
            lost.append(float(x))
        if Event.CREATED in est.events:
            created.append(float(x))
    return lost, created, nav, float(xs[-1])


def test_a_view_fading_through_a_door_renews_the_place_cell_instead_of_getting_lost():
    plain_lost, _, _, _ = _door_walk(None)
    assert plain_lost and -0.5 <= plain_lost[0] <= 0.0  # without the test: lost at the door
    lost, created, nav, x_end = _door_walk(RelocalisationParams().continuity_quality)
    assert not lost and not nav.lost
    assert any(-0.5 <= x <= 0.0 for x in created)  # a new place cell where the view changed
    # one map: every place cell reached from the first, and the estimate where the agent is
    reach = nav.graph.reach_from(nav.graph.ids[0])
    assert set(reach) == set(nav.graph.ids)
    x_est = -3.0 + reach[nav.active_id].position[0] + nav.position[0]
    assert abs(x_est - x_end) < 0.3



def test_a_view_matched_in_the_view_before_leaves_no_scorer_in_the_cache():
    """Each watched step matches the view in the last one as a throwaway place cell: its scorer
    is dropped at once, so that the module's cache keeps the place cells it tracks."""
    views, _ = _door_views()
    nav = Navigator(_door_params(RelocalisationParams().continuity_quality))
    watched = 0
    for view in views:
        nav.step(view)
        watched += nav._continuity[1] is not None
        assert all(cid >= 0 for cid, _ in nav.primary._scorers)
    assert watched  # the door was watched


def test_continuity_quality_is_validated():
    import pytest

    from predinav.model.params import ParameterError

    assert RelocalisationParams(continuity_quality=None).continuity_quality is None
    for bad in (0.0, -0.1, 1.5, float("nan"), "0.4"):
        with pytest.raises(ParameterError, match="continuity_quality"):
            RelocalisationParams(continuity_quality=bad)


def test_a_run_resumed_while_the_views_are_watched_goes_on_as_the_uninterrupted_one(tmp_path):
    """Saved in the middle of the door's fade (a continuity watch under way), reopened and
    continued: the same estimates, events and lost state as the run that never stopped."""
    from predinav.store import open_or_create_map

    views, _ = _door_views()
    params = _door_params(RelocalisationParams().continuity_quality)
    reference = Navigator(params)
    ref, watched = [], []
    for k, v in enumerate(views):
        ref.append(reference.step(v))
        w = reference.view_watch
        if w is not None and w.pose is not None:
            watched.append(k)
    assert watched, "the fade must put a watch under way"
    n = watched[0] + 1  # saved just after the first watched step
    nav, writer = open_or_create_map(tmp_path / "d.map", params)
    for v in views[:n]:
        writer.after_step(nav, nav.step(v))
    assert nav.view_watch is not None and nav.view_watch.pose is not None
    writer.close(nav)
    nav2, writer2 = open_or_create_map(tmp_path / "d.map", resume="last")
    assert nav2.view_watch.lowest == nav.view_watch.lowest
    rest = [nav2.step(v) for v in views[n:]]
    writer2.close(nav2)
    assert [(e.place_cell, *e.position, e.heading, e.events) for e in rest] == [
        (e.place_cell, *e.position, e.heading, e.events) for e in ref[n:]
    ]
    assert nav2.lost_state == reference.lost_state


def test_the_switches_must_be_bools():
    import pytest

    from predinav.model.params import ParameterError

    for name in ("enabled", "with_self_motion"):
        with pytest.raises(ParameterError, match=name):
            RelocalisationParams(**{name: 1})


def _follow_with(quality: float | None, hold_ratio: float = 0.8):
    """A place followed in a place cell of a walked map, one step on (no movement), where the
    grid match lies where predicted at the given quality (None: no match). Returns the
    hypothesis one step on (None: dropped); it had 5 confirmations, 1 BU of travel and 1 miss."""
    from predinav.model.grid_module import ModuleMatch
    from predinav.model.navigator import _Hypothesis

    rng = np.random.default_rng(11)
    types, xy = scattered_cues(np.random.default_rng(5), n=500, size=14.0, n_types=3)
    params = replace(ON, relocalisation=replace(ON.relocalisation, hold_ratio=hold_ratio))
    nav = Navigator(params)
    _walk(nav, types, xy, np.arange(-6.0, 0.0, 0.05), 0.0, rng, {})
    cell = next(c for c in nav.graph.ids if c != nav.active_id)

    def matched(c, heading, position, q):
        return ModuleMatch(c, heading, position, 10.0 * q, q, heading, (0, 0), position,
                           np.array([0]), np.array([q]))  # fmt: skip

    def track(module, ctx, heading, position, place_cell=None):
        if quality is None:
            return None
        return matched(place_cell.id, heading, np.array(position, dtype=float), quality)

    nav._track = track
    hyp = _Hypothesis(cell, matched(cell, 0.0, np.zeros(2), 0.6), nav.active_id,
                      nav._pos.copy(), nav._heading, count=5, travel=1.0, misses=1)  # fmt: skip
    view = observe(types, xy, (0.0, 0.0, 0.0), rng, 0.5, 0.01)
    return nav._follow_hypothesis(view, hyp)


def test_a_view_that_fits_a_followed_place_less_well_holds_it_without_evidence():
    """Where the place puts it, a view at a quality below confirm_quality but at least
    hold_ratio of it is neither a confirmation (count and travel unchanged) nor a miss (misses
    unchanged); below that band it is a miss, and hold_ratio 1 makes every such view one."""
    confirm = ON.relocalisation.confirm_quality
    band = 0.9 * confirm  # within the default band (hold_ratio 0.8)
    held = _follow_with(band)
    assert held.misses == 1 and held.count == 5 and held.travel == 1.0
    missed = _follow_with(0.7 * confirm)
    assert missed.misses == 2 and missed.count == 5 and missed.travel == 1.0
    assert _follow_with(band, hold_ratio=1.0).misses == 2
    confirmed = _follow_with(confirm)
    assert confirmed.misses == 0 and confirmed.count == 6
    assert _follow_with(None) is None


def test_hold_ratio_is_validated():
    import pytest

    from predinav.model.params import ParameterError

    for bad in (-0.1, 1.5, float("nan")):
        with pytest.raises(ParameterError, match="hold_ratio"):
            RelocalisationParams(hold_ratio=bad)


def test_the_search_tries_only_the_best_candidates_outside_the_lost_fragments():
    """However many place cells the lost fragments hold, the cascade's candidates tried by the
    grid match each step are the ``candidates`` best outside them."""
    rng = np.random.default_rng(11)
    types, xy = scattered_cues(np.random.default_rng(5), n=500, size=14.0, n_types=3)
    nav = Navigator(ON)
    _walk(nav, types, xy, np.arange(-6.0, 6.0, 0.05), 0.0, rng, {})
    ids = list(nav.graph.ids)
    assert len(ids) >= 8
    nav._fragment = set(ids[:2])
    nav._abandoned = {ids[2]}
    # the fragments' cells ranked between the others
    ranked = [(c, 1.0, 0.0) for c in [ids[3], ids[0], ids[4], ids[1], ids[2], *ids[5:]]]

    class Index:
        def query(self, ctx, k):
            return ranked[:k]

    nav._place_index = lambda: Index()
    tried: list[int] = []
    localise = nav.primary.localise

    def counting(*args, place_cell=None, **kw):
        tried.append(place_cell.id)
        return localise(*args, place_cell=place_cell, **kw)

    nav.primary.localise = counting
    view = observe(types, xy, (-3.0, 0.0, 0.0), rng, 0.5, 0.01)
    nav._new_hypotheses(view)
    k = ON.relocalisation.candidates
    assert tried == ids[3 : 3 + k]
    tried.clear()
    nav._new_hypotheses(view, 1)
    assert tried == ids[3:4]
