"""Videos of a trained policy: python -m torchrl_mbae.record."""
import subprocess
import sys

import cv2
import pytest
import torch

from torchrl_mbae.pipeline.config import compose_config
from torchrl_mbae.pipeline.trainer import Trainer
from torchrl_mbae.pipeline.video_logger import MP4Logger
from torchrl_mbae.record import main, record_episodes

TINY = ["collector.num_envs=2", "collector.total_frames=128", "collector.frames_per_batch=64",
        "collector.init_random_frames=64", "env.obs_norm_init_steps=64", "env.max_episode_steps=12",
        "eval.episodes=1", "progress_bar=false"]


def _frames(path):
    capture = cv2.VideoCapture(str(path))
    frames = []
    while True:
        ok, frame = capture.read()
        if not ok:
            return frames
        frames.append(frame)


@pytest.fixture(scope="module")
def membrane_run(tmp_path_factory):
    run = tmp_path_factory.mktemp("membrane")
    Trainer(compose_config(["env=membrane_target", *TINY]), run).train()
    return run


def test_a_state_drawn_video_holds_one_frame_per_step_of_the_episode(membrane_run, tmp_path):
    [episode] = record_episodes(membrane_run, out_dir=tmp_path)
    frames = _frames(episode["file"])
    # the reset's picture and one per step
    assert episode["length"] == 12 and len(frames) == 13
    # the env's picture size: 480 wide, 600 high
    assert frames[0].shape == (600, 480, 3)
    # the pictures change as the ball and the pins move
    assert (frames[0].astype(int) - frames[-1].astype(int)).any()


def test_a_particle_run_has_no_pictures_and_says_so_in_one_line(tmp_path):
    Trainer(compose_config(["preset=none", *TINY, "env.n_dims=2"]), tmp_path).train()
    with pytest.raises(SystemExit, match=r"^record: env 'particle' \(env.backend=particle\) has no pictures"):
        main([str(tmp_path)])


def test_bad_options_are_refused(membrane_run):
    with pytest.raises(ValueError, match="--episodes 0: must be a positive integer"):
        record_episodes(membrane_run, episodes=0)
    with pytest.raises(ValueError, match="--render pixels: must be one of auto, state_drawn, rgb_array"):
        record_episodes(membrane_run, render="pixels")


def test_the_mp4_logger_refuses_what_is_not_a_video_and_writes_only_videos(tmp_path):
    logger = MP4Logger(tmp_path)
    with pytest.raises(ValueError, match=r"video of shape \(5, 32, 48\)"):
        logger.log_video("bad", torch.zeros(5, 32, 48, dtype=torch.uint8))
    with pytest.raises(TypeError, match="writes videos only"):
        logger.log_scalar("eval/reward", 1.0)
    logger.log_video("grey", torch.full((4, 1, 16, 24), 128, dtype=torch.uint8))
    frames = _frames(tmp_path / "grey.mp4")
    assert len(frames) == 4 and frames[0].shape == (16, 24, 3) and abs(frames[0].mean() - 128) < 8  # MP4 is lossy


def _egl_renders() -> bool:
    probe = ("import os; os.environ['MUJOCO_GL'] = 'egl'; import mujoco; "
             "m = mujoco.MjModel.from_xml_string('<mujoco><worldbody><geom size=\"1\"/></worldbody></mujoco>'); "
             "mujoco.Renderer(m, 8, 8).render()")
    return subprocess.run([sys.executable, "-c", probe], capture_output=True, timeout=60).returncode == 0


def test_mujoco_s_offscreen_renderer_records_where_opengl_exists(membrane_run, tmp_path):
    if not _egl_renders():
        pytest.skip("no OpenGL (EGL) backend for MuJoCo's offscreen renderer here")
    # a subprocess: MuJoCo reads MUJOCO_GL at its first import
    result = subprocess.run(
        [sys.executable, "-m", "torchrl_mbae.record", str(membrane_run), "--render", "rgb_array", "--out", str(tmp_path)],
        capture_output=True, text=True, timeout=300,
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith(f"{tmp_path / 'episode_0.mp4'}: return ")
    frames = _frames(tmp_path / "episode_0.mp4")
    assert len(frames) == 13 and frames[0].std() > 0
