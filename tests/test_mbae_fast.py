"""MBAE's fast paths (tensors instead of TensorDicts, and ``use_compile=True``) against a reference.

The reference is MBAE's original computation, written out here: every network runs on a
TensorDict and the gradient comes from :func:`torch.autograd.grad`. With the same seed it draws
the same random numbers in the same order as the eager fast path, so the deltas must agree.
"""
from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule, TensorDictModuleBase
from torchrl.data import Bounded

from torchrl_mbae.modules import (
    ConditionalGANGenerator,
    DenseNetMLP,
    DeterministicDynamicsModel,
    MBAEExploration,
    RewardModel,
)
from torchrl_mbae.modules.action_delta import normalized_gradient
from torchrl_mbae.modules.value import make_value_network

DIM, NOISE_DIM = 4, 3


def make_networks(seed: int = 0):
    torch.manual_seed(seed)
    world_model = ConditionalGANGenerator(
        DenseNetMLP(2 * DIM + NOISE_DIM, DIM, num_cells=(16, 16)), noise_dim=NOISE_DIM
    )
    value = make_value_network(DIM, hidden_sizes=(16,))
    reward_model = RewardModel(DenseNetMLP(2 * DIM, 1, num_cells=(16,)))
    return world_model, value, reward_model


def reference_delta(mbae: MBAEExploration, observation, action, step_scale):
    """Δ as MBAE computed it before the fast path: TensorDicts and autograd.grad."""
    repeats, num_rows = mbae.num_samples, action.shape[0]
    with torch.enable_grad():
        leaf = action.detach().requires_grad_(True)
        inputs = TensorDict(
            {
                "observation": observation.expand(repeats, *observation.shape).reshape(-1, DIM),
                "action": leaf.expand(repeats, *leaf.shape).reshape(-1, DIM),
            },
            batch_size=[repeats * num_rows],
        )
        prediction = mbae.world_model(inputs.copy()).get(mbae.world_model.out_keys[0])
        value_input = TensorDict({mbae.value_network.in_keys[0]: prediction}, [repeats * num_rows])
        objective = mbae.value_network(value_input).get(mbae.value_network.out_keys[0])
        if mbae.reward_model is not None:
            reward = mbae.reward_model(inputs.copy()).get(mbae.reward_model.out_keys[0])
            objective = mbae.gamma * objective + (1.0 - mbae.gamma) * reward
        (gradient,) = torch.autograd.grad(objective.sum(), leaf)
    gradient = gradient / repeats
    finite = objective.reshape(repeats, num_rows, -1).isfinite().all(-1).all(0)
    finite = finite & gradient.isfinite().all(-1)
    delta = mbae.action_lr * normalized_gradient(gradient, mbae.normalize)
    if mbae.random_length:
        delta = delta * torch.randn(num_rows).abs().unsqueeze(-1)
    delta = delta * step_scale
    return torch.where(finite.unsqueeze(-1), delta, torch.nan)


def make_inputs(num_rows: int, seed: int = 1):
    generator = torch.Generator().manual_seed(seed)
    observation = torch.randn(num_rows, DIM, generator=generator)
    action = torch.rand(num_rows, DIM, generator=generator) * 2 - 1
    scale = torch.rand(num_rows, DIM, generator=generator) + 0.1
    return observation, action, scale


def fast_and_reference(mbae: MBAEExploration, num_rows: int = 7):
    observation, action, scale = make_inputs(num_rows)
    torch.manual_seed(5)
    fast = mbae.action_delta(observation, action, policy_scale=scale)
    torch.manual_seed(5)
    reference = reference_delta(mbae, observation, action, scale)
    return fast, reference


@pytest.mark.parametrize("normalize", ["std", "l2", "none"])
@pytest.mark.parametrize("use_reward_model", [False, True])
@pytest.mark.parametrize("num_samples", [1, 3])
def test_eager_path_matches_the_reference(normalize, use_reward_model, num_samples):
    world_model, value, reward_model = make_networks()
    mbae = MBAEExploration(
        world_model, value, normalize=normalize, num_samples=num_samples,
        reward_model=reward_model if use_reward_model else None, spec=Bounded(-1.0, 1.0, (DIM,)),
    )
    fast, reference = fast_and_reference(mbae)
    assert fast.isfinite().all()
    torch.testing.assert_close(fast, reference)


class OpaqueWorldModel(TensorDictModuleBase):
    """A world model MBAE knows nothing about: it can only be called on a TensorDict."""

    def __init__(self, inner: TensorDictModuleBase) -> None:
        self.in_keys, self.out_keys = inner.in_keys, inner.out_keys
        super().__init__()
        self.inner = inner

    def forward(self, tensordict):
        return self.inner(tensordict)


def test_modules_without_a_tensor_shortcut_run_on_a_tensordict():
    world_model, value, _ = make_networks()
    mbae = MBAEExploration(OpaqueWorldModel(world_model), value, spec=Bounded(-1.0, 1.0, (DIM,)))
    fast, reference = fast_and_reference(mbae)
    torch.testing.assert_close(fast, reference)


def test_nonfinite_rows_are_nan_and_the_others_match():
    world_model, _, _ = make_networks()
    # V is NaN where the first predicted coordinate is positive
    value = TensorDictModule(
        lambda s: torch.where(s[..., :1] > 0, torch.nan, -s.pow(2).sum(-1, keepdim=True)),
        in_keys=["observation"], out_keys=["state_value"],
    )
    mbae = MBAEExploration(world_model.eval(), value, spec=Bounded(-1.0, 1.0, (DIM,)))
    fast, reference = fast_and_reference(mbae, num_rows=16)
    bad = reference.isnan().any(-1)
    assert bad.any() and not bad.all()
    assert fast[bad].isnan().all()
    torch.testing.assert_close(fast[~bad], reference[~bad])


@pytest.fixture
def fresh_compile_cache():
    """A clean dynamo cache, and random numbers drawn as in eager mode so that Δ can be compared."""
    import torch._inductor.config as inductor_config

    torch.compiler.reset()
    with inductor_config.patch(fallback_random=True):
        yield
    torch.compiler.reset()


@pytest.mark.slow
@pytest.mark.parametrize(
    "options",
    [
        {"normalize": "std"},
        {"normalize": "l2", "use_reward_model": True, "num_samples": 2},
        {"normalize": "none", "random_length": False},
    ],
    ids=["std", "l2-reward-samples", "none"],
)
def test_compiled_path_matches_the_eager_path(fresh_compile_cache, options):
    from torch._dynamo.utils import counters

    options = dict(options)
    world_model, value, reward_model = make_networks()
    world_model.eval()  # dropout's mask is drawn differently in a compiled graph
    if options.pop("use_reward_model", False):
        options["reward_model"] = reward_model.eval()
    spec = Bounded(-1.0, 1.0, (DIM,))
    eager = MBAEExploration(world_model, value, spec=spec, **options)
    compiled = MBAEExploration(world_model, value, spec=spec, use_compile=True, **options)
    # a multiple of the padding bucket, so that both draw the same noise for the same rows
    observation, action, scale = make_inputs(16)
    for mbae in (eager, compiled):
        torch.manual_seed(5)
        mbae.result = mbae.action_delta(observation, action, policy_scale=scale)
    assert counters["stats"]["unique_graphs"] >= 1
    torch.testing.assert_close(compiled.result, eager.result, rtol=1e-4, atol=1e-5)


@pytest.mark.slow
def test_compiled_padding_changes_no_real_row(fresh_compile_cache):
    torch.manual_seed(0)
    # no random draws at all, so 13 rows padded to 16 must give the eager rows exactly
    world_model = DeterministicDynamicsModel(DenseNetMLP(2 * DIM, DIM, num_cells=(16, 16))).eval()
    value = make_value_network(DIM, hidden_sizes=(16,))
    options = {"spec": Bounded(-1.0, 1.0, (DIM,)), "random_length": False}
    observation, action, scale = make_inputs(13)
    eager = MBAEExploration(world_model, value, **options).action_delta(observation, action)
    compiled = MBAEExploration(world_model, value, use_compile=True, **options)
    torch.testing.assert_close(compiled.action_delta(observation, action), eager, rtol=1e-4, atol=1e-5)


@pytest.mark.slow
@pytest.mark.parametrize("batch_shape", [(13,), (3, 7)], ids=["13-rows", "3x7"])
def test_compiled_forward_sets_the_same_rows_and_actions_as_the_eager_one(fresh_compile_cache, batch_shape):
    # no random draws in Δ (no model noise, no random length), so only the row choice, drawn
    # before the graph, is random
    torch.manual_seed(0)
    world_model = DeterministicDynamicsModel(DenseNetMLP(2 * DIM, DIM, num_cells=(16, 16)))
    value = make_value_network(DIM, hidden_sizes=(16,))
    options = {"spec": Bounded(-1.0, 1.0, (DIM,)), "p": 0.4, "random_length": False,
               "policy_scale_key": "scale", "action_lr_init": 2.0}
    eager = MBAEExploration(world_model.eval(), value, **options)
    compiled = MBAEExploration(world_model, value, use_compile=True, **options)
    num_rows = batch_shape[0] * batch_shape[-1] if len(batch_shape) > 1 else batch_shape[0]
    observation, action, scale = (x.reshape(*batch_shape, DIM) for x in make_inputs(num_rows))
    data = TensorDict({"observation": observation, "action": action, "scale": scale}, list(batch_shape))
    for mbae in (eager, compiled):
        torch.manual_seed(0)
        with torch.no_grad():
            mbae.out = mbae(data.clone())
    changed = eager.out["mbae"]
    # some rows set, some not, and the padding (the chosen count is no multiple of 8) set none
    assert changed.any() and not changed.all() and int(changed.sum()) % 8
    assert torch.equal(compiled.out["mbae"], changed)
    torch.testing.assert_close(compiled.out["action"], eager.out["action"], rtol=1e-4, atol=1e-5)
    # the step of 2 half-ranges pushes some actions onto the bounds
    assert (eager.out["action"].abs() == 1).any()
    for name in ("num_nonfinite", "num_zero_delta", "last_changed_fraction", "last_mean_delta_norm"):
        torch.testing.assert_close(getattr(compiled, name), getattr(eager, name), rtol=1e-4, atol=1e-5)


@pytest.mark.slow
def test_compiled_forward_under_no_grad_leaves_no_gradients_and_skips_nonfinite_rows(fresh_compile_cache):
    world_model, _, _ = make_networks()
    value = TensorDictModule(
        lambda s: torch.where(s[..., :1] > 0, torch.nan, -s.pow(2).sum(-1, keepdim=True)),
        in_keys=["observation"], out_keys=["state_value"],
    )
    mbae = MBAEExploration(world_model, value, p=1.0, spec=Bounded(-1.0, 1.0, (DIM,)), use_compile=True)
    observation, action, _ = make_inputs(16)
    data = TensorDict({"observation": observation, "action": action}, [16])
    with torch.no_grad():
        out = mbae(data.clone())
    changed = out["mbae"].squeeze(-1)
    assert changed.any() and not changed.all()
    assert int(mbae.num_nonfinite) == int((~changed).sum())
    torch.testing.assert_close(out["action"][~changed], action[~changed])
    assert out["action"].isfinite().all() and (out["action"].abs() <= 1).all()
    assert all(parameter.grad is None for parameter in world_model.parameters())
    assert not out["action"].requires_grad
