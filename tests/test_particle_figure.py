"""The Fig. 2 picture of a 2-D particle run: one command, one image, fields that make sense."""
import math

import numpy as np
import pytest
import torch

from research.particle_figure import grid_positions, main, plane_fields
from torchrl_mbae.pipeline.load import load_run

from conftest import train_tiny_2d

pytestmark = pytest.mark.research

def test_grid_covers_the_plane_row_by_row():
    grid = grid_positions(2.0, 5)
    assert grid.shape == (25, 2)
    assert torch.equal(grid[:5, 1], torch.full((5,), -2.0)) and torch.equal(grid[:5, 0], torch.linspace(-2, 2, 5))


def test_fields_are_unit_directions_blank_in_obstacles(particle2d_mbae_run):
    torch.manual_seed(0)
    env, agent, _ = load_run(particle2d_mbae_run, num_envs=25)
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


def test_one_command_writes_the_image(particle2d_mbae_run, tmp_path):
    out = tmp_path / "img" / "fig2.png"
    summary = main(["--run", str(particle2d_mbae_run), "--out", str(out), "--points", "9"])
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert math.isfinite(summary["mean_world_model_error"]) and summary["mean_world_model_error"] >= 0
    assert -1 <= summary["mean_cos_mbae_to_target"] <= 1


@pytest.mark.slow
def test_a_run_without_mbae_is_refused(tmp_path):
    run_dir = train_tiny_2d(tmp_path / "run", "mbae=off")
    with pytest.raises(SystemExit, match="need a 2-D particle run with MBAE on"):
        main(["--run", str(run_dir), "--out", str(tmp_path / "x.png")])
