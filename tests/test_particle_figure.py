"""The Fig. 2 picture of a 2-D particle run: one command, one image, fields that make sense."""
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from torchrl_mbae.experiments.particle_figure import grid_positions, main, plane_fields
from torchrl_mbae.pipeline.load import load_run

REPO = Path(__file__).resolve().parents[1]
TINY_2D = [
    "env.n_dims=2",
    "collector.total_frames=1000",
    "collector.frames_per_batch=500",
    "collector.num_envs=10",
    "collector.init_random_frames=500",
    "replay_buffer.size=2000",
    "replay_buffer.batch_size=64",
    "optim.utd_ratio=0.02",
    "eval.every_frames=0",
    "eval.episodes=2",
    "eval.num_envs=2",
    "checkpoint.every_frames=0",
    "env.obs_norm_init_steps=200",
    "progress_bar=false",
]


@pytest.fixture(scope="module")
def run_2d(tmp_path_factory) -> Path:
    run_dir = tmp_path_factory.mktemp("particle2d")
    result = subprocess.run(
        [sys.executable, str(REPO / "train.py"), *TINY_2D, "mbae=on", f"hydra.run.dir={run_dir}"],
        cwd=REPO, env={**os.environ, "RL_WARNINGS": "0"}, capture_output=True, text=True, timeout=300,
    )
    assert result.returncode == 0, result.stderr
    return run_dir


def test_grid_covers_the_plane_row_by_row():
    grid = grid_positions(2.0, 5)
    assert grid.shape == (25, 2)
    assert torch.equal(grid[:5, 1], torch.full((5,), -2.0)) and torch.equal(grid[:5, 0], torch.linspace(-2, 2, 5))


def test_fields_are_unit_directions_blank_in_obstacles(run_2d):
    torch.manual_seed(0)
    env, agent, _ = load_run(run_2d, num_envs=25)
    for module in agent.modules.values():
        module.eval()
    fields = plane_fields(env, agent, target=torch.tensor([1.0, -2.0]), points=5)
    # a 5-point grid over [-8, 8] lands on the obstacles at (±4, ±4) and (±8, ±8)
    blank = np.isnan(fields["value"])
    assert blank.sum() == 8
    assert np.isnan(fields["policy"][blank]).all()
    for name in ("policy", "mbae"):
        norms = np.linalg.norm(fields[name][~blank], axis=-1)
        np.testing.assert_allclose(norms, 1.0, rtol=1e-5)
    assert (fields["world_model_error"][~blank] >= 0).all()
    assert (np.abs(fields["mbae_cos"][~blank]) <= 1 + 1e-6).all()


def test_one_command_writes_the_image(run_2d, tmp_path):
    out = tmp_path / "img" / "fig2.png"
    summary = main(["--run", str(run_2d), "--out", str(out), "--points", "9"])
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert math.isfinite(summary["mean_world_model_error"]) and summary["mean_world_model_error"] >= 0
    assert -1 <= summary["mean_cos_mbae_to_target"] <= 1


@pytest.mark.slow
def test_a_run_without_mbae_is_refused(tmp_path):
    result = subprocess.run(
        [sys.executable, str(REPO / "train.py"), *TINY_2D, "mbae=off", "collector.total_frames=500",
         f"hydra.run.dir={tmp_path}"],
        cwd=REPO, env={**os.environ, "RL_WARNINGS": "0"}, capture_output=True, text=True, timeout=300,
    )
    assert result.returncode == 0, result.stderr
    with pytest.raises(SystemExit, match="need a 2-D particle run with MBAE on"):
        main(["--run", str(tmp_path), "--out", str(tmp_path / "x.png")])
