"""MBAE's action step ``Δ(s, a)`` as a function of the networks and tensors, and its one compiled form."""
from __future__ import annotations

import functools
from collections.abc import Callable, Mapping

import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModuleBase
from tensordict.utils import NestedKey

from torchrl_mbae.choices import NORMALIZATIONS
from torchrl_mbae.modules.dynamics import DeterministicDynamicsModel

__all__ = ["action_delta", "compiled_action_delta", "normalized_gradient"]

# the compiled graph's row counts: the rows are padded to a multiple of this
_ROW_BUCKET = 8


def normalized_gradient(gradient: torch.Tensor, normalize: str) -> torch.Tensor:
    """``gradient`` divided per row by its elements' population std (``"std"``), its norm (``"l2"``) or 1.

    Where the std is zero up to rounding (a 1-D action, equal elements) ``"std"`` divides by the root mean
    square instead; a zero gradient stays zero.

    Examples:
        >>> normalized_gradient(torch.tensor([[3.0, 4.0], [0.0, 0.0]]), "l2")
        tensor([[0.6000, 0.8000],
                [0.0000, 0.0000]])
    """
    if normalize == "none":
        return gradient
    if normalize == "l2":
        scale = gradient.norm(dim=-1, keepdim=True)
    else:
        scale = gradient.std(dim=-1, correction=0, keepdim=True)
        rms = gradient.pow(2).mean(-1, keepdim=True).sqrt()
        # the std of equal elements is rounding noise; fall back to the RMS there
        tolerance = torch.finfo(gradient.dtype).eps * gradient.shape[-1] * rms
        scale = torch.where(scale > tolerance, scale, rms)
    return gradient / torch.where(scale > 0, scale, torch.ones_like(scale))


def _first_output(module: TensorDictModuleBase, inputs: Mapping[NestedKey, torch.Tensor]) -> torch.Tensor:
    """``module``'s ``out_keys[0]`` computed from ``inputs``; a world model of this package is called on the
    tensors directly (a TensorDict's construction dominates at these batch sizes)."""
    if isinstance(module, DeterministicDynamicsModel):
        return module.predict(inputs[module.observation_key], inputs[module.action_key])
    batch_size = next(iter(inputs.values())).shape[:1]
    return module(TensorDict(dict(inputs), batch_size=batch_size)).get(module.out_keys[0])


def _objective(world_model, value_network, reward_model, observation, action, *, gamma, num_samples,
               observation_key, action_key) -> torch.Tensor:
    """The value (mixed with the reward) of ``num_samples`` model draws per row, stacked."""
    num_rows = action.shape[0]
    observation = observation.expand(num_samples, *observation.shape).reshape(
        num_samples * num_rows, *observation.shape[1:]
    )
    action = action.expand(num_samples, *action.shape).reshape(num_samples * num_rows, -1)
    inputs = {observation_key: observation, action_key: action}
    next_observation = _first_output(world_model, inputs)
    objective = _first_output(value_network, {value_network.in_keys[0]: next_observation})
    if reward_model is not None:
        reward = _first_output(reward_model, inputs)
        objective = gamma * objective + (1.0 - gamma) * reward
    return objective


def action_delta(
    world_model: TensorDictModuleBase,
    value_network: TensorDictModuleBase,
    observation: torch.Tensor,
    action: torch.Tensor,
    *,
    action_lr: torch.Tensor | float,
    step_scale: torch.Tensor | None = None,
    reward_model: TensorDictModuleBase | None = None,
    gamma: float = 0.99,
    normalize: str = "std",
    random_length: bool = True,
    num_samples: int = 1,
    max_step: float | None = None,
    observation_key: NestedKey = "observation",
    action_key: NestedKey = "action",
) -> torch.Tensor:
    """``Δ = action_lr · |N(0, 1)| · step_scale · normalize(g)`` for a flat batch, ``g = ∂V(f(s, a))/∂a``.

    ``g`` is averaged over ``num_samples`` world-model draws (one call on stacked copies of the rows), and,
    with a ``reward_model``, is the gradient of ``γ·V(s') + (1 − γ)·R(s, a)``. The gradient is taken with
    respect to a detached copy of ``action`` only: no ``.grad`` is left on any parameter and no graph is
    kept. Rows whose objective or gradient is non-finite are NaN.

    Args:
        world_model: reads ``observation_key`` and ``action_key``; its ``out_keys[0]`` is ``s'``.
        value_network: reads ``s'`` under its ``in_keys[0]``; its ``out_keys[0]`` is the value.
        observation (Tensor): ``[N, *observation_shape]``.
        action (Tensor): ``[N, action_dim]``, where ``Δ`` is computed.

    Keyword Args:
        action_lr (Tensor or float): the step size (a tensor does not recompile when it changes).
        step_scale (Tensor, optional): ``[N, action_dim]`` units of the step (the action half-range, or the
            policy's std). Defaults to ``None`` (1).
        reward_model, gamma, normalize, random_length, num_samples, max_step: as
            :class:`~torchrl_mbae.modules.MBAEExploration` takes them.

    Examples:
        >>> from tensordict.nn import TensorDictModule
        >>> model = TensorDictModule(lambda s, a: s + a, in_keys=["observation", "action"], out_keys=["next"])
        >>> value = TensorDictModule(lambda s: -s.pow(2).sum(-1, keepdim=True), in_keys=["next"], out_keys=["v"])
        >>> action_delta(model, value, torch.tensor([[3.0, 4.0]]), torch.zeros(1, 2), action_lr=0.5,
        ...              normalize="l2", random_length=False)
        tensor([[-0.3000, -0.4000]])
        >>> action_delta(model, value, torch.tensor([[3.0, 4.0]]), torch.zeros(1, 2), action_lr=0.5,
        ...              normalize="l2", random_length=False, max_step=0.35)
        tensor([[-0.3000, -0.3500]])
    """
    objective = functools.partial(
        _objective, world_model, value_network, reward_model, gamma=gamma, num_samples=num_samples,
        observation_key=observation_key, action_key=action_key,
    )
    if torch.compiler.is_compiling() or torch._C._functorch.is_batchedtensor(action):
        # traced, the functional gradient lets the forward and the backward fuse into one graph; under vmap
        # (a seed batch), torch.autograd.grad cannot run
        def total(action: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
            values = objective(observation, action)
            return values.sum(), values

        gradient, values = torch.func.grad(total, has_aux=True)(action)
    else:
        with torch.enable_grad():
            leaf = action.detach().requires_grad_(True)
            values = objective(observation.detach(), leaf)
            # rows are independent, so the gradient of the sum is every row's own gradient
            if values.requires_grad:
                (gradient,) = torch.autograd.grad(values.sum(), leaf, allow_unused=True, materialize_grads=True)
            else:
                gradient = torch.zeros_like(leaf)
        values = values.detach()
    num_rows = action.shape[0]
    finite = values.reshape(num_samples, num_rows, -1).isfinite().all(-1).all(0)
    gradient = gradient / num_samples
    finite = finite & gradient.isfinite().all(-1)
    delta = action_lr * normalized_gradient(gradient, normalize)
    if random_length:
        length = torch.randn(delta.shape[:-1], dtype=delta.dtype, device=delta.device).abs()
        delta = delta * length.unsqueeze(-1)
    if max_step is not None:
        # a trust region: no component moves more than max_step units of the step scale
        delta = delta.clamp(-max_step, max_step)
    if step_scale is not None:
        delta = delta * step_scale
    return torch.where(finite.unsqueeze(-1), delta, torch.nan)


@functools.cache
def _compiled(function: Callable) -> Callable:
    """``function`` compiled once per process (lazily, at its first call), with static shapes."""
    return torch.compile(function, dynamic=False, options={"cpp_wrapper": True})


def compiled_action_delta(
    world_model: TensorDictModuleBase,
    value_network: TensorDictModuleBase,
    observation: torch.Tensor,
    action: torch.Tensor,
    **options,
) -> torch.Tensor:
    """:func:`action_delta` as one graph compiled by :func:`torch.compile` around :func:`torch.func.grad`.

    The graph has static shapes (dropout under ``torch.func.grad`` does not trace with symbolic ones), so
    the rows are padded with zeros (and a step scale of ones) to a multiple of 8: a few graphs serve every
    number of rows, each compiled once per process at its first call. Rows are independent, so the padding
    changes no real row. Compiled random draws differ from eager ones: the two agree in distribution.
    """
    num_rows = action.shape[0]
    padding = -(-num_rows // _ROW_BUCKET) * _ROW_BUCKET - num_rows

    def padded(tensor: torch.Tensor | None, value: float = 0.0) -> torch.Tensor | None:
        if tensor is None:
            return None
        if not padding:
            # a graph is specialised to its inputs' strides: an expanded (stride-0) std would compile again
            return tensor.contiguous()
        return torch.cat([tensor, tensor.new_full((padding, *tensor.shape[1:]), value)])

    options["step_scale"] = padded(options.get("step_scale"), 1.0)
    # no_grad outside the compiled function: its results carry no graph to the parameters
    with torch.no_grad():
        delta = _compiled(action_delta)(world_model, value_network, padded(observation), padded(action), **options)
    return delta[:num_rows]
