"""On-policy updates: epochs of loss steps over the batch just collected, then the batch is dropped."""
from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torchrl.objectives.value import ValueEstimatorBase

from torchrl_mbae.pipeline.loss_step import LossStep

__all__ = ["OnPolicyUpdate"]


class OnPolicyUpdate:
    """``num_epochs`` passes of a loss step over a freshly collected ``[envs, time]`` batch.

    Each epoch first recomputes the advantage with ``advantage`` (e.g. TorchRL's ``GAE``) from the
    current critic, on the whole batch (the estimator needs the time dimension), as TorchRL's sota PPO
    does; then it runs ``step`` on shuffled minibatches of ``minibatch_size`` transitions, or on the
    whole batch at once when ``minibatch_size`` is ``None`` (on-policy CACLA, whose loss computes its
    TD(λ) advantage itself and so needs the ``[envs, time]`` layout).

    Args:
        name (str): the step's name in ``Agent.loss_steps`` (the log prefix; checkpointed there).
        step (LossStep): the optimisation step.

    Keyword Args:
        advantage (ValueEstimatorBase, optional): run on the batch before each epoch. Defaults to ``None``.
        num_epochs (int): passes over the batch. Defaults to ``1``.
        minibatch_size (int, optional): transitions per step; ``None``: the whole batch. Defaults to ``None``.
    """

    def __init__(
        self,
        name: str,
        step: LossStep,
        *,
        advantage: ValueEstimatorBase | None = None,
        num_epochs: int = 1,
        minibatch_size: int | None = None,
    ) -> None:
        self.name = name
        self.step = step
        self.advantage = advantage
        self.num_epochs = num_epochs
        self.minibatch_size = minibatch_size

    def __call__(self, batch: TensorDictBase) -> list[TensorDictBase]:
        """Runs the epochs on ``batch`` (``[envs, time]``) and returns every step's outputs."""
        outputs = []
        for _ in range(self.num_epochs):
            if self.advantage is not None:
                with torch.no_grad():
                    self.advantage(batch)
            if self.minibatch_size is None:
                outputs.append(self.step(batch))
                continue
            flat = batch.reshape(-1)
            for indices in torch.randperm(flat.numel()).split(self.minibatch_size):
                outputs.append(self.step(flat[indices]))
        return outputs
