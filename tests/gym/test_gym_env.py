"""predinav/BlockWorld-v0: the Gymnasium contract, the actions, the observation, the seeding."""

import subprocess
import sys

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")  # optional extra; in the test extra for CI

from gymnasium.utils.env_checker import check_env  # noqa: E402

import predinav.gym  # noqa: E402, F401 - registers the environment
from predinav.context import N_CUE_TYPES  # noqa: E402
from predinav.gym.env import BlockWorldEnv  # noqa: E402
from predinav.sim import load_scenario  # noqa: E402

ENV_ID = "predinav/BlockWorld-v0"


@pytest.fixture(scope="module")
def loop():
    return load_scenario("loop")


def test_check_env_passes_without_and_with_rgb_rendering(loop):
    for mode in (None, "rgb_array"):
        env = gym.make(ENV_ID, scenario=loop, render_mode=mode)
        check_env(env.unwrapped)
        env.close()


def test_registered_and_truncated_by_the_time_limit(loop):
    assert ENV_ID in gym.registry
    env = gym.make(ENV_ID, scenario=loop, max_episode_steps=3)
    env.reset(seed=0)
    flags = [env.step(0)[3] for _ in range(3)]
    assert flags == [False, False, True]
    env.close()


def test_importing_predinav_registers_nothing():
    code = (
        "import gymnasium, predinav, predinav.sim, predinav.viewer\n"
        f"assert {ENV_ID!r} not in gymnasium.registry\n"
        f"env = gymnasium.make('predinav.gym:{ENV_ID}', scenario='corridor')\n"
        f"assert {ENV_ID!r} in gymnasium.registry\n"
        "assert env.unwrapped.scenario.name == 'corridor'\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)


def test_the_four_arrow_keys(loop):
    env = BlockWorldEnv(loop)
    _, info = env.reset(seed=0)
    x0, y0, h0 = info["true_pose"]  # (3, 3) facing north
    _, _, _, _, info = env.step(0)  # up: forward
    np.testing.assert_allclose(info["true_pose"], [x0, y0 + loop.speed, h0], atol=1e-12)
    _, _, _, _, info = env.step(1)  # down: backward
    np.testing.assert_allclose(info["true_pose"], [x0, y0, h0], atol=1e-12)
    _, _, _, _, info = env.step(2)  # left: counter-clockwise
    np.testing.assert_allclose(info["true_pose"], [x0, y0, h0 + loop.turn_rate], atol=1e-12)
    _, _, _, _, info = env.step(3)  # right: clockwise
    np.testing.assert_allclose(info["true_pose"], [x0, y0, h0], atol=1e-12)
    assert info["blocked"] is False
    with pytest.raises(Exception, match="action"):
        env.step(4)


def test_observation_is_the_padded_context_and_the_estimate(loop):
    env = BlockWorldEnv(loop, max_cues=64)
    obs, info = env.reset(seed=5)
    for _ in range(20):
        obs, *_, info = env.step(0)
    ctx = env.session.observation.context
    n = len(ctx)
    assert 0 < n <= 64
    assert int(obs["cue_count"]) == n == int(obs["cue_mask"].sum())
    np.testing.assert_array_equal(obs["cue_types"][:n], ctx.types)
    assert np.all(obs["cue_types"][n:] == -1)
    np.testing.assert_allclose(obs["cue_xy"][:n], ctx.xy, rtol=1e-6, atol=1e-5)
    assert np.all(obs["cue_xy"][n:] == 0)
    est = env.session.estimate
    np.testing.assert_allclose(obs["estimate"], [*est.position, est.heading], atol=1e-5)
    assert obs["estimate_valid"][0] == 1
    assert env.observation_space.contains(obs)
    assert obs["cue_types"].max() < N_CUE_TYPES
    # the model tracks itself: the global estimate is near the truth
    assert info["error_bu"] < 0.3


def test_too_many_cues_keeps_the_nearest(loop):
    env = BlockWorldEnv(loop, max_cues=5)
    obs, _ = env.reset(seed=0)
    ctx = env.session.observation.context
    assert len(ctx) > 5
    dist = np.hypot(ctx.xy[:, 0], ctx.xy[:, 1])
    kept = np.hypot(obs["cue_xy"][:, 0], obs["cue_xy"][:, 1])
    assert int(obs["cue_count"]) == 5
    np.testing.assert_allclose(np.sort(kept), np.sort(dist)[:5], rtol=1e-6)


def test_same_seed_same_rollout_other_seed_other_noise(loop):
    def rollout(seed):
        env = BlockWorldEnv(loop)
        obs, _ = env.reset(seed=seed)
        out = [obs]
        for a in [0] * 10 + [2] * 3:
            out.append(env.step(a)[0])
        return out

    a, b, c = rollout(7), rollout(7), rollout(8)
    for oa, ob in zip(a, b, strict=True):
        for k in oa:
            np.testing.assert_array_equal(oa[k], ob[k])
    assert not np.array_equal(a[-1]["cue_xy"], c[-1]["cue_xy"])  # perception noise differs


def test_exploration_reward_counts_new_place_cells(loop):
    env = BlockWorldEnv(loop)
    _, info = env.reset(seed=0)
    assert info["place_cells"] == 1  # created at reset, not rewarded
    total = 0.0
    for _ in range(80):  # 4 BU north: past the first border
        _, r, terminated, truncated, info = env.step(0)
        total += r
        assert not terminated and not truncated
    assert info["place_cells"] >= 2
    assert total == info["place_cells"] - 1
    env2 = BlockWorldEnv(loop, reward="tracking")
    env2.reset(seed=0)
    _, r, *_, info = env2.step(0)
    assert r == pytest.approx(-info["error_bu"])


def test_rgb_array_render_is_the_viewer_frame(loop):
    env = BlockWorldEnv(loop, render_mode="rgb_array")
    env.reset(seed=0)
    first = env.render()
    for _ in range(10):
        env.step(2)
    second = env.render()
    assert first.shape == (768, 1280, 3) and first.dtype == np.uint8
    assert len(np.unique(first.reshape(-1, 3), axis=0)) > 50
    assert np.count_nonzero(np.any(first != second, axis=-1)) > 200
    env.close()


def test_bad_arguments_are_refused(loop):
    with pytest.raises(Exception, match="render_mode"):
        BlockWorldEnv(loop, render_mode="ansi")
    with pytest.raises(Exception, match="reward"):
        BlockWorldEnv(loop, reward="money")
    with pytest.raises(Exception, match="max_cues"):
        BlockWorldEnv(loop, max_cues=0)


def test_human_render_shows_the_frame_in_a_window(loop):
    pygame = pytest.importorskip("pygame")
    env = BlockWorldEnv(loop, render_mode="human")
    env.reset(seed=0)
    assert env.render() is None
    env.step(0)
    window = pygame.display.get_surface()
    assert window is not None and window.get_size() == (1280, 768)
    pixels = pygame.image.tobytes(window, "RGB")
    assert len(set(pixels[::997])) > 10  # something was drawn
    env.close()
    assert not pygame.display.get_init()


def test_without_gymnasium_the_import_names_the_extra():
    code = (
        "import sys\n"
        "sys.modules['gymnasium'] = None\n"
        "from predinav.errors import DependencyMissing\n"
        "try:\n"
        "    import predinav.gym\n"
        "except DependencyMissing as exc:\n"
        "    assert 'pip install \"predinav[gym]\"' in str(exc), exc\n"
        "else:\n"
        "    raise SystemExit('no error')\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)
