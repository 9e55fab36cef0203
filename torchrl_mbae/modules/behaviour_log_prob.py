"""The behaviour policy's log-probability of the action actually taken, after exploration changed it."""
from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.nn import ProbabilisticTensorDictSequential, TensorDictModuleBase
from tensordict.utils import NestedKey

__all__ = ["BehaviourLogProb"]


class BehaviourLogProb(TensorDictModuleBase):
    """Rewrites ``log_prob_key`` as the actor's log-probability of the action now in the tensordict.

    A probabilistic actor with ``return_log_prob=True`` stores the log-probability of the action it
    *sampled*. When a later module changes some actions (MBAE replaces a fraction of them by a step up
    the value gradient), that stored number belongs to an action that was not taken. PPO's ratio
    ``π_θ(a|s) / π_behaviour(a|s)`` then compares two different actions, and the clipped objective
    is wrong for exactly the samples MBAE chose. Put this module after the exploration modules, in
    the collection policy: ``TensorDictSequential(actor, mbae, BehaviourLogProb(actor))``. It
    evaluates the actor's distribution at the stored observation (with the collection parameters,
    under :func:`torch.no_grad`) and stores ``log π(a|s)`` of the stored action, for every sample;
    for those MBAE left alone it is the sampled action's log-probability again, except where the
    actor's spec clipped the sample into the bounds (``safe=True``): TorchRL stores the log-probability
    of the unclipped sample, and this module that of the clipped action, the one the env received.

    The stored value has no gradient (ClipPPOLoss rejects one that has) and is written under TorchRL's
    key for it: ``"action_log_prob"`` (``ClipPPOLoss``'s ``sample_log_prob`` default when
    :func:`tensordict.nn.composite_lp_aggregate` is ``False``, as it is by default).

    Args:
        actor (ProbabilisticTensorDictSequential): the policy, e.g. a
            :class:`~torchrl.modules.ProbabilisticActor`.

    Keyword Args:
        action_key (NestedKey): Defaults to ``"action"``.
        log_prob_key (NestedKey): Defaults to ``"action_log_prob"``.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.data import Bounded
        >>> from torchrl_mbae.modules import make_gaussian_actor
        >>> actor = make_gaussian_actor(3, Bounded(-1.0, 1.0, (2,)), return_log_prob=True)
        >>> td = actor(TensorDict(observation=torch.randn(4, 3), batch_size=[4]))
        >>> td["action"] = td["action"] + 0.1  # an exploration module moves the actions
        >>> td = BehaviourLogProb(actor)(td)
        >>> expected = actor.get_dist(td.clone()).log_prob(td["action"])
        >>> torch.equal(td["action_log_prob"], expected)
        True
    """

    def __init__(
        self,
        actor: ProbabilisticTensorDictSequential,
        *,
        action_key: NestedKey = "action",
        log_prob_key: NestedKey = "action_log_prob",
    ) -> None:
        if not hasattr(actor, "get_dist"):
            raise TypeError(
                f"BehaviourLogProb needs a probabilistic actor (with get_dist), got {type(actor).__name__}"
            )
        self.in_keys = [key for key in actor.in_keys if key != action_key] + [action_key]
        self.out_keys = [log_prob_key]
        super().__init__()
        self.actor = actor
        self.action_key = action_key
        self.log_prob_key = log_prob_key

    @torch.no_grad()
    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        # the distribution is rebuilt on a copy, so the actor writes nothing else into the batch
        distribution = self.actor.get_dist(tensordict.copy())
        tensordict.set(self.log_prob_key, distribution.log_prob(tensordict.get(self.action_key)))
        return tensordict
