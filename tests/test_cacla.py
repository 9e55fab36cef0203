"""CACLALoss semantics: the δ>0 mask, the weightings, termination, the target network, set_keys,
the TorchRL-level API (dispatch, out_keys, reductions, priorities) and the reference options
(normalize_advantage, exploratory_only) with the per-group δ diagnostics."""
import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.objectives import HardUpdate

from torchrl_mbae.objectives.cacla import CACLALoss

OBS, ACT, GAMMA = 3, 2, 0.9


def constant_value(value: float, key: str = "state_value", in_key: str = "observation") -> TensorDictModule:
    """A value network that outputs ``value`` everywhere (zero weights, bias ``value``)."""
    linear = nn.Linear(OBS, 1)
    nn.init.zeros_(linear.weight)
    nn.init.constant_(linear.bias, value)
    return TensorDictModule(linear, in_keys=[in_key], out_keys=[key])


def linear_actor(loc_key: str = "loc") -> TensorDictModule:
    torch.manual_seed(0)
    return TensorDictModule(nn.Linear(OBS, ACT), in_keys=["observation"], out_keys=[loc_key])


def batch(rewards, *, terminated=None, action_key: str = "action", seed: int = 0) -> TensorDict:
    generator = torch.Generator().manual_seed(seed)
    rewards = torch.as_tensor(rewards, dtype=torch.float32).reshape(-1, 1)
    n = rewards.shape[0]
    terminated = torch.zeros(n, 1, dtype=torch.bool) if terminated is None else torch.as_tensor(terminated).reshape(-1, 1)
    return TensorDict(
        {
            "observation": torch.randn(n, OBS, generator=generator),
            action_key: torch.rand(n, ACT, generator=generator) * 2 - 1,
            ("next", "observation"): torch.randn(n, OBS, generator=generator),
            ("next", "reward"): rewards,
            ("next", "done"): terminated.clone(),
            ("next", "terminated"): terminated,
        },
        batch_size=[n],
    )


def make_loss(value: float = 0.0, **kwargs) -> CACLALoss:
    loss = CACLALoss(linear_actor(), constant_value(value), **kwargs)
    loss.make_value_estimator(gamma=GAMMA)
    return loss


def per_sample_squared_error(loss: CACLALoss, data: TensorDict) -> torch.Tensor:
    with torch.no_grad(), loss.actor_network_params.to_module(loss.actor_network):
        loc = loss.actor_network(data.select("observation"))["loc"]
    return (loc - data["action"]).pow(2).mean(-1)


def actor_grads(loss: CACLALoss, output) -> list[torch.Tensor | None]:
    params = [p for p in loss.actor_network_params.values(True, True) if p.requires_grad]
    return torch.autograd.grad(output, params, allow_unused=True, retain_graph=True)


def test_no_positive_td_error_gives_exactly_zero_actor_loss_and_gradient():
    loss = make_loss(0.0)
    out = loss(batch([-1.0, -0.5, 0.0, -3.0]))
    assert out["loss_actor"].item() == 0.0
    assert out["positive_td_fraction"].item() == 0.0
    for grad in actor_grads(loss, out["loss_actor"]):
        assert grad is None or torch.count_nonzero(grad) == 0


@pytest.mark.parametrize("weighting", ["none", "td", "var"])
def test_actor_loss_value_under_each_weighting(weighting):
    loss = make_loss(0.0, weighting=weighting, var_beta=0.01)
    rewards = torch.tensor([2.0, -1.0, 0.5, 0.0, 3.0, -0.2])
    data = batch(rewards)
    out = loss(data)
    # V = 0 everywhere, so δ = r
    delta = rewards
    positive = delta > 0
    error = per_sample_squared_error(loss, data)
    if weighting == "none":
        weight = positive.float()
    elif weighting == "td":
        weight = delta * positive
    else:
        keep = 0.99 ** len(rewards)
        var = keep * 1.0 + (1 - keep) * delta.pow(2).mean()
        weight = torch.ceil(delta / var.sqrt()) * positive
        assert out["td_error_var"].item() == pytest.approx(var.item(), rel=1e-5)
    expected = (error * weight).sum() / positive.sum()
    assert out["loss_actor"].item() == pytest.approx(expected.item(), rel=1e-5)
    assert out["positive_td_fraction"].item() == pytest.approx(3 / 6)
    assert out["td_error_mean"].item() == pytest.approx(delta.mean().item(), rel=1e-5)


def test_var_weighting_counts_updates_by_td_error_size():
    loss = make_loss(0.0, weighting="var", var_beta=0.5)
    loss.eval()  # the running variance stays at its initial 1
    data = batch([0.5, 2.5, -1.0])
    out = loss(data)
    error = per_sample_squared_error(loss, data)
    expected = (1 * error[0] + 3 * error[1]) / 2
    assert out["loss_actor"].item() == pytest.approx(expected.item(), rel=1e-5)
    assert loss.td_error_var.item() == 1.0


def test_actor_moves_toward_actions_with_positive_td_error():
    loss = make_loss(0.0)
    data = batch([1.0, 1.0, 1.0, 1.0])
    before = per_sample_squared_error(loss, data).mean()
    optimizer = torch.optim.SGD(loss.parameters(), lr=0.1)
    for _ in range(20):
        optimizer.zero_grad()
        loss(data)["loss_actor"].backward()
        optimizer.step()
    assert per_sample_squared_error(loss, data).mean() < before


def test_termination_masks_the_bootstrap():
    loss = make_loss(5.0)
    rewards = [1.0, 1.0]
    out = loss(batch(rewards, terminated=[True, False]))
    # terminated: δ = 1 - 5; not terminated: δ = 1 + 0.9 * 5 - 5
    expected = ((1 - 5) + (1 + GAMMA * 5 - 5)) / 2
    assert out["td_error_mean"].item() == pytest.approx(expected, rel=1e-5)
    assert out["value_target_mean"].item() == pytest.approx((1 + 1 + GAMMA * 5) / 2, rel=1e-5)


def test_bootstrap_uses_the_target_network_until_it_is_updated():
    loss = make_loss(0.0)
    updater = HardUpdate(loss, value_network_update_interval=1)
    with torch.no_grad():
        loss.value_network_params["module", "bias"].fill_(3.0)
    data = batch([1.0])
    # online V(s) = 3, target V(s') still 0
    assert loss(data)["td_error_mean"].item() == pytest.approx(1.0 - 3.0)
    updater.step()
    assert loss(data)["td_error_mean"].item() == pytest.approx(1.0 + GAMMA * 3.0 - 3.0, rel=1e-5)


def test_without_delay_the_online_network_bootstraps():
    loss = make_loss(0.0, delay_value=False)
    with torch.no_grad():
        loss.value_network_params["module", "bias"].fill_(3.0)
    assert loss(batch([1.0]))["td_error_mean"].item() == pytest.approx(1.0 + GAMMA * 3.0 - 3.0, rel=1e-5)


def test_value_loss_regresses_on_the_td_target():
    loss = make_loss(2.0)
    out = loss(batch([1.0, -1.0]))
    targets = torch.tensor([1.0 + GAMMA * 2.0, -1.0 + GAMMA * 2.0])
    assert out["loss_value"].item() == pytest.approx((targets - 2.0).pow(2).mean().item(), rel=1e-5)


def test_each_loss_trains_only_its_own_network():
    loss = make_loss(0.0)
    out = loss(batch([1.0, 2.0, -1.0]))
    actor_params = [p for p in loss.actor_network_params.values(True, True) if p.requires_grad]
    value_params = [p for p in loss.value_network_params.values(True, True) if p.requires_grad]
    value_from_actor = torch.autograd.grad(out["loss_actor"], value_params, allow_unused=True, retain_graph=True)
    actor_from_value = torch.autograd.grad(out["loss_value"], actor_params, allow_unused=True, retain_graph=True)
    assert all(g is None for g in value_from_actor)
    assert all(g is None for g in actor_from_value)
    assert all(g is not None for g in torch.autograd.grad(out["loss_value"], value_params, retain_graph=True))
    assert all(g is not None for g in torch.autograd.grad(out["loss_actor"], actor_params))


def test_set_keys_renames_what_the_loss_reads():
    loss = CACLALoss(linear_actor("mean"), constant_value(0.0, key="v"))
    loss.set_keys(loc="mean", action="taken", value="v")
    loss.make_value_estimator(gamma=GAMMA)
    data = batch([1.0, -1.0], action_key="taken")
    out = loss(data)
    with torch.no_grad(), loss.actor_network_params.to_module(loss.actor_network):
        loc = loss.actor_network(data.select("observation"))["mean"]
    expected = (loc[0] - data["taken"][0]).pow(2).mean()
    assert out["loss_actor"].item() == pytest.approx(expected.item(), rel=1e-5)
    assert "taken" in loss.in_keys and ("next", "observation") in loss.in_keys


def test_loss_only_writes_the_td_error_priority_into_the_batch():
    loss = make_loss(1.0)
    data = batch([1.0, -1.0])
    before = data.clone()
    loss(data)
    assert set(data.keys(True, True)) == set(before.keys(True, True)) | {"td_error"}
    assert (data.exclude("td_error") == before).all()
    # δ = r + γ·1 − 1: |0.9| and |−1.1|
    torch.testing.assert_close(data["td_error"], torch.tensor([0.9, 1.1]))


def test_gamma_reaches_the_value_estimator():
    loss = CACLALoss(linear_actor(), constant_value(1.0))
    loss.make_value_estimator(gamma=0.5)
    assert loss(batch([0.0]))["value_target_mean"].item() == pytest.approx(0.5)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"weighting": "adv"}, "weighting='adv'"),
        ({"loss_function": "huber"}, "loss_function='huber'"),
        ({"var_beta": 1.5}, "var_beta=1.5"),
    ],
)
def test_bad_options_name_the_value(kwargs, message):
    with pytest.raises(ValueError, match=message):
        CACLALoss(linear_actor(), constant_value(0.0), **kwargs)


def test_var_weight_is_at_least_one_update_per_positive_sample():
    loss = make_loss(0.0, weighting="var")
    loss.eval()
    data = batch([1e-6])
    out = loss(data)
    assert out["loss_actor"].item() == pytest.approx(per_sample_squared_error(loss, data)[0].item(), rel=1e-5)
