"""HandReach-v0's render modes: rgb_array frames (what they show, their speed), the human
window's contract, render_fps, and Gymnasium's RecordVideo / HumanRendering wrappers."""
import pickle
import time
import warnings

import gymnasium
import numpy as np
import pytest

import handreach  # noqa: F401  (registers HandReach-v0)
from handreach.rl import HandReachEnv
from handreach.rl import rendering

HAND_AT, TARGET_AT = (0.06, 0.06), (0.24, 0.24)


def eye_cells(frame):
    """The grey level of each cell of the sensor image, [ix, iy] with iy = 0 at the bottom."""
    side = rendering.EYE_SIZE // 5
    left, bottom = rendering.HEIGHT + rendering.EYE_MARGIN, (rendering.HEIGHT + rendering.EYE_SIZE) // 2
    cells = np.empty((5, 5))
    for ix in range(5):
        for iy in range(5):
            cells[ix, iy] = frame[bottom - iy * side - side // 2, left + ix * side + side // 2, 0]
    return cells


def pixel_of(x, y):
    """(row, column) of the point (x, y) [m] on the arm panel."""
    x_low, x_high, y_low, y_high = rendering.ARM_VIEW
    scale = rendering.HEIGHT / (x_high - x_low)
    return int((y_high - y) * scale), int((x - x_low) * scale)


def test_rgb_array_frame_shows_the_sensor_image_and_the_squares():
    env = HandReachEnv(render_mode="rgb_array")
    env.reset(options={"start": HAND_AT, "target": TARGET_AT})
    frame = env.render()
    assert frame.shape == (320, 600, 3) and frame.dtype == np.uint8
    # Each square (side 0.06 m) centred on a cell corner covers a quarter of four cells:
    # grey 255 (1 - 0.25) there, white elsewhere.
    expected = np.full((5, 5), 255.0)
    expected[0:2, 0:2] = expected[3:5, 3:5] = round(255 * 0.75)
    np.testing.assert_array_equal(eye_cells(frame), expected)
    # The target square is red at its centre's corner regions; the hand square blue.
    assert tuple(frame[pixel_of(TARGET_AT[0] + 0.02, TARGET_AT[1] + 0.02)]) == rendering.TARGET_COLOR
    assert tuple(frame[pixel_of(HAND_AT[0] + 0.02, HAND_AT[1] - 0.02)]) == rendering.HAND_COLOR


def test_frames_follow_the_arm_and_are_fast():
    env = gymnasium.make("HandReach-v0", render_mode="rgb_array")
    env.reset(options={"start": (0.0, 0.25), "target": (0.25, 0.05)})
    first = env.render()
    for _ in range(10):
        env.step(np.array([1.0, 0.0]))
    moved = env.render()
    assert moved.shape == first.shape and not np.array_equal(moved, first)
    env.reset(options={"start": (0.0, 0.25), "target": (0.25, 0.05)})
    np.testing.assert_array_equal(env.render(), first)
    times = []
    for _ in range(21):
        t0 = time.perf_counter()
        env.render()
        times.append(time.perf_counter() - t0)
    assert np.median(times) < 0.020      # under 20 ms a frame (about 3 ms on the 2-core dev machine)


def test_render_fps_is_one_over_dt():
    assert HandReachEnv().metadata["render_fps"] == 50.0
    assert HandReachEnv(dt=0.01).metadata["render_fps"] == 100.0
    assert gymnasium.make("HandReach-v0", dt=0.01, render_mode="rgb_array").metadata["render_fps"] == 100.0
    assert set(HandReachEnv.metadata["render_modes"]) == {"rgb_array", "human"}


def test_render_without_a_mode_warns_and_returns_none():
    env = HandReachEnv()
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.render() is None


def test_human_mode_shows_a_frame_at_every_reset_and_step(monkeypatch):
    shown = []

    class Window:
        def __init__(self, fps):
            shown.append(fps)

        def show(self, frame):
            shown.append(frame)

        def close(self):
            shown.append("closed")

    monkeypatch.setattr(rendering, "HumanWindow", Window)
    env = gymnasium.make("HandReach-v0", render_mode="human")
    env.reset(seed=0)
    env.step(np.zeros(2))
    assert env.render() is None
    env.close()
    assert shown[0] == 50.0 and shown[-1] == "closed"
    frames = shown[1:-1]
    assert len(frames) == 3 and all(f.shape == (320, 600, 3) for f in frames)


def test_human_mode_without_a_display_is_made_and_warns_once_when_a_frame_is_shown():
    """As Gymnasium's checker needs: the env is made in human mode without a display; the first
    frame that needs the window warns in one line, and no frame after it warns again."""
    import matplotlib
    if matplotlib.get_backend().lower() != "agg":
        pytest.skip("a display is available")
    env = HandReachEnv(render_mode="human")              # no window yet: nothing to report
    with pytest.warns(UserWarning, match="render_mode = 'human' needs a display") as caught:
        env.reset(seed=0)
    assert len(caught) == 1 and "\n" not in str(caught[0].message)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env.step(np.zeros(2))
        assert env.render() is None
        env.close()


def test_sb3_make_vec_env_one_liner_works():
    """SB3 passes render_mode='rgb_array'; the frames come through its VecEnv."""
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.env_util import make_vec_env
    envs = make_vec_env("HandReach-v0", n_envs=2, seed=0)
    obs = envs.reset()
    assert obs.shape == (2, 65)
    envs.step(np.zeros((2, 2)))
    frames = envs.get_images()
    assert len(frames) == 2 and frames[0].shape == (320, 600, 3)


def test_record_video_writes_a_video(tmp_path):
    pytest.importorskip("moviepy")
    from gymnasium.wrappers import RecordVideo
    env = RecordVideo(gymnasium.make("HandReach-v0", render_mode="rgb_array"), str(tmp_path / "videos"),
                      episode_trigger=lambda k: True)
    env.reset(seed=0)
    for _ in range(20):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if terminated or truncated:
            break
    env.close()
    assert list((tmp_path / "videos").glob("*.mp4"))


def test_human_rendering_wrapper_takes_the_frames(monkeypatch):
    pytest.importorskip("pygame")
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    from gymnasium.wrappers import HumanRendering
    env = HumanRendering(gymnasium.make("HandReach-v0", render_mode="rgb_array"))
    env.reset(seed=0)
    env.step(np.zeros(2))
    env.close()


def test_human_window_draws_into_one_figure_at_render_fps(monkeypatch):
    """The window's own logic on Agg, posing as an interactive backend (no display here)."""
    import matplotlib
    import matplotlib.pyplot as plt
    paused = []
    monkeypatch.setattr(matplotlib, "get_backend", lambda: "TkAgg")
    monkeypatch.setattr(plt, "pause", paused.append)
    window = rendering.HumanWindow(50.0)
    black = np.zeros((rendering.HEIGHT, rendering.WIDTH, 3), np.uint8)
    try:
        window.show(black)
        figure = window._figure
        window.show(black + 255)
        assert window._figure is figure and (window._image.get_array() == 255).all()
        assert paused == [0.02, 0.02]                   # 1 / render_fps s a frame
        clone = pickle.loads(pickle.dumps(window))      # a pickled env opens its own window
        assert clone._figure is None and clone.fps == 50.0
        plt.close(figure)                               # the user closed the window: a new one opens
        window.show(black)
        assert window._figure is not figure
        window.close()
        assert window._figure is None
    finally:
        plt.ioff()
        plt.close("all")
