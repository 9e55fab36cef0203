"""Tests of the world-model losses (MSE, cGAN, reward) and of DynaValueLoss, alone and on CACLA's target."""
from __future__ import annotations


import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.objectives import HardUpdate, SoftUpdate

from torchrl_mbae.modules import (
    ConditionalGANDiscriminator,
    ConditionalGANGenerator,
    DenseNetMLP,
    DeterministicDynamicsModel,
    RewardModel,
)
from torchrl_mbae.objectives import (
    CACLALoss,
    ConditionalGANLoss,
    DynaValueLoss,
    RewardModelLoss,
    WorldModelLoss,
)

# DynaValueLoss has target parameters; most tests here attach no updater on purpose.
pytestmark = pytest.mark.filterwarnings("ignore:No target network updater:UserWarning")


class Bias(nn.Module):
    """Returns a learnable constant of the given width, whatever its inputs."""

    def __init__(self, value: torch.Tensor) -> None:
        super().__init__()
        self.bias = nn.Parameter(value.clone())

    def forward(self, first, *others):
        return self.bias.expand(*first.shape[:-1], -1)


class FirstCoordinateOfNext(nn.Module):
    """D(s, a, s') = w * s'[0] + b, with w = 1 and b = 0 initially."""

    def __init__(self) -> None:
        super().__init__()
        self.weight = nn.Parameter(torch.ones(()))
        self.offset = nn.Parameter(torch.zeros(()))

    def forward(self, observation, action, next_observation):
        return self.weight * next_observation[..., :1] + self.offset


def transitions(batch: int = 5, seed: int = 0) -> TensorDict:
    generator = torch.Generator().manual_seed(seed)
    return TensorDict(
        {
            "observation": torch.randn(batch, 3, generator=generator),
            "action": torch.randn(batch, 2, generator=generator),
            ("next", "observation"): torch.randn(batch, 3, generator=generator),
            ("next", "reward"): torch.randn(batch, 1, generator=generator),
        },
        [batch],
    )


def grads(module: nn.Module) -> list[torch.Tensor | None]:
    return [parameter.grad for parameter in module.parameters()]


# World-model MSE ------------------------------------------------------------------


def test_world_model_loss_value_and_gradient():
    bias = torch.tensor([0.5, -1.0, 2.0])
    model = DeterministicDynamicsModel(Bias(bias))
    loss = WorldModelLoss(model)
    data = transitions()
    before = data.clone()
    out = loss(data)
    prediction = data["observation"] + bias
    expected = (prediction - data["next", "observation"]).pow(2).mean()
    torch.testing.assert_close(out["loss_world_model"], expected)
    out["loss_world_model"].backward()
    expected_grad = 2 * (prediction - data["next", "observation"]).mean(0) / 3
    torch.testing.assert_close(model.network.bias.grad, expected_grad)
    # The input is left as it was: no prediction written, real data intact.
    assert set(data.keys(True, True)) == set(before.keys(True, True))
    assert (data == before).all()


def test_world_model_loss_reductions_and_set_keys():
    model = DeterministicDynamicsModel(Bias(torch.zeros(3)))
    data = transitions()
    per_sample = (data["observation"] - data["next", "observation"]).pow(2).mean(-1)
    none = WorldModelLoss(model, reduction="none")(data)["loss_world_model"]
    torch.testing.assert_close(none, per_sample)
    total = WorldModelLoss(model, reduction="sum")(data)["loss_world_model"]
    torch.testing.assert_close(total, per_sample.sum())

    loss = WorldModelLoss(model)
    loss.set_keys(observation="target")
    assert ("next", "target") in loss.in_keys and ("next", "observation") not in loss.in_keys
    data["next", "target"] = data["observation"] + 1.0
    torch.testing.assert_close(loss(data)["loss_world_model"], torch.tensor(1.0))
    with pytest.raises(ValueError, match="not an accepted tensordict key"):
        loss.set_keys(reward="r")
    with pytest.raises(ValueError, match="reduction must be one of"):
        WorldModelLoss(model, reduction="max")


def test_world_model_loss_trains_the_shared_module():
    torch.manual_seed(1)
    model = DeterministicDynamicsModel(DenseNetMLP(5, 3, num_cells=(), dropout=0.0))
    loss = WorldModelLoss(model)
    optimizer = torch.optim.Adam(model.parameters(), lr=0.05)
    data = transitions(64)
    data["next", "observation"] = data["observation"] + 0.3 * data["action"].sum(-1, keepdim=True)
    first = loss(data)["loss_world_model"].item()
    for _ in range(100):
        optimizer.zero_grad()
        loss(data)["loss_world_model"].backward()
        optimizer.step()
    assert loss(data)["loss_world_model"].item() < 0.05 * first
    # The module itself (as MBAE holds it) now predicts well too.
    prediction = model(data.clone())["predicted_next_observation"]
    assert (prediction - data["next", "observation"]).pow(2).mean() < 0.05 * first


# Reward model ---------------------------------------------------------------------


def test_reward_model_loss_value_gradient_and_shape_check():
    reward_model = RewardModel(Bias(torch.tensor([0.25])))
    loss = RewardModelLoss(reward_model)
    data = transitions()
    out = loss(data)
    expected = (0.25 - data["next", "reward"]).pow(2).mean()
    torch.testing.assert_close(out["loss_reward_model"], expected)
    out["loss_reward_model"].backward()
    torch.testing.assert_close(
        reward_model.module.bias.grad, 2 * (0.25 - data["next", "reward"]).mean(0)
    )
    assert "predicted_reward" not in data.keys()

    loss.set_keys(reward="my_reward")
    assert ("next", "my_reward") in loss.in_keys
    data["next", "my_reward"] = torch.full((5,), 0.25)  # [B], not [B, 1]
    with pytest.raises(ValueError, match=r"shape \(5, 1\) but its target has shape \(5,\)"):
        loss(data)


# cGAN -----------------------------------------------------------------------------


def make_gan(**kwargs):
    generator = ConditionalGANGenerator(Bias(torch.tensor([0.5, 0.0, -1.0])), noise_dim=2)
    discriminator = ConditionalGANDiscriminator(FirstCoordinateOfNext())
    return generator, discriminator, ConditionalGANLoss(generator, discriminator, **kwargs)


def test_cgan_loss_values_match_the_formulas():
    generator, discriminator, loss = make_gan(mse_coeff=2.0, adversarial_coeff=0.5)
    data = transitions()
    out = loss(data)
    fake = data["observation"] + torch.tensor([0.5, 0.0, -1.0])
    real = data["next", "observation"]
    real_score, fake_score = real[:, :1], fake[:, :1]
    mse = (fake - real).pow(2).mean()
    adversarial = (fake_score - 1).pow(2).mean()
    torch.testing.assert_close(out["loss_generator"], 2.0 * mse + 0.5 * adversarial)
    torch.testing.assert_close(
        out["loss_discriminator"],
        0.5 * ((real_score - 1).pow(2).mean() + fake_score.pow(2).mean()),
    )
    torch.testing.assert_close(out["generator_mse"], mse)
    torch.testing.assert_close(out["discriminator_real_score"], real_score.mean())
    torch.testing.assert_close(out["discriminator_fake_score"], fake_score.mean())
    for key in ("generator_mse", "discriminator_real_score", "discriminator_fake_score"):
        assert not out[key].requires_grad


def test_cgan_real_target_is_one_and_fake_target_is_zero():
    generator, discriminator, loss = make_gan()
    data = transitions()
    # A perfect discriminator: 1 on every real s', 0 on every generated one.
    data["next", "observation"][:, 0] = 1.0
    data["observation"][:, 0] = -0.5  # fake s'[0] = -0.5 + 0.5 = 0
    out = loss(data)
    torch.testing.assert_close(out["loss_discriminator"], torch.tensor(0.0))
    # ...and the adversarial term is then at its worst for the generator: (0 - 1)^2.
    mse = out["generator_mse"]
    torch.testing.assert_close(out["loss_generator"], mse + 0.1 * 1.0)


def test_cgan_gradients_are_separated():
    generator, discriminator, loss = make_gan()
    data = transitions()
    loss(data)["loss_generator"].backward()
    assert all(g is not None and g.abs().sum() > 0 for g in grads(generator))
    assert all(g is None for g in grads(discriminator))

    generator.zero_grad(set_to_none=True)
    loss(data)["loss_discriminator"].backward()
    assert all(g is not None and g.abs().sum() > 0 for g in grads(discriminator))
    assert all(g is None for g in grads(generator))


def test_cgan_adversarial_term_alone_moves_the_generator_towards_real_scores():
    generator, discriminator, loss = make_gan(mse_coeff=0.0, adversarial_coeff=1.0)
    data = transitions()
    data["observation"][:, 0] = -0.5  # fake score 0 everywhere; real target 1
    loss(data)["loss_generator"].backward()
    # d/db0 of mean((s0 + b0 - 1)^2) = 2 * (0 - 1) < 0: gradient descent raises the score.
    torch.testing.assert_close(generator.network.bias.grad, torch.tensor([-2.0, 0.0, 0.0]))


def test_cgan_set_keys_and_missing_discriminator_key():
    generator = ConditionalGANGenerator(Bias(torch.zeros(3)), noise_dim=2)
    discriminator = ConditionalGANDiscriminator(
        FirstCoordinateOfNext(), next_observation_key=("next", "real_next")
    )
    loss = ConditionalGANLoss(generator, discriminator)
    data = transitions()
    with pytest.raises(KeyError, match=r"does not include the next-observation key \('next', 'observation'\)"):
        loss(data)
    loss.set_keys(observation="real_next")
    assert ("next", "real_next") in loss.in_keys
    data["next", "real_next"] = data["observation"].clone()
    out = loss(data)
    torch.testing.assert_close(out["generator_mse"], torch.tensor(0.0))


# DYNA -----------------------------------------------------------------------------


class LinearValue(nn.Module):
    def __init__(self) -> None:
        super().__init__()
        self.weight = nn.Parameter(torch.tensor([1.0, -2.0, 0.5]))

    def forward(self, observation):
        return (observation * self.weight).sum(-1, keepdim=True)


class ShiftWorld(nn.Module):
    """s' = s + shift (a parameter), padded action ignored."""

    def __init__(self) -> None:
        super().__init__()
        self.shift = nn.Parameter(torch.tensor([1.0, 1.0, 1.0]))

    def forward(self, observation, action):
        return observation + self.shift


def make_dyna():
    value = TensorDictModule(LinearValue(), in_keys=["observation"], out_keys=["state_value"])
    world = TensorDictModule(ShiftWorld(), in_keys=["observation", "action"], out_keys=["sample"])
    return value, world, DynaValueLoss(value, world)


def test_dyna_loss_value_and_only_value_gets_gradient():
    value, world, loss = make_dyna()
    data = transitions()
    out = loss(data)
    weight = value.module.weight.detach()
    target = (data["next", "observation"] * weight).sum(-1)
    prediction = ((data["observation"] + 1.0) * weight).sum(-1)
    torch.testing.assert_close(out["loss_dyna"], (target - prediction).pow(2).mean())
    out["loss_dyna"].backward()
    assert value.module.weight.grad is not None
    # Only the prediction side: d/dw mean((t - w.x)^2) = -2 mean((t - w.x) x).
    x = data["observation"] + 1.0
    torch.testing.assert_close(
        value.module.weight.grad, (-2 * (target - prediction).unsqueeze(-1) * x).mean(0)
    )
    assert world.module.shift.grad is None
    assert all(not p.requires_grad for p in loss.target_value_network_params.values(True, True))
    # The world model is not among the loss's parameters.
    assert {id(p) for p in loss.parameters()} == {id(value.module.weight)}
    assert "sample" not in data.keys()


def test_dyna_target_lags_and_updaters_sync_it():
    value, world, loss = make_dyna()
    data = transitions()
    with torch.no_grad():
        value.module.weight.add_(1.0)
    weight_now = value.module.weight.detach().clone()
    old_weight = weight_now - 1.0
    target = (data["next", "observation"] * old_weight).sum(-1)
    prediction = ((data["observation"] + 1.0) * weight_now).sum(-1)
    torch.testing.assert_close(loss(data)["loss_dyna"], (target - prediction).pow(2).mean())

    HardUpdate(loss, value_network_update_interval=1).step()
    torch.testing.assert_close(
        loss.target_value_network_params["module", "weight"], weight_now
    )
    soft_update = SoftUpdate(loss, eps=0.75)
    with torch.no_grad():
        value.module.weight.add_(1.0)
    soft_update.step()
    torch.testing.assert_close(
        loss.target_value_network_params["module", "weight"], weight_now + 0.25
    )


def test_dyna_set_keys():
    value, world, loss = make_dyna()
    loss.set_keys(observation="s_next", terminated="end")
    assert loss.in_keys == ["observation", "action", ("next", "s_next"), ("next", "end")]
    data = transitions()
    data["next", "s_next"] = data["observation"] + 1.0  # exactly what the world model predicts
    torch.testing.assert_close(loss(data)["loss_dyna"], torch.tensor(0.0))
    data["next", "s_next"] = data["next", "observation"]
    data["next", "end"] = torch.ones(data.shape[0], 1, dtype=torch.bool)
    assert loss(data)["loss_dyna"].item() == 0.0


def test_dyna_uses_fresh_generator_samples():
    torch.manual_seed(2)
    value = TensorDictModule(LinearValue(), in_keys=["observation"], out_keys=["state_value"])
    generator = ConditionalGANGenerator(
        lambda s, a, noise: torch.cat([noise, torch.zeros_like(s[..., 1:])], -1), noise_dim=1
    )
    loss = DynaValueLoss(value, generator)
    data = transitions()
    data["next", "observation"] = data["observation"].clone()
    first, second = loss(data)["loss_dyna"], loss(data)["loss_dyna"]
    assert first > 0 and first != second


def test_dyna_leaves_out_terminal_transitions():
    value, world, loss = make_dyna()
    data = transitions()
    terminated = torch.zeros(data.shape[0], 1, dtype=torch.bool)
    terminated[: data.shape[0] // 2] = True
    data["next", "terminated"] = terminated
    weight = value.module.weight.detach()
    keep = ~terminated.squeeze(-1)
    target = (data["next", "observation"][keep] * weight).sum(-1)
    prediction = ((data["observation"][keep] + 1.0) * weight).sum(-1)
    torch.testing.assert_close(loss(data)["loss_dyna"], (target - prediction).pow(2).mean())
    data["next", "terminated"] = torch.ones_like(terminated)
    assert loss(data)["loss_dyna"].item() == 0.0


def make_cacla_and_dyna():
    """A CACLA critic and a DYNA loss on the same value network, sharing its one target."""
    value = TensorDictModule(LinearValue(), in_keys=["observation"], out_keys=["state_value"])
    actor = TensorDictModule(nn.Linear(3, 2), in_keys=["observation"], out_keys=["loc"])
    world = TensorDictModule(ShiftWorld(), in_keys=["observation", "action"], out_keys=["sample"])
    cacla = CACLALoss(actor, value)
    updater = HardUpdate(cacla, value_network_update_interval=2)
    dyna = DynaValueLoss(value, world, target_value_network_params=cacla.target_value_network_params)
    return value, cacla, updater, dyna


def test_dyna_with_the_critics_target_follows_cacla_updates():
    value, cacla, updater, dyna = make_cacla_and_dyna()
    assert dyna.target_value_network_params is cacla.target_value_network_params
    data = transitions()
    with torch.no_grad():
        value.module.weight.add_(1.0)
    weight_now = value.module.weight.detach().clone()

    def expected(target_weight):
        target = (data["next", "observation"] * target_weight).sum(-1)
        prediction = ((data["observation"] + 1.0) * weight_now).sum(-1)
        return (target - prediction).pow(2).mean()

    torch.testing.assert_close(dyna(data)["loss_dyna"], expected(weight_now - 1.0))
    updater.step()  # CACLA's schedule: every 2nd step
    torch.testing.assert_close(dyna(data)["loss_dyna"], expected(weight_now - 1.0))
    updater.step()
    torch.testing.assert_close(dyna(data)["loss_dyna"], expected(weight_now))


def test_dyna_with_the_critics_target_has_no_target_of_its_own():
    value, cacla, updater, dyna = make_cacla_and_dyna()
    assert not any("target" in name for name in dyna.state_dict())
    with pytest.raises(RuntimeError, match="Did not find any target parameters"):
        SoftUpdate(dyna, eps=0.9)


def test_dyna_optimiser_state_is_its_own_and_trains_the_critic():
    value, cacla, updater, dyna = make_cacla_and_dyna()
    dyna_optimizer = torch.optim.Adam(dyna.value_network_params.values(True, True), lr=0.1)
    cacla_optimizer = torch.optim.Adam(cacla.value_network_params.values(True, True), lr=0.1)
    before = value.module.weight.detach().clone()
    dyna(transitions())["loss_dyna"].backward()
    dyna_optimizer.step()
    # the same tensor as the critic's: CACLA sees the DYNA step, its own Adam has no state yet
    assert not torch.equal(value.module.weight.detach(), before)
    assert cacla.value_network_params["module", "weight"] is value.module.weight
    assert len(dyna_optimizer.state) == 1 and len(cacla_optimizer.state) == 0


def test_reduction_none_gives_one_value_per_sample_for_every_loss():
    data = transitions()
    reward = RewardModelLoss(RewardModel(Bias(torch.tensor([0.25]))), reduction="none")
    torch.testing.assert_close(
        reward(data)["loss_reward_model"], (0.25 - data["next", "reward"]).pow(2).squeeze(-1)
    )
    *_, gan = make_gan(reduction="none")
    out = gan(data)
    mean = make_gan()[-1](data)
    for key in ("loss_generator", "loss_discriminator"):
        assert out[key].shape == (5,)
        torch.testing.assert_close(out[key].mean(), mean[key])
    assert out["generator_mse"].shape == ()
    # DYNA drops the terminal rows, so that the mean of the rest is the "mean" reduction
    value = TensorDictModule(LinearValue(), in_keys=["observation"], out_keys=["state_value"])
    world = TensorDictModule(ShiftWorld(), in_keys=["observation", "action"], out_keys=["sample"])
    data["next", "terminated"] = torch.tensor([[True], [False], [False], [True], [False]])
    rows = DynaValueLoss(value, world, reduction="none")(data)["loss_dyna"]
    assert rows.shape == (3,)
    torch.testing.assert_close(rows.mean(), DynaValueLoss(value, world)(data)["loss_dyna"])


def test_every_model_loss_takes_keyword_tensors():
    data = transitions()
    model_inputs = {"observation": data["observation"], "action": data["action"]}
    next_observation = data["next", "observation"]
    world_model = WorldModelLoss(DeterministicDynamicsModel(Bias(torch.zeros(3))))
    torch.testing.assert_close(
        world_model(**model_inputs, next_observation=next_observation),
        world_model(data)["loss_world_model"],
    )
    reward = RewardModelLoss(RewardModel(Bias(torch.tensor([0.25]))))
    torch.testing.assert_close(
        reward(**model_inputs, next_reward=data["next", "reward"]), reward(data)["loss_reward_model"]
    )
    value, world, dyna = make_dyna()
    torch.testing.assert_close(
        dyna(**model_inputs, next_observation=next_observation), dyna(data)["loss_dyna"]
    )
    *_, gan = make_gan(mse_coeff=1.0, adversarial_coeff=0.0)
    gan.select_out_keys("generator_mse", "discriminator_real_score")
    mse, real_score = gan(**model_inputs, next_observation=next_observation)
    expected = gan(data)
    assert sorted(expected.keys()) == ["discriminator_real_score", "generator_mse"]
    torch.testing.assert_close(mse, expected["generator_mse"])
    torch.testing.assert_close(real_score, expected["discriminator_real_score"])


def test_dyna_rejects_target_parameters_of_another_network():
    value, cacla, updater, dyna = make_cacla_and_dyna()
    world = TensorDictModule(ShiftWorld(), in_keys=["observation", "action"], out_keys=["sample"])
    with pytest.raises(ValueError, match=r"must hold the value network's parameters: .*'shift'"):
        DynaValueLoss(value, world, target_value_network_params=TensorDict.from_module(world))
