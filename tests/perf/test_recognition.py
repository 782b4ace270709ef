"""Place recognition: the exact stage against the reference Eq. 4, the recognizer against brute
force."""

import math

import numpy as np
import pytest

from predinav.context import Context
from predinav.model import kernels
from predinav.model.recognition import (
    PlaceRecognizer,
    RecognitionError,
    RecognitionParams,
    rotation_activities,
)

ALPHA = 1.5
H360 = np.arange(360) * (2 * math.pi / 360)


def _context(rng, n, n_types=4, extent=6.0):
    return Context(rng.integers(0, n_types, n), rng.uniform(-extent, extent, (n, 2)))


def _brute_force(stored: dict[int, Context], query: Context, headings_idx=None):
    """Normalised Eq. 1 of every stored place with the reference kernel ("max_self")."""
    s_obs = kernels.place_cell_activity_reference(
        query.types, query.xy, query.types, query.xy, np.zeros(1), ALPHA
    )[0]
    out = {}
    idx = np.arange(360) if headings_idx is None else headings_idx
    for pid, c in stored.items():
        acts = kernels.place_cell_activity_reference(
            query.types, query.xy, c.types, c.xy, H360[idx], ALPHA
        )
        s_pc = kernels.place_cell_activity_reference(c.types, c.xy, c.types, c.xy, np.zeros(1),
                                                     ALPHA)[0]  # fmt: skip
        norm = max(s_obs, s_pc)
        k = int(np.argmax(acts))
        out[pid] = (float(np.clip(acts[k] / norm, -1, 1)) if norm > 0 else 0.0, int(idx[k]))
    return out


@pytest.mark.parametrize("seed", range(4))
def test_rotation_activities_equal_reference(seed):
    rng = np.random.default_rng(seed)
    o = _context(rng, int(rng.integers(1, 50)), 6)
    p = _context(rng, int(rng.integers(1, 80)), 6)
    if seed == 0:  # a cue at the origin (every heading), cues at exactly alpha
        o = Context(np.r_[o.types, 1], np.vstack([o.xy, [0.0, 0.0]]))
        p = Context(np.r_[p.types, 1, 1], np.vstack([p.xy, [1e-13, 0.0], [1.5, 0.0]]))
    ref = kernels.place_cell_activity_reference(o.types, o.xy, p.types, p.xy, H360, ALPHA)
    got = rotation_activities(o.types, o.xy, p.types, p.xy, 360, ALPHA)
    np.testing.assert_allclose(got, ref, atol=1e-9, rtol=0)


def test_identical_and_rotated_views_are_recognised_with_their_heading():
    rng = np.random.default_rng(1)
    stored = {i: _context(rng, 40) for i in range(30)}
    rec = PlaceRecognizer()
    for pid, c in stored.items():
        rec.add(pid + 100, c)
    assert len(rec) == 30 and 117 in rec
    # the egocentric view of place 117 seen with heading 40 degrees: rotating it by 40 degrees
    # takes it back into the place frame
    view = stored[17].rotated(-math.radians(40.0))
    (pid, score, heading), *_ = rec.query(view)
    assert pid == 117 and score == pytest.approx(1.0, abs=1e-9)
    assert math.degrees(heading) == pytest.approx(40.0, abs=1e-6)
    # the same with a heading prior, searched only around it
    (pid, score, heading), *_ = rec.query(view, heading=math.radians(35.0))
    assert pid == 117 and math.degrees(heading) == pytest.approx(40.0, abs=1e-6)


@pytest.mark.parametrize("prior", [None, 2.0])
def test_exhaustive_equals_brute_force(prior):
    rng = np.random.default_rng(2)
    stored = {i: _context(rng, int(rng.integers(5, 40))) for i in range(25)}
    rec = PlaceRecognizer(RecognitionParams(window_deg=15.0))
    for pid, c in stored.items():
        rec.add(pid, c)
    idx = None
    if prior is not None:
        k0 = round(prior / (2 * math.pi / 360))
        idx = np.mod(np.arange(k0 - 15, k0 + 16), 360)
    for _ in range(3):
        query = _context(rng, 30)
        brute = _brute_force(stored, query, idx)
        best_id = max(brute, key=lambda p: (brute[p][0], -p))
        top = rec.query_exhaustive(query, 1, heading=prior)
        assert top[0][0] == best_id
        assert top[0][1] == pytest.approx(brute[best_id][0], abs=1e-9)
        assert round(math.degrees(top[0][2])) % 360 == brute[best_id][1]
        # k > 1: every place scored, sorted, equal to brute force
        ranked = rec.query_exhaustive(query, 25, heading=prior)
        assert [r[1] for r in ranked] == sorted((r[1] for r in ranked), reverse=True)
        for pid, score, _ in ranked:
            assert score == pytest.approx(brute[pid][0], abs=1e-9)
        # the fast query scores its answers exactly too
        for pid, score, _ in rec.query(query, 5, heading=prior):
            assert score == pytest.approx(brute[pid][0], abs=1e-9)


def test_remove_and_compaction_keep_the_rest():
    rng = np.random.default_rng(3)
    stored = {i: _context(rng, 20) for i in range(200)}
    rec = PlaceRecognizer()
    for pid, c in stored.items():
        rec.add(pid, c)
    for pid in range(0, 150):  # more than half: the storage is compacted
        rec.remove(pid)
    assert len(rec) == 50 and 10 not in rec
    assert rec._cue["types"].size < 100 * 20  # compacted: forgotten cues were dropped
    view = stored[160]
    assert rec.query(view)[0][0] == 160
    assert rec.query(stored[10])[0][0] != 10
    np.testing.assert_array_equal(rec.context_of(160).xy, stored[160].xy)
    rec.add(160, stored[5])  # replacing a place
    assert rec.query(stored[5])[0][0] == 160 and len(rec) == 50
    with pytest.raises(RecognitionError, match="not stored"):
        rec.remove(10)


def test_bad_input_and_empty():
    rec = PlaceRecognizer()
    assert rec.query(Context.empty()) == []
    rec.add(1, Context(np.array([0]), np.array([[1.0, 0.0]])))
    assert rec.query(Context.empty()) == []
    with pytest.raises(RecognitionError, match="Context"):
        rec.add(2, np.zeros((3, 2)))
    with pytest.raises(RecognitionError, match="window_deg"):
        rec.query(Context(np.array([0]), np.array([[1.0, 0.0]])), heading=0.0, window_deg=400)
    with pytest.raises(RecognitionError, match="n_candidates"):
        RecognitionParams(n_candidates=0)
    with pytest.raises(RecognitionError, match="normalisation"):
        RecognitionParams(normalisation="none")


def test_memory_per_place_is_small():
    rng = np.random.default_rng(4)
    rec = PlaceRecognizer()
    for i in range(500):
        rec.add(i, _context(rng, 100))
    assert rec.nbytes / 500 < 50_000


def _perturbed_view(rng, ctx: Context, heading: float, noise: float) -> Context:
    """The egocentric view of a stored place seen with ``heading``, with jittered cues."""
    jitter = Context(ctx.types, ctx.xy + rng.normal(0.0, noise, ctx.xy.shape))
    return jitter.rotated(-heading)


@pytest.mark.parametrize("n_stage0", [0, 100])
def test_cascade_top1_equals_exhaustive_on_clear_revisits(n_stage0):
    # 400 random places of 60 cues out to 15 BU; each query is a stored place seen again with
    # 0.05 BU of jitter at a heading within the prior's window: its true place wins Eq. 1 by a
    # wide margin, so every candidate stage must hand it on, and the exact stage must return
    # the exhaustive answer with the very same score and heading (with and without the
    # outer-half pre-pass, here keeping 100 of the 400 places)
    rng = np.random.default_rng(7)
    stored = [_context(rng, 60, 6, 15.0) for _ in range(400)]
    rec = PlaceRecognizer(RecognitionParams(n_stage0=n_stage0))
    for pid, c in enumerate(stored):
        rec.add(pid, c)
    for _ in range(8):
        i = int(rng.integers(400))
        h = float(rng.uniform(0, 2 * math.pi))
        prior = h + math.radians(float(rng.uniform(-15, 15)))
        view = _perturbed_view(rng, stored[i], h, 0.05)
        (best_id, best_score, best_h), *_ = rec.query_exhaustive(view, 1, heading=prior)
        assert best_id == i and best_score > 0.5  # the premise: a clear winner
        (pid, score, got_h), *_ = rec.query(view, 1, heading=prior)
        assert (pid, got_h) == (best_id, best_h)
        assert score == best_score
        assert rec.last_evaluated <= rec.params.n_candidates


def test_cascade_with_every_place_as_candidate_is_exhaustive():
    # hard queries (unrelated random views, small margins): when the stages pass every place
    # on, the cascade is the exhaustive search, ties and headings included
    rng = np.random.default_rng(8)
    stored = [_context(rng, int(rng.integers(10, 50)), 4, 8.0) for _ in range(40)]
    stored += [stored[3]] * 3  # identical copies: the first stored one wins the tie
    params = RecognitionParams(n_stage1=len(stored), n_candidates=len(stored))
    rec = PlaceRecognizer(params)
    for pid, c in enumerate(stored):
        rec.add(pid, c)
    for prior in (None, 1.0):
        for _ in range(3):
            query = _context(rng, 30, 4, 8.0)
            got = rec.query(query, 1, heading=prior)
            assert rec.last_evaluated == len(stored)  # the cascade ran, and scored them all
            assert got == rec.query_exhaustive(query, 1, heading=prior)
        view = stored[3].rotated(-0.5)
        assert rec.query(view, 1, heading=prior)[0][0] == 3
        assert rec.query_exhaustive(view, 1, heading=prior)[0][0] == 3


def test_candidate_stage_ranks_the_true_place_first():
    # the first stage alone (max-pooled polar fields over the heading window) puts a clear
    # revisit at the top of all 200 places
    rng = np.random.default_rng(9)
    stored = [_context(rng, 60, 6, 15.0) for _ in range(200)]
    rec = PlaceRecognizer()
    for pid, c in enumerate(stored):
        rec.add(pid, c)
    for i in (5, 77, 150):
        view = _perturbed_view(rng, stored[i], 2.0, 0.05)
        scores = rec.candidate_scores(view, heading=2.1)
        assert int(np.argmax(scores)) == i
