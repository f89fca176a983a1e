"""Recording an episode with Gymnasium's RecordVideo (the ``video`` extra brings moviepy)."""

import gymnasium as gym
import numpy as np
from conftest import skip_without

from ga_drive_env import ENV_ID


def test_record_video_writes_an_mp4_of_the_episode(tmp_path):
    skip_without("video")
    from moviepy.video.io.VideoFileClip import VideoFileClip

    folder = tmp_path / "videos"
    env = gym.wrappers.RecordVideo(gym.make(ENV_ID, render_mode="rgb_array", time_limit=1.0),
                                   video_folder=str(folder), episode_trigger=lambda _: True,
                                   disable_logger=True)
    env.reset(seed=0)
    steps = 0
    while True:
        _, _, terminated, truncated, info = env.step(np.zeros(2))
        steps += 1
        if terminated or truncated:
            break
    env.close()
    assert (steps, info["termination"]) == (20, "time_limit")
    (video,) = folder.glob("*.mp4")
    with VideoFileClip(str(video)) as clip:
        assert clip.fps == env.metadata["render_fps"] == 20
        assert clip.size == [480, 480]
        assert round(clip.duration * clip.fps) == steps + 1  # the reset's frame and each step's
