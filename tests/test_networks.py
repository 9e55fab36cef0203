"""Tests of the actor and value networks' shapes, activations and the policy's mean output."""
from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from torch import nn
from torchrl.data import Bounded
from torchrl.envs.utils import ExplorationType, set_exploration_type

from torchrl_mbae.modules import GaussianHead, make_gaussian_actor, make_value_network

SPEC = Bounded(-1.0, 1.0, shape=(10,))


def linear_widths(module: nn.Module) -> list[tuple[int, int]]:
    return [(layer.in_features, layer.out_features) for layer in module.modules() if isinstance(layer, nn.Linear)]


def activations(module: nn.Module) -> set[type[nn.Module]]:
    return {type(layer) for layer in module.modules() if isinstance(layer, (nn.ReLU, nn.LeakyReLU, nn.Tanh))}


def test_reference_architectures():
    """The reference code's particle networks: 128-64-32 policy, 128-64-32-16 critic, leaky ReLU."""
    actor = make_gaussian_actor(10, SPEC, hidden_sizes=(128, 64, 32), activation=nn.LeakyReLU, mean_output="linear")
    value = make_value_network(10, hidden_sizes=(128, 64, 32, 16), activation=nn.LeakyReLU)
    assert linear_widths(actor) == [(10, 128), (128, 64), (64, 32), (32, 10)]
    assert linear_widths(value) == [(10, 128), (128, 64), (64, 32), (32, 16), (16, 1)]
    assert activations(actor) == {nn.LeakyReLU} and activations(value) == {nn.LeakyReLU}


def far_actor(mean_output: str) -> nn.Module:
    """An actor whose last layer outputs 3 in every dimension, whatever the observation."""
    torch.manual_seed(0)
    actor = make_gaussian_actor(10, SPEC, hidden_sizes=(8,), std=0.1, mean_output=mean_output)
    last = [layer for layer in actor.modules() if isinstance(layer, nn.Linear)][-1]
    with torch.no_grad():
        last.weight.zero_()
        last.bias.fill_(3.0)
    return actor


def test_linear_mean_leaves_the_bounds_but_actions_are_clipped():
    actor = far_actor("linear")
    td = actor(TensorDict(observation=torch.randn(64, 10), batch_size=[64]))
    assert torch.allclose(td["loc"], torch.full((64, 10), 3.0))
    assert td["action"].abs().max() <= 1.0
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        td = actor(td)
    assert torch.equal(td["action"], torch.ones(64, 10))


def test_tanh_mean_stays_inside_the_bounds():
    actor = far_actor("tanh")
    td = actor(TensorDict(observation=torch.randn(4, 10), batch_size=[4]))
    assert torch.allclose(td["loc"], torch.full((4, 10), torch.tanh(torch.tensor(3.0)).item()))


def test_linear_mean_keeps_a_gradient_where_tanh_saturates():
    """Pulling the mean towards an executed action in the bounds: a saturated tanh barely moves."""
    gradients = {}
    for mean_output in ("tanh", "linear"):
        head = GaussianHead(1, low=-torch.ones(1), high=torch.ones(1), mean_output=mean_output)
        x = torch.tensor([[6.0]], requires_grad=True)
        loc, _ = head(x)
        (loc - 0.5).pow(2).sum().backward()
        gradients[mean_output] = x.grad.item()
    assert gradients["linear"] == pytest.approx(2 * (6.0 - 0.5))
    assert 0 < gradients["tanh"] < 1e-3


def test_linear_mean_without_bounds_is_the_output():
    head = GaussianHead(2, mean_output="linear")
    x = torch.tensor([[5.0, -7.0]])
    assert torch.equal(head(x)[0], x)


def test_bad_mean_output_is_rejected():
    with pytest.raises(ValueError) as error:
        GaussianHead(2, mean_output="sigmoid")
    assert str(error.value) == "mean_output='sigmoid': must be one of tanh, linear"
