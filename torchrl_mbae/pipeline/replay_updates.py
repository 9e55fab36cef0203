"""The replay updates a run owes its collected frames: every due loss step on one shared sample."""
from __future__ import annotations

import time
from collections import defaultdict
from collections.abc import Callable, Mapping

import torch
from tensordict import TensorDictBase
from torch import nn
from torchrl.data import ReplayBuffer

from torchrl_mbae.pipeline.guard import DivergenceGuard
from torchrl_mbae.pipeline.loss_step import LossStep
from torchrl_mbae.pipeline.run_state import RunState

__all__ = ["ReplayUpdates", "mean_outputs"]


def mean_outputs(outputs: list[TensorDictBase], *, num_seeds: int = 1) -> list[dict[str, float]]:
    """Each seed's mean of every scalar entry (one per seed, ``[S]``, for a seed batch) over a list of loss outputs.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> mean_outputs([TensorDict(loss=torch.tensor(1.0)), TensorDict(loss=torch.tensor(3.0))])
        [{'loss': 2.0}]
        >>> mean_outputs([TensorDict(loss=torch.tensor([1.0, 5.0]), batch_size=[2]),
        ...               TensorDict(loss=torch.tensor([3.0, 7.0]), batch_size=[2])], num_seeds=2)
        [{'loss': 2.0}, {'loss': 6.0}]
    """
    stacked = torch.stack([output.select(*output.keys()) for output in outputs])
    means = {key: value.float().mean(0).reshape(-1).tolist() for key, value in stacked.items()
             if value[0].numel() == num_seeds}
    return [{key: values[seed] for key, values in means.items()} for seed in range(num_seeds)]


class ReplayUpdates:
    """Runs the whole updates that ``run.update_credit`` holds, on samples of ``replay_buffer``.

    Update ``u`` runs every step of ``loss_steps`` whose ``every`` divides ``u`` (but the names in
    ``waiting`` while ``pretraining``), all on one sample: its first rows are a uniform sample of
    their own, so each step takes the first ``step.batch_size`` rows (default ``batch_size``). The
    guard checks every loss output, and the parameters on its schedule. ``stop_requested`` ends the
    updates between two of them; what was not run stays owed in the credit (and so in a checkpoint).

    Args:
        loss_steps (mapping of str to LossStep): the steps, by name (their log prefix).
        replay_buffer (ReplayBuffer): where the samples come from.
        guard (DivergenceGuard): checks the losses, and the parameters of ``modules``.

    Keyword Args:
        modules (mapping of str to nn.Module): the modules whose parameters the guard checks.
        batch_size (int): the rows of a step without its own ``batch_size``.
        waiting (tuple of str): the steps that wait while pretraining (the agent's own, while the world
            model pretrains). Defaults to none.
        stop_requested (callable): whether to stop between two updates. Defaults to never.
        num_seeds (int): the seeds of a seed batch, whose steps take ``[S, B]`` samples and return ``[S]``
            outputs. Defaults to 1.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.data import LazyTensorStorage, ReplayBuffer
        >>> from torchrl_mbae.objectives.cacla import CACLALoss
        >>> from torchrl_mbae.modules.actor import make_gaussian_actor
        >>> from torchrl_mbae.modules.value import make_value_network
        >>> from torchrl.data import Bounded
        >>> spec = Bounded(-1.0, 1.0, shape=(2,))
        >>> loss = CACLALoss(make_gaussian_actor(3, spec), make_value_network(3))
        >>> buffer = ReplayBuffer(storage=LazyTensorStorage(64))
        >>> _ = buffer.extend(TensorDict({
        ...     "observation": torch.randn(64, 3), "action": spec.rand((64,)),
        ...     ("next", "observation"): torch.randn(64, 3), ("next", "reward"): torch.randn(64, 1),
        ...     ("next", "done"): torch.zeros(64, 1, dtype=torch.bool),
        ...     ("next", "terminated"): torch.zeros(64, 1, dtype=torch.bool)}, batch_size=[64]))
        >>> updates = ReplayUpdates({"cacla": LossStep(loss, torch.optim.Adam(loss.parameters()))}, buffer,
        ...                         DivergenceGuard(), modules={"cacla": loss}, batch_size=16)
        >>> run = RunState(update_credit=2.5)
        >>> [metrics] = updates(run, pretraining=False)
        >>> run.updates, run.update_credit, "cacla/loss_value" in metrics
        (2, 0.5, True)
    """

    def __init__(
        self,
        loss_steps: Mapping[str, LossStep],
        replay_buffer: ReplayBuffer,
        guard: DivergenceGuard,
        *,
        modules: Mapping[str, nn.Module],
        batch_size: int,
        waiting: tuple[str, ...] = (),
        stop_requested: Callable[[], bool] = lambda: False,
        num_seeds: int = 1,
    ) -> None:
        self.loss_steps = dict(loss_steps)
        self.replay_buffer = replay_buffer
        self.guard = guard
        self.modules = modules
        self.batch_size = batch_size
        self.waiting = waiting
        self.stop_requested = stop_requested
        self.num_seeds = num_seeds

    def __call__(self, run: RunState, *, pretraining: bool) -> list[dict[str, float]]:
        """Runs the owed updates; returns each seed's mean outputs of each step (``"<step>/<key>"``) and the
        update rate."""
        outputs: dict[str, list[TensorDictBase]] = defaultdict(list)
        updates_before, start = run.updates, time.perf_counter()
        while run.update_credit >= 1 and not self.stop_requested():
            due = {
                name: step
                for name, step in self.loss_steps.items()
                if run.updates % step.every == 0 and not (pretraining and name in self.waiting)
            }
            rows = {name: step.batch_size or self.batch_size for name, step in due.items()}
            batch = self.replay_buffer.sample(max(rows.values())) if due else None
            for name, step in due.items():
                # a seed batch's sample is [S, B]: each seed's first rows
                output = step(batch if rows[name] == batch.shape[-1] else batch[..., : rows[name]])
                self.guard.check_losses(name, output, frames=run.frames, updates=run.updates + 1)
                outputs[name].append(output)
            run.updates += 1
            run.update_credit -= 1
            if self.guard.parameters_due(run.updates):
                self.guard.check_parameters(self.modules, frames=run.frames, updates=run.updates)
        seed_metrics = [{} for _ in range(self.num_seeds)]
        for name, step_outputs in outputs.items():
            for metrics, means in zip(seed_metrics, mean_outputs(step_outputs, num_seeds=self.num_seeds)):
                metrics |= {f"{name}/{key}": value for key, value in means.items()}
        if run.updates > updates_before:
            rate = (run.updates - updates_before) / max(time.perf_counter() - start, 1e-9)
            for metrics in seed_metrics:
                metrics["train/updates_per_s"] = rate
        return seed_metrics
