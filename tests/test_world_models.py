"""Tests of the world-model modules: DenseNetMLP, the dynamics model, the cGAN pair, the reward model."""
from __future__ import annotations


import pytest
import torch
from tensordict import TensorDict
from torch import nn
from torchrl.envs.utils import ExplorationType, set_exploration_type

from torchrl_mbae.modules import (
    ConditionalGANDiscriminator,
    ConditionalGANGenerator,
    DenseNetMLP,
    DeterministicDynamicsModel,
    RewardModel,
)


def test_densenet_layer_widths_grow_by_concatenation():
    net = DenseNetMLP(7, 2, num_cells=(16, 8, 4))
    assert [layer.in_features for layer in net.hidden_layers] == [7, 7 + 16, 7 + 16 + 8]
    assert [layer.out_features for layer in net.hidden_layers] == [16, 8, 4]
    assert net.output_layer.in_features == 7 + 16 + 8 + 4
    assert net.output_layer.out_features == 2
    assert net(torch.randn(5, 7)).shape == (5, 2)


def test_densenet_each_layer_sees_inputs_and_earlier_outputs():
    torch.manual_seed(0)
    net = DenseNetMLP(3, 1, num_cells=(4, 4), dropout=0.0)
    inputs = torch.randn(6, 3)
    first = torch.relu(net.hidden_layers[0](inputs))
    second = torch.relu(net.hidden_layers[1](torch.cat([inputs, first], -1)))
    expected = net.output_layer(torch.cat([inputs, first, second], -1))
    torch.testing.assert_close(net(inputs), expected)


def test_densenet_concatenates_several_inputs():
    torch.manual_seed(1)
    net = DenseNetMLP(5, 2, num_cells=(8,)).eval()
    a, b = torch.randn(4, 2), torch.randn(4, 3)
    torch.testing.assert_close(net(a, b), net(torch.cat([a, b], -1)))


def test_densenet_dropout_is_active_in_train_mode_only():
    torch.manual_seed(2)
    net = DenseNetMLP(6, 3, num_cells=(32, 32), dropout=0.3)
    inputs = torch.randn(64, 6)
    net.train()
    assert not torch.equal(net(inputs), net(inputs))
    net.eval()
    torch.testing.assert_close(net(inputs), net(inputs), rtol=0, atol=0)


@pytest.mark.parametrize("compiled", [False, True], ids=["eager", "compiled"])
def test_densenet_dropout_reaches_the_input(compiled):
    # With no hidden layer, the only dropout is the one on the input.
    torch.manual_seed(3)
    net = DenseNetMLP(100, 1, num_cells=(), dropout=0.5).train()
    with torch.no_grad():
        net.output_layer.weight.fill_(1.0)
        net.output_layer.bias.zero_()
    # compiled, the mask is drawn with rand_like instead of nn.Dropout: the same dropout
    forward = torch.compile(net, dynamic=False) if compiled else net
    outputs = forward(torch.ones(200, 100))
    # Each kept input counts 1 / (1 - p) = 2, so the sum is an even number near 100.
    assert torch.all(outputs.remainder(2) == 0)
    assert outputs.std() > 0
    assert 85 < outputs.mean() < 115


def test_densenet_activation_is_configurable():
    torch.manual_seed(4)
    net = DenseNetMLP(2, 1, num_cells=(3,), activation_class=nn.Tanh, dropout=0.0)
    inputs = torch.randn(5, 2)
    hidden = torch.tanh(net.hidden_layers[0](inputs))
    torch.testing.assert_close(net(inputs), net.output_layer(torch.cat([inputs, hidden], -1)))


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"dropout": 1.0}, "dropout must be in"),
        ({"num_cells": (8, 0)}, "num_cells must hold positive ints"),
    ],
)
def test_densenet_bad_arguments(kwargs, message):
    with pytest.raises(ValueError, match=message):
        DenseNetMLP(3, 1, **kwargs)
    with pytest.raises(ValueError, match="in_features must be a positive int"):
        DenseNetMLP(0, 1)


class Affine(nn.Module):
    """Returns 2 * (first input) + 1, whatever the other inputs."""

    def forward(self, *inputs):
        return 2 * inputs[0] + 1


def transitions(batch: int = 6) -> TensorDict:
    generator = torch.Generator().manual_seed(5)
    return TensorDict(
        {
            "observation": torch.randn(batch, 4, generator=generator),
            "action": torch.randn(batch, 2, generator=generator),
            ("next", "observation"): torch.randn(batch, 4, generator=generator),
        },
        [batch],
    )


def test_dynamics_model_returns_state_plus_scaled_change():
    model = DeterministicDynamicsModel(Affine(), delta_scale=0.5)
    assert model.in_keys == ["observation", "action"]
    assert model.out_keys == ["predicted_next_observation"]
    data = transitions()
    real_next = data["next", "observation"].clone()
    out = model(data)
    s = data["observation"]
    torch.testing.assert_close(out["predicted_next_observation"], s + 0.5 * (2 * s + 1))
    # The real next observation is not touched.
    torch.testing.assert_close(out["next", "observation"], real_next)


def test_dynamics_model_keys_are_configurable():
    model = DeterministicDynamicsModel(
        Affine(), observation_key="obs", action_key="act", out_key=("model", "next")
    )
    data = TensorDict({"obs": torch.zeros(3, 2), "act": torch.zeros(3, 1)}, [3])
    torch.testing.assert_close(model(data)["model", "next"], torch.ones(3, 2))


class ReturnNoise(nn.Module):
    """Returns the noise it is given, and records the widths of its inputs."""

    widths: tuple[int, ...] = ()

    def forward(self, observation, action, noise):
        self.widths = (observation.shape[-1], action.shape[-1], noise.shape[-1])
        return noise


def test_generator_draws_fresh_standard_normal_noise_per_sample_and_call():
    torch.manual_seed(6)
    network = ReturnNoise()
    generator = ConditionalGANGenerator(network, noise_dim=4)
    data = TensorDict(
        {"observation": torch.full((5000, 4), 3.0), "action": torch.zeros(5000, 2)}, [5000]
    )
    first = generator(data.clone())["predicted_next_observation"] - 3.0
    second = generator(data.clone())["predicted_next_observation"] - 3.0
    assert network.widths == (4, 2, 4)
    assert not torch.equal(first, second)
    assert not torch.equal(first[0], first[1])
    assert first.mean().abs() < 0.03 and (first.std() - 1).abs() < 0.03
    # Noise is drawn under every exploration type: DYNA and the losses need samples.
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        third = generator(data.clone())["predicted_next_observation"] - 3.0
    assert third.std() > 0.9


def test_generator_validates_noise_dim():
    with pytest.raises(ValueError, match="noise_dim must be a positive int, got 0"):
        ConditionalGANGenerator(ReturnNoise(), noise_dim=0)


def test_discriminator_and_reward_model_keys():
    discriminator = ConditionalGANDiscriminator(DenseNetMLP(4 + 2 + 4, 1))
    assert discriminator.in_keys == ["observation", "action", ("next", "observation")]
    assert discriminator.out_keys == ["discriminator_score"]
    reward_model = RewardModel(DenseNetMLP(4 + 2, 1))
    assert reward_model.in_keys == ["observation", "action"]
    assert reward_model.out_keys == ["predicted_reward"]
    data = transitions()
    assert discriminator(data)["discriminator_score"].shape == (6, 1)
    assert reward_model(data)["predicted_reward"].shape == (6, 1)


def test_discriminator_reads_the_next_observation():
    discriminator = ConditionalGANDiscriminator(
        lambda s, a, s_next: s_next.sum(-1, keepdim=True), next_observation_key="candidate"
    )
    data = TensorDict(
        {"observation": torch.zeros(2, 3), "action": torch.zeros(2, 1),
         "candidate": torch.tensor([[1.0, 2.0, 3.0], [0.0, 0.0, -1.0]])},
        [2],
    )
    torch.testing.assert_close(
        discriminator(data)["discriminator_score"], torch.tensor([[6.0], [-1.0]])
    )
