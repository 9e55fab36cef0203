"""Shared fixtures: one tiny trained 2-D particle run with MBAE, for the tools that read run directories."""
import os
import subprocess
import sys
from pathlib import Path

import pytest

from torchrl_mbae.pipeline.threads import keep_num_threads

REPO = Path(__file__).resolve().parents[1]
# a small, fast 10-D particle run: 3 batches of 500 frames, the first of random actions; the
# pipeline tests change single keys with short_run(...)
SHORT_RUN = {
    "collector.total_frames": 1500,
    "collector.frames_per_batch": 500,
    "collector.num_envs": 10,
    "collector.init_random_frames": 500,
    "replay_buffer.size": 5000,
    "replay_buffer.batch_size": 64,
    "optim.utd_ratio": 0.02,
    "eval.every_frames": 500,
    "eval.episodes": 4,
    "eval.num_envs": 4,
    "checkpoint.every_frames": 500,
    "env.obs_norm_init_steps": 200,
    "progress_bar": "false",
}


@pytest.fixture(autouse=True)
def one_torch_thread():
    """Every test at one torch thread, as the trainer runs, whatever an earlier test's TorchRL shutdown left."""
    with keep_num_threads(1):
        yield


def short_run(changes: dict[str, object] | None = None) -> list[str]:
    """SHORT_RUN's overrides with ``changes`` set in place (Hydra takes one value a key)."""
    return [f"{key}={value}" for key, value in {**SHORT_RUN, **(changes or {})}.items()]


# a 2-D particle run of two 500-frame batches, the first of random actions
TINY_2D = short_run({
    "env.n_dims": 2, "collector.total_frames": 1000, "replay_buffer.size": 2000, "eval.every_frames": 0,
    "eval.episodes": 2, "eval.num_envs": 2, "checkpoint.every_frames": 0,
})


def train_tiny_2d(run_dir: Path, *overrides: str) -> Path:
    result = subprocess.run(
        [sys.executable, str(REPO / "train.py"), *TINY_2D, *overrides, f"hydra.run.dir={run_dir}"],
        cwd=REPO, env={**os.environ, "RL_WARNINGS": "0"}, capture_output=True, text=True, timeout=300,
    )
    assert result.returncode == 0, result.stderr
    return run_dir


@pytest.fixture(scope="session")
def particle2d_mbae_run(tmp_path_factory) -> Path:
    return train_tiny_2d(tmp_path_factory.mktemp("particle2d_mbae"), "mbae=on")
