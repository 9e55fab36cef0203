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


# The TorchRL-level API ------------------------------------------------------------------


def test_reduction_none_gives_the_rows_whose_means_are_the_mean_reduction():
    rewards = [2.0, -1.0, 0.5, 0.0, 3.0]
    data = batch(rewards)
    outs = {}
    for reduction in ("mean", "sum", "none"):
        loss = make_loss(0.0, weighting="td", reduction=reduction)
        outs[reduction] = loss(data.clone())
    error = per_sample_squared_error(make_loss(0.0), data)
    delta = torch.tensor(rewards)
    positive = delta > 0
    # the critic: one value per row, V = 0 and the target r (γ·V_target = 0)
    torch.testing.assert_close(outs["none"]["loss_value"], delta.pow(2))
    torch.testing.assert_close(outs["sum"]["loss_value"], delta.pow(2).sum())
    # the actor: one value per row that trains it
    torch.testing.assert_close(outs["none"]["loss_actor"], (error * delta)[positive])
    torch.testing.assert_close(outs["sum"]["loss_actor"], (error * delta)[positive].sum())
    torch.testing.assert_close(outs["none"]["loss_actor"].mean(), outs["mean"]["loss_actor"])
    torch.testing.assert_close(outs["none"]["loss_value"].mean(), outs["mean"]["loss_value"])
    assert outs["none"]["td_error_mean"].shape == ()


def test_reduction_is_checked():
    with pytest.raises(ValueError, match="reduction must be one of .*got 'max'"):
        make_loss(0.0, reduction="max")


def test_dispatch_takes_keyword_tensors_and_follows_select_out_keys():
    loss = make_loss(0.0)
    data = batch([1.0, -1.0, 2.0])
    kwargs = {
        "observation": data["observation"],
        "action": data["action"],
        "next_observation": data["next", "observation"],
        "next_reward": data["next", "reward"],
        "next_done": data["next", "done"],
        "next_terminated": data["next", "terminated"],
    }
    outputs = loss(**kwargs)
    assert len(outputs) == len(loss.out_keys)
    expected = loss(data)
    for key, value in zip(loss.out_keys, outputs):
        torch.testing.assert_close(value, expected[key])
    loss.select_out_keys("loss_value", "loss_actor")
    loss_value, loss_actor = loss(**kwargs)
    torch.testing.assert_close(loss_value, expected["loss_value"])
    torch.testing.assert_close(loss_actor, expected["loss_actor"])
    assert sorted(loss(data).keys()) == ["loss_actor", "loss_value"]


def test_out_keys_are_what_forward_writes():
    # "var" first: its extra output must not leak into the losses built after it
    for weighting in ("var", "none"):
        loss = make_loss(0.0, weighting=weighting)
        assert set(loss(batch([1.0, -1.0])).keys()) == set(loss.out_keys)
        assert ("td_error_var" in loss.out_keys) == (weighting == "var")


def test_public_actor_and_value_losses_match_forward():
    loss = make_loss(0.5, weighting="td")
    data = batch([1.0, -1.0, 2.0])
    out = loss(data.clone())
    fresh = data.clone()
    loss_value, value_metadata = loss.value_loss(fresh)
    loss_actor, actor_metadata = loss.actor_loss(data.clone())
    torch.testing.assert_close(loss_value, out["loss_value"])
    torch.testing.assert_close(loss_actor, out["loss_actor"])
    assert set(value_metadata) | set(actor_metadata) | {"loss_actor", "loss_value"} == set(loss.out_keys)
    assert "td_error" in fresh.keys()
    assert loss_actor.requires_grad and loss_value.requires_grad


def test_priority_weights_weight_both_losses():
    loss = make_loss(0.0)
    data = batch([1.0, 2.0, -1.0])
    weights = torch.tensor([1.0, 3.0, 2.0])
    data["priority_weight"] = weights
    out = loss(data)
    delta = torch.tensor([1.0, 2.0, -1.0])
    torch.testing.assert_close(out["loss_value"], (weights * delta.pow(2)).sum() / weights.sum())
    error = per_sample_squared_error(loss, data)
    torch.testing.assert_close(out["loss_actor"], (weights * error)[:2].sum() / weights[:2].sum())


def test_set_keys_reads_reward_done_and_terminated_under_next():
    loss = make_loss(5.0)
    loss.set_keys(reward="r", done="d", terminated="t")
    data = batch([1.0, 1.0], terminated=[True, False])
    data.rename_key_(("next", "reward"), ("next", "r"))
    data.rename_key_(("next", "done"), ("next", "d"))
    data.rename_key_(("next", "terminated"), ("next", "t"))
    assert {("next", "r"), ("next", "d"), ("next", "t")} <= set(loss.in_keys)
    expected = ((1 - 5) + (1 + GAMMA * 5 - 5)) / 2
    assert loss(data)["td_error_mean"].item() == pytest.approx(expected, rel=1e-5)
    loss.set_keys(priority="priority")
    loss(data)
    assert "priority" in data.keys()


# The reference options -----------------------------------------------------------------


def test_normalize_advantage_divides_the_td_weight_by_the_batch_std():
    rewards = torch.tensor([2.0, -1.0, 0.5, 3.0])
    data = batch(rewards)
    out = make_loss(0.0, weighting="td", normalize_advantage=True)(data)
    error = per_sample_squared_error(make_loss(0.0), data)
    weight = rewards / rewards.std(correction=0)
    positive = rewards > 0
    expected = (error * weight)[positive].sum() / positive.sum()
    torch.testing.assert_close(out["loss_actor"], expected)
    # a batch of equal δ has std 0: the weight is δ itself
    same = batch([1.0, 1.0])
    plain = make_loss(0.0, weighting="td")(same)["loss_actor"]
    torch.testing.assert_close(make_loss(0.0, weighting="td", normalize_advantage=True)(same)["loss_actor"], plain)


def test_normalize_advantage_needs_td_weighting():
    message = "normalize_advantage=True scales the δ weight of weighting='td'; got weighting='none'"
    with pytest.raises(ValueError, match=message):
        make_loss(0.0, normalize_advantage=True)


def test_exploratory_only_trains_the_actor_on_exploratory_rows_alone():
    data = batch([1.0, 2.0, 1.5, -1.0])
    data["exploratory"] = torch.tensor([[True], [False], [True], [True]])
    loss = make_loss(0.0, exploratory_only=True)
    out = loss(data)
    error = per_sample_squared_error(loss, data)
    torch.testing.assert_close(out["loss_actor"], (error[0] + error[2]) / 2)
    # the greedy row with δ > 0 gives no gradient
    greedy = data[1:2]
    assert loss(greedy)["loss_actor"].item() == 0.0
    assert all(g is None or torch.count_nonzero(g) == 0 for g in actor_grads(loss, loss(greedy)["loss_actor"]))
    # by default every row with δ > 0 trains the actor
    torch.testing.assert_close(make_loss(0.0)(data)["loss_actor"], error[:3].mean())


def test_exploratory_only_without_the_mask_says_which_entry_is_missing():
    loss = make_loss(0.0, exploratory_only=True)
    with pytest.raises(KeyError, match=r"exploratory_only=True reads the bool entry 'exploratory'"):
        loss(batch([1.0]))
    loss.set_keys(exploratory="explored")
    data = batch([1.0, 1.0])
    data["explored"] = torch.tensor([[False], [True]])
    error = per_sample_squared_error(loss, data)
    torch.testing.assert_close(loss(data)["loss_actor"], error[1])


def test_td_error_diagnostics_per_group():
    # V = 0, so δ = r; rows: MBAE, MBAE, Gaussian, Gaussian, Gaussian, greedy
    rewards = torch.tensor([1.0, -2.0, 0.5, -0.5, -1.0, 3.0])
    data = batch(rewards)
    data["mbae"] = torch.tensor([True, True, False, False, False, False]).unsqueeze(-1)
    data["exploratory"] = torch.tensor([True, True, True, True, True, False]).unsqueeze(-1)
    out = make_loss(0.0)(data)
    expected = {
        "mbae": (1 / 2, -0.5, 2 / 6),
        "gaussian": (1 / 3, -1 / 3, 3 / 6),
        "greedy": (1.0, 3.0, 1 / 6),
    }
    for group, (share, mean, fraction) in expected.items():
        assert out[f"positive_td_fraction_{group}"].item() == pytest.approx(share)
        assert out[f"td_error_mean_{group}"].item() == pytest.approx(mean)
        assert out[f"batch_fraction_{group}"].item() == pytest.approx(fraction)
        assert not out[f"positive_td_fraction_{group}"].requires_grad


def test_empty_groups_report_zeros_not_nan():
    data = batch([1.0, -2.0])
    out = make_loss(0.0)(data)  # neither mask: every group is empty
    data["mbae"] = torch.tensor([[True], [False]])
    only_mbae = make_loss(0.0)(data)  # without `exploratory`, only the MBAE group is known
    for group in ("mbae", "gaussian", "greedy"):
        for name in ("positive_td_fraction", "td_error_mean", "batch_fraction"):
            assert out[f"{name}_{group}"].item() == 0.0
    assert only_mbae["batch_fraction_mbae"].item() == 0.5
    assert only_mbae["positive_td_fraction_mbae"].item() == 1.0
    assert only_mbae["batch_fraction_gaussian"].item() == only_mbae["batch_fraction_greedy"].item() == 0.0


def test_group_masks_follow_set_keys():
    data = batch([1.0, -2.0])
    data["model_based"] = torch.tensor([[False], [True]])
    data["explored"] = torch.tensor([[False], [True]])
    loss = make_loss(0.0)
    loss.set_keys(mbae="model_based", exploratory="explored")
    out = loss(data)
    assert out["td_error_mean_mbae"].item() == pytest.approx(-2.0)
    assert out["td_error_mean_greedy"].item() == pytest.approx(1.0)
    assert out["batch_fraction_gaussian"].item() == 0.0


def test_balanced_row_groups_weigh_each_row_type_by_its_share_of_the_batch():
    # V = 0, so δ = r: MBAE's rows (0-3) rated far better than the Gaussian (4-5) and greedy (6-7) ones
    rewards = torch.tensor([5.0, 4.0, 3.0, -1.0, 0.1, -0.2, 0.2, 0.3])
    data = batch(rewards)
    data["mbae"] = torch.tensor([True] * 4 + [False] * 4).unsqueeze(-1)
    data["exploratory"] = torch.tensor([True] * 6 + [False] * 2).unsqueeze(-1)
    loss = make_loss(0.0, weighting="td", balance_row_groups=True)
    error = per_sample_squared_error(loss, data)
    training = rewards > 0
    mean_weight = rewards[training].mean()
    expected = 0.0
    for rows, share in ((slice(0, 4), 4 / 8), (slice(4, 6), 2 / 8), (slice(6, 8), 2 / 8)):
        passing = training[rows]
        delta, group_error = rewards[rows][passing], error[rows][passing]
        expected += share * (delta * mean_weight / delta.mean() * group_error).mean()
    assert loss(data)["loss_actor"].item() == pytest.approx(expected.item(), rel=1e-5)
    # unbalanced, MBAE's three rows carry 12 of the 12.6 of δ
    unbalanced = (rewards[training] * error[training]).mean()
    assert make_loss(0.0, weighting="td")(data)["loss_actor"].item() == pytest.approx(unbalanced.item(), rel=1e-5)


def test_balanced_row_groups_with_one_row_type_is_the_plain_loss():
    data = batch([1.0, -2.0, 0.5, 3.0])
    for weighting in ("none", "td"):
        plain = make_loss(0.0, weighting=weighting)(data)["loss_actor"]
        balanced = make_loss(0.0, weighting=weighting, balance_row_groups=True)(data)["loss_actor"]
        torch.testing.assert_close(balanced, plain)
    # no row trains the actor: still exactly zero
    assert make_loss(0.0, balance_row_groups=True)(batch([-1.0, -2.0]))["loss_actor"].item() == 0.0


def _constant_scoring_critic(loss: CACLALoss, value: float) -> None:
    """The scoring critic (and its target) output ``value`` everywhere."""
    for params in (loss.scoring_network_params, loss.target_scoring_network_params):
        for name, tensor in params.items(True, True):
            tensor.data.fill_(value if name[-1] == "bias" else 0.0)


def test_decoupled_scoring_trains_the_actor_on_the_second_critic_s_td_error():
    # the first critic is 0, so its δ = r > 0 everywhere; the second is 5, so its δ = r + 0.9·5 − 5 = r − 0.5
    loss = make_loss(0.0, decoupled_scoring=True)
    _constant_scoring_critic(loss, 5.0)
    data = batch([0.3, 1.0, 2.0, 0.1])
    out = loss(data)
    error = per_sample_squared_error(loss, data)
    assert out["positive_td_fraction"].item() == pytest.approx(0.5)
    assert out["loss_actor"].item() == pytest.approx(error[1:3].mean().item(), rel=1e-5)
    # both critics regress on their own targets: 0 + 0.9·0 and 0.9·5 from the targets, r added
    rewards = torch.tensor([0.3, 1.0, 2.0, 0.1])
    first = (rewards - 0.0).pow(2).mean()
    second = (rewards + GAMMA * 5.0 - 5.0).pow(2).mean()
    assert out["loss_value"].item() == pytest.approx((first + second).item(), rel=1e-5)
    # the public actor loss says the same
    torch.testing.assert_close(loss.actor_loss(data)[0], out["loss_actor"])


def test_the_scoring_critic_starts_independent_and_its_target_follows_the_updates():
    torch.manual_seed(0)
    value = TensorDictModule(nn.Linear(OBS, 1), in_keys=["observation"], out_keys=["state_value"])
    loss = CACLALoss(linear_actor(), value, decoupled_scoring=True)
    first = loss.value_network_params.flatten_keys()
    second = loss.scoring_network_params.flatten_keys()
    assert not any(torch.equal(first[key], second[key]) for key in first.keys())
    updater = HardUpdate(loss, value_network_update_interval=1)
    with torch.no_grad():
        for tensor in loss.scoring_network_params.values(True, True):
            tensor.add_(1.0)
    updater.step()
    torch.testing.assert_close(loss.target_scoring_network_params.flatten_keys().to_dict(),
                               loss.scoring_network_params.flatten_keys().detach().to_dict())
    # the summed critic loss trains both critics
    out = loss(batch([1.0, -1.0]))
    first_grads = torch.autograd.grad(out["loss_value"], list(loss.value_network_params.values(True, True)),
                                      retain_graph=True)
    second_grads = torch.autograd.grad(out["loss_value"], list(loss.scoring_network_params.values(True, True)))
    assert all(grad.abs().sum() > 0 for grad in (*first_grads, *second_grads))
