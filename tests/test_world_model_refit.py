"""Refitting a run's world model on its replay, with and without the refused moves."""
import json

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule

from research.particle_diagnostics import diagnose, jacobian_cosine, refused_moves
from research.world_model_refit import (
    WORLD_MODEL_MEASURES,
    main,
    refit_world_model,
    refused_share_by_action,
    replay_rows,
)
from torchrl_mbae.pipeline.config import compose_config

from conftest import train_tiny_2d

pytestmark = pytest.mark.research


def test_refused_share_by_action_bins_the_rows_by_their_mean_abs_action():
    observation = torch.zeros(4, 2)
    rows = TensorDict({
        "observation": observation,
        "action": torch.tensor([[0.1, -0.1], [0.1, 0.1], [0.9, -0.9], [1.0, 1.0]]),
        # the second and the last moves are refused
        ("next", "observation"): observation + torch.tensor([[1.0], [0.0], [1.0], [0.0]]),
    }, batch_size=[4])
    shares = refused_share_by_action(rows)
    # the bins [0.25, 0.5) and [0.5, 0.75) are empty and left out; |a| = 1 falls in the last bin
    assert shares == [
        {"mean_abs_action": [0.0, 0.25], "rows": 2, "refused": 0.5},
        {"mean_abs_action": [0.75, 1.0], "rows": 2, "refused": 0.5},
    ]


def _linear_world(action: torch.Tensor, *, refuse_above: float | None) -> TensorDict:
    """Rows of ``s' = s - a``, but ``s' = s`` where the action's largest coordinate exceeds ``refuse_above``."""
    observation = torch.randn(action.shape[0], 2)
    step = -action
    if refuse_above is not None:
        step = torch.where(action.abs().amax(-1, keepdim=True) > refuse_above, torch.zeros_like(step), step)
    return TensorDict({"observation": observation, "action": action,
                       ("next", "observation"): observation + step}, batch_size=action.shape[:1])


def _jacobian_cosine_with_minus_identity(world_model, action: torch.Tensor) -> float:
    """The cosine between ``world_model``'s ``∂f/∂a`` and that of ``s' = s - a``, at random states."""
    linear_world = TensorDictModule(lambda s, a: s - a, in_keys=["observation", "action"],
                                    out_keys=["next_observation"])
    return jacobian_cosine(world_model, linear_world, torch.randn(action.shape[0], 2), action)


def test_a_model_fitted_to_refused_large_moves_loses_its_slope_there():
    # the mechanism the refit measures, in miniature: the same data, with and without the large moves refused
    cfg = compose_config(["world_model.type=mse", "world_model.hidden=[32,32]", "replay_buffer.batch_size=256",
                          "world_model.lr=3e-3", "world_model.dropout=0"])
    torch.manual_seed(0)
    action = torch.rand(4096, 2) * 2 - 1
    large = torch.tensor([[0.9, -0.9], [-0.95, 0.9], [0.9, 0.92], [-0.9, -0.9]]).repeat(16, 1)
    fits = {refuse: refit_world_model(cfg, _linear_world(action, refuse_above=refuse), updates=300, seed=0)
            for refuse in (None, 0.6)}
    torch.manual_seed(1)
    assert _jacobian_cosine_with_minus_identity(fits[None], large) > 0.9
    # where every move was refused, the data's slope is zero: the model's Jacobian there is small and
    # off the accepted moves' direction
    assert _jacobian_cosine_with_minus_identity(fits[0.6], large) < 0.5
    # near the zero action both agree with the accepted moves
    small = 0.1 * large
    assert _jacobian_cosine_with_minus_identity(fits[0.6], small) > 0.9


def test_refit_world_model_rejects_no_updates():
    cfg = compose_config(["world_model.type=mse"])
    with pytest.raises(ValueError, match="updates=0: must be a positive integer"):
        refit_world_model(cfg, _linear_world(torch.zeros(4, 2), refuse_above=None), updates=0, seed=0)


def test_refit_of_a_run_reports_its_own_model_and_each_subset(particle2d_mbae_run, tmp_path):
    rows = replay_rows(particle2d_mbae_run)
    assert rows.numel() == 1000  # the tiny run's frames, all kept
    out = tmp_path / "refit.json"
    result = main([str(particle2d_mbae_run), "--updates", "3", "--seeds", "0", "1", "--episodes", "4",
                   "--eval-seed", "3", "--out", str(out)])
    assert json.loads(out.read_text()) == result
    accepted = int((~refused_moves(rows)).sum())
    assert 0 < accepted <= 1000 and result["replay_refused"] == pytest.approx(1 - accepted / 1000)
    assert sum(share["rows"] for share in result["replay_refused_by_action"]) == 1000
    # the run's own model's measures are diagnose's own
    own = diagnose(particle2d_mbae_run, episodes=4, seed=3)
    assert result["run_model"] == {key: own[key] for key in WORLD_MODEL_MEASURES if key in own}
    assert [fit["rows"] for fit in result["refit"]["all"]] == [1000, 1000]
    assert [fit["rows"] for fit in result["refit"]["accepted"]] == [accepted, accepted]
    for fits in result["refit"].values():
        for fit in fits:
            for key in ("cos_mbae_delta", "cos_world_model_jacobian", "cos_world_model_jacobian_at_zero"):
                assert -1 - 1e-6 <= fit[key] <= 1 + 1e-6, key
    # two seeds, two different models
    assert result["refit"]["all"][0]["cos_world_model_jacobian"] != result["refit"]["all"][1]["cos_world_model_jacobian"]


def test_refit_rejects_a_run_without_mbae(tmp_path):
    run = train_tiny_2d(tmp_path / "plain", "mbae=off")
    with pytest.raises(ValueError, match="mbae.enabled is false; refit needs a run with a world model"):
        main([str(run), "--updates", "1", "--out", str(tmp_path / "refit.json")])
    with pytest.raises(ValueError, match="a world_model was given, but the run has no MBAE"):
        diagnose(run, episodes=2, seed=0, world_model=torch.nn.Identity())
    assert not (tmp_path / "refit.json").exists()
