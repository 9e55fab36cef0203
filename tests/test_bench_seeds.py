"""The seed benchmark's instrument: the seconds inside each loss step, by the loss, only inside its block."""
import torch
from tensordict import TensorDict
from torchrl.data import Bounded

from benchmarks.bench_seeds import seconds_in_loss_steps
from torchrl_mbae.modules.actor import make_gaussian_actor
from torchrl_mbae.modules.value import make_value_network
from torchrl_mbae.objectives.cacla import CACLALoss
from torchrl_mbae.pipeline.loss_step import LossStep


def test_each_loss_step_call_is_timed_by_its_loss_and_only_inside_the_block():
    torch.manual_seed(0)
    spec = Bounded(-1.0, 1.0, shape=(2,))
    loss = CACLALoss(make_gaussian_actor(3, spec), make_value_network(3))
    step = LossStep(loss, torch.optim.Adam(loss.parameters(), lr=1e-3))
    batch = TensorDict({
        "observation": torch.randn(8, 3), "action": spec.rand((8,)),
        ("next", "observation"): torch.randn(8, 3), ("next", "reward"): torch.randn(8, 1),
        ("next", "done"): torch.zeros(8, 1, dtype=torch.bool),
        ("next", "terminated"): torch.zeros(8, 1, dtype=torch.bool),
    }, batch_size=[8])
    call = LossStep.__call__
    with seconds_in_loss_steps() as seconds:
        output = step(batch)
        after_one = seconds["CACLALoss"]
        step(batch)
    assert "loss_value" in output.keys() and list(seconds) == ["CACLALoss"]
    assert 0 < after_one < seconds["CACLALoss"]
    # the step is itself again after the block: later calls are not counted
    assert LossStep.__call__ is call
    total = seconds["CACLALoss"]
    step(batch)
    assert seconds["CACLALoss"] == total
