"""One optimisation step of a TorchRL loss module."""
from __future__ import annotations

import copy
from collections.abc import Sequence

import torch
from tensordict import TensorDictBase
from torch import nn
from torchrl.objectives import LossModule
from torchrl.objectives.utils import TargetNetUpdater

from torchrl_mbae.pipeline.seed_batch import SeedBatch, clip_grad_norm_per_seed

__all__ = ["LossStep", "trainable_parameters"]


def trainable_parameters(params: TensorDictBase | nn.Module) -> list[nn.Parameter]:
    """The parameters (not buffers) held by a module or by a loss module's ``*_params`` tensordict."""
    tensors = params.parameters() if isinstance(params, nn.Module) else params.values(True, True)
    return [tensor for tensor in tensors if isinstance(tensor, nn.Parameter) and tensor.requires_grad]


class LossStep:
    """Zero the gradients, back-propagate the sum of a loss module's ``loss_*`` outputs, step.

    Args:
        loss (LossModule): the loss module.
        optimizer (torch.optim.Optimizer): over the parameters the loss trains.

    Keyword Args:
        grad_clip (float, optional): max gradient norm over the optimised parameters.
        target_updater (TargetNetUpdater, optional): stepped after every optimiser step.
        every (int): run on every ``every``-th agent update. Defaults to 1.
        batch_size (int, optional): the rows of each replay batch this step trains on; the
            trainer samples enough rows for its largest due step and gives each its first
            ``batch_size``. ``None`` (default): the replay buffer's batch size.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.data import Bounded
        >>> from torchrl.objectives import SoftUpdate
        >>> from torchrl_mbae.modules.actor import make_gaussian_actor
        >>> from torchrl_mbae.modules.value import make_value_network
        >>> from torchrl_mbae.objectives.cacla import CACLALoss
        >>> spec = Bounded(-1.0, 1.0, shape=(2,))
        >>> loss = CACLALoss(make_gaussian_actor(3, spec), make_value_network(3))
        >>> step = LossStep(loss, torch.optim.Adam(loss.parameters(), lr=1e-3),
        ...                 target_updater=SoftUpdate(loss, tau=0.01))
        >>> batch = TensorDict({
        ...     "observation": torch.randn(8, 3), "action": spec.rand((8,)),
        ...     ("next", "observation"): torch.randn(8, 3), ("next", "reward"): torch.randn(8, 1),
        ...     ("next", "done"): torch.zeros(8, 1, dtype=torch.bool),
        ...     ("next", "terminated"): torch.zeros(8, 1, dtype=torch.bool),
        ... }, batch_size=[8])
        >>> "loss_value" in step(batch).keys()
        True
    """

    def __init__(
        self,
        loss: LossModule,
        optimizer: torch.optim.Optimizer,
        *,
        grad_clip: float | None = None,
        target_updater: TargetNetUpdater | None = None,
        every: int = 1,
        batch_size: int | None = None,
    ) -> None:
        if every < 1:
            raise ValueError(f"every={every!r}: must be a positive integer")
        if batch_size is not None and batch_size < 1:
            raise ValueError(f"batch_size={batch_size!r}: must be a positive integer or None")
        self.loss = loss
        self.optimizer = optimizer
        self.grad_clip = grad_clip
        self.target_updater = target_updater
        self.every = every
        self.batch_size = batch_size
        # a seed batch's step (see batched): the batch, and the loss vmapped over it
        self.seeds: SeedBatch | None = None
        self._batched_loss = None
        self._parameters: Sequence[torch.Tensor] = [
            p for group in optimizer.param_groups for p in group["params"]
        ]

    def batched(self, seeds: SeedBatch) -> LossStep:
        """This step for a seed batch whose stacked tensors its loss and optimiser hold: it takes
        ``[S, B]`` batches, runs the loss under ``seeds.vmap``, clips each seed's gradients on their own
        and returns ``[S]`` outputs. The optimiser must not have stepped yet (its state would be one seed's).
        """
        if self.optimizer.state:
            raise ValueError("LossStep.batched: the optimizer has stepped already, so its state is not stacked")
        step = copy.copy(self)
        step.seeds = seeds
        step._batched_loss = seeds.vmap(self.loss, reads=self.loss)
        return step

    def __call__(self, batch: TensorDictBase) -> TensorDictBase:
        """Runs one step on ``batch`` and returns the loss module's outputs, detached."""
        output = self.loss(batch) if self.seeds is None else self._batched_loss(batch)
        total = sum(value for key, value in output.items() if key.startswith("loss_"))
        if self.seeds is not None:
            # each seed's loss reaches its own slice of the parameters alone
            total = total.sum()
        self.optimizer.zero_grad(set_to_none=True)
        total.backward()
        if self.grad_clip is not None:
            clip = torch.nn.utils.clip_grad_norm_ if self.seeds is None else clip_grad_norm_per_seed
            clip(self._parameters, self.grad_clip)
        self.optimizer.step()
        if self.target_updater is not None:
            self.target_updater.step()
        return output.detach()
