"""S seeds of one agent in one process: their tensors stacked along a leading seed dimension, and calls
vmapped over it."""
from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator, Mapping, Sequence
from typing import Any

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModuleBase, TensorDictParams
from torch import nn

from torchrl_mbae.modules.held import Held

__all__ = ["SeedBatch", "SeedBatchedPolicy", "clip_grad_norm_per_seed", "seed_share"]


class SeedBatch:
    """The modules of S agents made from one config (seeds ``seed … seed+S−1``), as one batch.

    Every tensor of the first agent's modules (parameters and buffers, reached through any module that
    registers them) takes the stack of the S agents' own values as its data, ``[S, *shape]``. The tensor
    objects stay the same, so whatever held them still does: the optimisers (whose state is then
    stacked too, and elementwise, so seed by seed), the target updaters (whose copies and averages are
    elementwise as well), a loss that reads another loss's target parameters, and ``state_dict()``.
    The first agent then stands for the batch: its calls run under :meth:`vmap`, which gives each call
    one seed's slice of every tensor, so that no value crosses seeds.

    Args:
        modules (sequence of mappings of str to nn.Module): each agent's modules by name, every module that
            holds a tensor its calls read (``Agent.tensor_holders``), the same names and shapes in each. The
            first agent's become the batch's; the others are read and can be dropped.

    Keyword Args:
        randomness (str): how :meth:`vmap` draws random numbers (see :func:`torch.vmap`): ``"different"``
            (default) draws each seed's apart; ``"same"`` gives every seed the draws of one unbatched call.

    Examples:
        >>> import torch
        >>> from torch import nn
        >>> seeds = []
        >>> for seed in range(3):
        ...     _ = torch.manual_seed(seed)
        ...     seeds.append({"linear": nn.Linear(2, 1)})
        >>> batch = SeedBatch(seeds)
        >>> linear = seeds[0]["linear"]
        >>> linear.weight.shape
        torch.Size([3, 1, 2])
        >>> batch.vmap(linear)(torch.ones(3, 5, 2)).shape
        torch.Size([3, 5, 1])
    """

    def __init__(self, modules: Sequence[Mapping[str, nn.Module]], *, randomness: str = "different") -> None:
        if not modules:
            raise ValueError("SeedBatch needs the modules of at least one seed, got none")
        if randomness not in ("different", "same"):
            raise ValueError(f"randomness={randomness!r} is invalid: 'different' or 'same'")
        self.randomness = randomness
        self.num_seeds = len(modules)
        self.modules = nn.ModuleDict(dict(modules[0]))
        template = TensorDict.from_module(self.modules)
        per_seed = [TensorDict.from_module(nn.ModuleDict(dict(seed_modules))) for seed_modules in modules]
        keys = set(template.keys(True, True))
        for seed, tensors in enumerate(per_seed):
            if set(tensors.keys(True, True)) != keys:
                differing = sorted(keys ^ set(tensors.keys(True, True)), key=str)
                raise ValueError(f"seed {seed}'s modules hold other tensors than seed 0's: {differing}")
        stacked_ids = set()
        for key, tensor in template.items(True, True):
            # a tensor shared by several modules is stacked once
            if id(tensor) in stacked_ids:
                continue
            stacked_ids.add(id(tensor))
            tensor.data = torch.stack([tensors.get(key).data for tensors in per_seed])
        #: every tensor of :attr:`modules` (now stacked), by its place in them (a shared one under each of its places)
        self.tensors = template
        self._all = _Places(self.modules, self.tensors)

    def vmap(self, function: Callable[..., Any], *, reads: nn.Module | None = None) -> Callable[..., Any]:
        """``function`` run for every seed at once, on seed ``k``'s slice of the modules' tensors and of each
        argument (tensors and tensordicts with a leading seed dimension); its outputs gain that dimension.

        ``reads``: the module ``function`` runs (a loss, a policy), so that only the places of the tensors it
        can reach are swapped, which costs less (see :meth:`tensors_reached_by`). ``None`` (default): all.
        """
        places = self._all if reads is None else _Places(self.modules, self.tensors_reached_by(reads))

        def on_one_seed(slices: tuple[torch.Tensor, ...], *args: Any) -> Any:
            with places.holding(slices):
                return function(*args)

        batched = torch.vmap(on_one_seed, randomness=self.randomness)
        return lambda *args: batched(places.stacked, *args)

    @torch.no_grad()
    def per_seed(self, function: Callable[[int], Any]) -> list[Any]:
        """``function(k)`` for each seed ``k`` in turn, with the modules holding seed ``k``'s slices (views:
        in-place changes land in the batch). For what vmap cannot run: counters read as Python numbers, the
        schedules they drive, and the statistics a log reads with ``item()``."""
        results = []
        for seed in range(self.num_seeds):
            with self._all.holding(tuple(tensor[seed] for tensor in self._all.stacked)):
                results.append(function(seed))
        return results

    def tensors_reached_by(self, module: nn.Module) -> TensorDictBase:
        """The places in :attr:`tensors` of every tensor ``module`` holds, registered or
        :class:`~torchrl_mbae.modules.held.Held` (a loss reads the world model it holds that way)."""
        reached = {id(tensor) for tensor in _tensors_reached_by(module)}
        keys = [key for key, tensor in self.tensors.items(True, True) if id(tensor) in reached]
        return self.tensors.select(*keys)


class _Places:
    """Where each tensor of ``tensors`` (keyed as :meth:`TensorDict.from_module` keys ``modules``) sits: the
    dicts that hold it (a module's ``_parameters`` or ``_buffers``, a ``TensorDictParams``' entries) and its
    name in each. Swapping by plain assignment costs a fraction of ``to_module``'s tensordict machinery, which
    costs more than these small networks' arithmetic.
    """

    def __init__(self, modules: nn.Module, tensors: TensorDictBase) -> None:
        places: dict[int, list[tuple[dict, str]]] = {}
        stacked: dict[int, torch.Tensor] = {}
        for key, tensor in tensors.items(True, True):
            *path, name = key if isinstance(key, tuple) else (key,)
            holder = modules
            for step in path:
                holder = _entries(holder, step)[step]
            entries = _entries(holder, name)
            # a place reached by two keys (a loss's target parameters that MBAE reads too) is one place
            if all(entries is not other or name != other_name for other, other_name in places.get(id(tensor), [])):
                places.setdefault(id(tensor), []).append((entries, name))
            stacked[id(tensor)] = tensor
        #: each tensor once, and the places that hold it
        self.stacked = tuple(stacked.values())
        self.places = [places[identity] for identity in stacked]

    @contextlib.contextmanager
    def holding(self, slices: Sequence[torch.Tensor]) -> Iterator[None]:
        """Every place holds its tensor's slice (one seed's) inside the block, and the stacked tensor after it."""
        self._put(slices)
        try:
            yield
        finally:
            self._put(self.stacked)

    def _put(self, tensors: Sequence[torch.Tensor]) -> None:
        for tensor, places in zip(tensors, self.places):
            for entries, name in places:
                entries[name] = tensor


def _entries(holder: nn.Module | TensorDictBase, name: str) -> dict:
    """The dict in which ``holder`` keeps its entry ``name``: a submodule, parameter or buffer, or a (nested)
    tensordict's entry (a ``TensorDictParams`` keeps its entries in its own tensordict)."""
    if isinstance(holder, TensorDictParams):
        holder = holder._param_td
    if isinstance(holder, TensorDictBase):
        return holder._tensordict
    for entries in (holder._modules, holder._parameters, holder._buffers):
        if name in entries:
            return entries
    raise KeyError(f"{type(holder).__name__} holds no {name!r}")


class SeedBatchedPolicy(TensorDictModuleBase):
    """A policy of a :class:`SeedBatch`'s agent, run on the envs of all its seeds at once.

    The env batch holds ``S · num_envs`` rows, seed ``k``'s envs at rows ``k·num_envs …``; each seed's
    rows are run with that seed's networks (and its schedules and statistics), under vmap.

    Args:
        policy (TensorDictModuleBase): the first agent's policy (or actor), whose modules the batch holds.
        seeds (SeedBatch): the batch.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from tensordict.nn import TensorDictModule
        >>> seeds = []
        >>> for seed in range(2):
        ...     _ = torch.manual_seed(seed)
        ...     seeds.append({"actor": TensorDictModule(torch.nn.Linear(3, 1), ["observation"], ["action"])})
        >>> batch = SeedBatch(seeds)
        >>> policy = SeedBatchedPolicy(seeds[0]["actor"], batch)
        >>> policy(TensorDict(observation=torch.ones(4, 3), batch_size=[4]))["action"].shape
        torch.Size([4, 1])
    """

    def __init__(self, policy: TensorDictModuleBase, seeds: SeedBatch) -> None:
        super().__init__()
        self.in_keys = policy.in_keys
        self.out_keys = policy.out_keys
        # held, not registered: the batch's modules hold the policy's tensors
        self._policy = Held(policy)
        self.num_seeds = seeds.num_seeds
        self._batched = seeds.vmap(policy, reads=policy)

    @property
    def policy(self) -> TensorDictModuleBase:
        return self._policy.value

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        seed_share(tensordict.shape[0], self.num_seeds)
        inputs = tensordict.select(*self.in_keys, strict=False).reshape(self.num_seeds, -1)
        outputs = self._batched(inputs).reshape(tensordict.shape)
        return tensordict.update(outputs.select(*self.out_keys, strict=False))


def seed_share(rows: int, num_seeds: int) -> int:
    """The env rows of each seed in a seed batch's ``rows`` (seed ``k``'s at rows ``k · share …``); one line if
    they do not split evenly.

    Examples:
        >>> seed_share(30, 3)
        10
    """
    if rows % num_seeds:
        raise ValueError(f"a batch of {rows} env rows cannot be split into {num_seeds} seeds' equal shares")
    return rows // num_seeds


def _tensors_reached_by(module: nn.Module, seen: set[int] | None = None) -> list[torch.Tensor]:
    seen = set() if seen is None else seen
    if id(module) in seen:
        return []
    seen.add(id(module))
    tensors = list(TensorDict.from_module(module).values(True, True))
    for submodule in module.modules():
        for value in vars(submodule).values():
            if isinstance(value, Held) and isinstance(value.value, nn.Module):
                tensors += _tensors_reached_by(value.value, seen)
    return tensors


def clip_grad_norm_per_seed(parameters: Sequence[torch.Tensor], max_norm: float) -> torch.Tensor:
    """:func:`torch.nn.utils.clip_grad_norm_` for each seed's slice of stacked ``[S, ...]`` parameters.

    Each seed's gradients are scaled by ``max_norm / (norm + 1e-6)`` when their norm over all
    ``parameters`` exceeds ``max_norm``; returns the S norms.

    Examples:
        >>> weight = torch.nn.Parameter(torch.zeros(2, 3))
        >>> weight.grad = torch.tensor([[3.0, 4.0, 0.0], [0.3, 0.4, 0.0]])
        >>> clip_grad_norm_per_seed([weight], 1.0)
        tensor([5.0000, 0.5000])
        >>> weight.grad[0]
        tensor([0.6000, 0.8000, 0.0000])
    """
    grads = [parameter.grad for parameter in parameters if parameter.grad is not None]
    if not grads:
        return torch.zeros(0)
    num_seeds = grads[0].shape[0]
    # as torch's clip_grad_norm_ computes it: each tensor's norm, then the norm of those
    norms = torch.linalg.vector_norm(
        torch.stack([torch.linalg.vector_norm(grad.reshape(num_seeds, -1), dim=-1) for grad in grads]), dim=0
    )
    coefficient = (max_norm / (norms + 1e-6)).clamp(max=1.0)
    for grad in grads:
        grad.mul_(coefficient.reshape(num_seeds, *(1,) * (grad.dim() - 1)))
    return norms
