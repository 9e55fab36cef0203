"""Action optimisation: MBAE's action step iterated at act time, towards max_a V(f(s, a))."""
from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.data.tensor_specs import Bounded

from torchrl_mbae.modules._checks import check_positive_int
from torchrl_mbae.modules.mbae import MBAEExploration

__all__ = ["ActionOptimization"]


class ActionOptimization(TensorDictModuleBase):
    """Moves every action ``num_iterations`` MBAE steps up ``V(f(s, a))`` (the paper's appendix).

    The appendix of Berseth & van de Panne (2018), "Max over all actions, value iteration", starts
    from the policy's action and repeats ``a ← a + GetActionDelta(a)``: gradient ascent on the value
    of the predicted next state over the action, a maximisation over actions at a single state. This
    module runs that loop with :meth:`MBAEExploration.action_delta` of the MBAE module it is given,
    which defines the step: its world model, value network (and reward model), normalisation, step
    size (``action_lr``, as annealed so far), random length and step scale. After each step the
    action is projected into the MBAE module's spec bounds.

    * With ``normalize="none"`` and ``random_length=False`` on the MBAE module, each iteration is a
      plain gradient-ascent step ``a ← a + action_lr · ∂V(f(s, a))/∂a``, which converges to a local
      maximum for a small enough ``action_lr``.
    * With ``"l2"`` (or ``"std"``) every step has a fixed length, so the iterates end up oscillating
      within about ``action_lr`` of the maximum.

    Unlike :class:`MBAEExploration`, every sample is moved and under every exploration type: the
    module is a way of choosing the action, not a perturbation of it; put it in the policy where it
    should act (e.g. ``TensorDictSequential(actor, ActionOptimization(mbae, num_iterations=10))``).
    A step whose delta or result is non-finite is not taken. The MBAE module's statistics and
    annealing are left untouched.

    Args:
        mbae (MBAEExploration): the module whose action step is iterated.

    Keyword Args:
        num_iterations (int): steps per action. Defaults to ``10``.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from tensordict.nn import TensorDictModule
        >>> from torchrl.data import Unbounded
        >>> from torchrl_mbae.modules import MBAEExploration
        >>> world_model = TensorDictModule(
        ...     lambda s, a: s + a, in_keys=["observation", "action"], out_keys=["next_observation"])
        >>> value = TensorDictModule(
        ...     lambda s: -s.pow(2).sum(-1, keepdim=True), in_keys=["observation"], out_keys=["state_value"])
        >>> mbae = MBAEExploration(world_model, value, spec=Unbounded(shape=(2,)), normalize="none",
        ...                        random_length=False, action_lr_init=0.25)
        >>> optimize = ActionOptimization(mbae, num_iterations=20)
        >>> td = TensorDict({"observation": torch.tensor([[3.0, -1.0]]), "action": torch.zeros(1, 2)}, [1])
        >>> optimize(td)["action"]  # the maximum of -(s + a)^2 is a = -s
        tensor([[-3.0000,  1.0000]])
    """

    def __init__(self, mbae: MBAEExploration, *, num_iterations: int = 10) -> None:
        num_iterations = check_positive_int("num_iterations", num_iterations)
        in_keys = [mbae.observation_key, mbae.action_key]
        if mbae.policy_scale_key is not None:
            in_keys.append(mbae.policy_scale_key)
        self.in_keys = in_keys
        self.out_keys = [mbae.action_key]
        super().__init__()
        self.mbae = mbae
        self.num_iterations = int(num_iterations)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get(self.mbae.action_key)
        num_rows = action.shape[:-1].numel()

        def flat(key) -> torch.Tensor:
            value = tensordict.get(key)
            return value.reshape(num_rows, *value.shape[action.dim() - 1 :]).detach()

        observation = flat(self.mbae.observation_key)
        scale = None if self.mbae.policy_scale_key is None else flat(self.mbae.policy_scale_key)
        current = action.reshape(num_rows, -1).detach()
        low_high = self._bounds(current)
        for _ in range(self.num_iterations):
            candidate = current + self.mbae.action_delta(observation, current, policy_scale=scale)
            if low_high is not None:
                candidate = torch.maximum(torch.minimum(candidate, low_high[1]), low_high[0])
            current = torch.where(candidate.isfinite().all(-1, keepdim=True), candidate, current)
        tensordict.set(self.mbae.action_key, current.reshape(action.shape).to(action.dtype))
        return tensordict

    def _bounds(self, action: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor] | None:
        spec = self.mbae.spec
        action_spec = None if spec is None else spec[self.mbae.action_key]
        if not isinstance(action_spec, Bounded):
            return None
        low, high = (bound.to(action).expand(action.shape) for bound in (action_spec.space.low, action_spec.space.high))
        return low, high
