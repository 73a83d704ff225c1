import numpy as np
import pytest

import slam_env
from slam_env import LandmarkSLAMEnv, Overlay
from slam_env.render import ellipse_points


def test_rgb_frame_shape_and_content():
    env = LandmarkSLAMEnv(render_mode="rgb_array", render_size=400)
    env.reset(seed=0)
    blank = env.render()
    assert blank.shape == (400, 400, 3) and blank.dtype == np.uint8
    for _ in range(8):
        env.step(np.array([3.0, 0.0]))
    frame = env.render()
    # landmark blue and ray red are present
    assert np.any(np.all(frame == (30, 70, 200), axis=-1))
    assert np.any(np.all(frame == (230, 60, 60), axis=-1))


def test_overlay_is_drawn():
    env = LandmarkSLAMEnv(render_mode="rgb_array")
    env.reset(seed=0)
    before = env.render()
    env.set_overlay(
        Overlay(
            particle_poses=np.array([[0.0, 5.0, 0.0], [1.0, 5.0, 0.0]]),
            path=np.array([[0.0, 0.0], [50.0, 50.0]]),
            landmark_means=np.array([[50.0, 50.0]]),
            landmark_covs=np.array([[[4.0, 1.0], [1.0, 2.0]]]),
        )
    )
    after = env.render()
    below_legend = after[LEGEND_ROWS:]  # the legend shows the overlay's colours too
    assert np.any(np.all(below_legend == (230, 130, 0), axis=-1))  # estimated path
    assert np.any(np.all(below_legend == (160, 0, 160), axis=-1))  # ellipse
    assert not np.array_equal(before[LEGEND_ROWS:], below_legend)


#: rows of a 600-pixel frame that the legend and the time stamp can occupy
LEGEND_ROWS = 6 + 8 * 20


def test_frames_carry_a_legend_and_the_time():
    env = LandmarkSLAMEnv(render_mode="rgb_array")
    env.reset(seed=0)
    first = env.render()
    for _ in range(40):
        env.step(np.array([3.0, 0.0]))
    later = env.render()
    corner = (slice(0, 30), slice(0, 200))  # the first line: "t = ... s"
    assert not np.array_equal(first[corner], later[corner])  # the time stamp moved on (1.0 s)
    legend = later[:LEGEND_ROWS, :16]
    assert np.any(np.all(legend == (30, 70, 200), axis=-1))  # the landmarks' swatch
    assert not np.any(np.all(legend == (20, 160, 20), axis=-1))  # no particles' entry without an overlay
    env.set_overlay(Overlay(particle_poses=np.zeros((2, 3))))
    legend = env.render()[:LEGEND_ROWS, :16]
    assert np.any(np.all(legend == (20, 160, 20), axis=-1))


def test_overlay_rejects_bad_shapes():
    with pytest.raises(ValueError, match="particle_poses"):
        Overlay(particle_poses=np.zeros((3, 2)))
    with pytest.raises(ValueError, match="landmark_covs"):
        Overlay(landmark_covs=np.zeros((1, 2, 2)))
    with pytest.raises(TypeError, match="overlay"):
        LandmarkSLAMEnv().set_overlay({"path": []})


def test_ellipse_points_are_two_sigma():
    cov = np.array([[4.0, 1.0], [1.0, 2.0]])
    pts = ellipse_points(np.array([[1.0, 2.0]]), cov[None], n=16)[0] - [1.0, 2.0]
    mahalanobis2 = np.einsum("ni,ij,nj->n", pts, np.linalg.inv(cov), pts)
    np.testing.assert_allclose(mahalanobis2, 4.0, rtol=1e-12)
    # the widest point is at 2 sigma along the major axis
    assert np.linalg.norm(pts, axis=1).max() == pytest.approx(2 * np.sqrt(np.linalg.eigvalsh(cov).max()))


def test_walls_are_drawn():
    env = LandmarkSLAMEnv(scenario="walls", render_mode="rgb_array")
    env.reset(seed=0)
    assert np.any(np.all(env.render() == (0, 0, 0), axis=-1))


def test_render_without_mode_warns():
    env = slam_env.LandmarkSLAMEnv()
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.render() is None


def test_record_video_writes_an_mp4(tmp_path):
    """The ``video`` extra: Gymnasium's RecordVideo writes the rgb_array frames as MP4."""
    pytest.importorskip("moviepy")
    import gymnasium as gym
    from gymnasium.wrappers import RecordVideo

    env = gym.make("slam_env/LandmarkSLAM-v0", render_mode="rgb_array", max_episode_steps=40)
    folder = tmp_path / "videos"  # a folder RecordVideo makes: an existing one draws its overwrite warning
    env = RecordVideo(env, str(folder), episode_trigger=lambda episode: True, disable_logger=True)
    env.reset(seed=0)
    done = False
    while not done:
        _, _, terminated, truncated, _ = env.step(np.array([3.0, 0.0]))
        done = terminated or truncated
    env.close()
    (video,) = folder.glob("*.mp4")
    assert video.stat().st_size > 1000
    assert video.read_bytes()[4:8] == b"ftyp"  # an MP4 container
