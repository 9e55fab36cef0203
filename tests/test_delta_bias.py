"""The δ-bias measurement: discounted returns, the filter statistics, and a run end to end."""
import pytest
import torch

from research.delta_bias import discounted_return, filter_statistics, main

pytestmark = pytest.mark.research


def test_discounted_return_stops_at_the_first_termination():
    rewards = torch.tensor([[-1.0, -1.0, 2.0, -5.0], [-1.0, -1.0, -1.0, -1.0]])
    terminated = torch.tensor([[False, False, True, False], [False, False, False, False]])
    expected = torch.tensor([-1 - 0.8 + 2 * 0.64, -1 - 0.8 - 0.64 - 0.512])
    torch.testing.assert_close(discounted_return(rewards, terminated, 0.8), expected)


def test_filter_statistics_of_a_critic_that_accepts_everything():
    advantage = torch.tensor([1.0, -1.0, -2.0, 0.0])
    stats = filter_statistics(torch.ones(4), advantage)
    assert stats["delta_positive"] == 1.0 and stats["advantage_positive"] == 0.25
    assert stats["unjustified"] == 0.75
    assert stats["mean_advantage_accepted"] == pytest.approx(-0.5)
    assert stats["corr"] == 0.0  # a constant δ carries no information


def test_filter_statistics_of_an_exact_critic():
    advantage = torch.tensor([0.5, -1.0, 2.0, -0.1])
    stats = filter_statistics(advantage.clone(), advantage)
    assert stats["unjustified"] == 0.0 and stats["corr"] == pytest.approx(1.0)
    assert stats["delta_positive"] == stats["advantage_positive"] == 0.5


def test_a_run_end_to_end(particle2d_mbae_run, tmp_path):
    out = tmp_path / "bias.json"
    (result,) = main([str(particle2d_mbae_run), "--states", "64", "--horizon", "20", "--out", str(out)])
    assert out.is_file()
    # the greedy action is the reference the advantage is measured against
    assert result["greedy"]["advantage_positive"] == 0.0
    assert result["greedy"]["unjustified"] == (1.0 if result["greedy"]["delta_positive"] > 0 else 0.0)
    for name in ("gaussian", "mbae"):
        assert 0.0 <= result[name]["delta_positive"] <= 1.0 and result[name]["rows"] == 64
