"""The reference code's explore-or-exploit gate: the policy's sample with probability τ, else its mean."""
from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from tensordict.utils import NestedKey
from torchrl.data.tensor_specs import TensorSpec
from torchrl.envs.utils import exploration_type, ExplorationType

from torchrl_mbae.modules.action_spec import ActionSpecMixin
from torchrl_mbae.modules.schedules import TemperatureSchedule

__all__ = ["TemperatureGateModule"]


class TemperatureGateModule(ActionSpecMixin, TensorDictModuleBase):
    r"""Explores with probability ``τ``, the annealed temperature; otherwise takes the policy mean.

    Placed after a stochastic actor that writes its sample under ``action_key`` and its
    mean under ``loc_key`` (e.g. :func:`~torchrl_mbae.modules.make_gaussian_actor`), it
    keeps the sample for each row with probability ``τ`` and replaces it by the mean
    otherwise, as the reference code of MBAE did. ``τ`` is its
    :class:`~torchrl_mbae.modules.schedules.TemperatureSchedule` at the frames passed to
    :meth:`step`: the reference code's ``τ(k) = clamp((1 - log(1 + k / K))^c, τ_min, 1)``
    (``"log"``), or ``clamp(c / ln(⌊k / round_frames⌋ + 2), τ_min, 1)`` (``"inverse_log"``,
    what the reference code ran when a settings file named no schedule, its CACLA
    baseline's). Give the same schedule object to
    :class:`~torchrl_mbae.modules.MBAEExploration` (``schedule="temperature"``), and the two
    follow one ``τ``.

    Every call writes ``tensordict[exploratory_key]``, a bool of shape ``[*batch, 1]``:
    True where the row explores (keeps the sample). It reaches the replay buffer, so a
    loss can train on exploratory rows only, and
    ``MBAEExploration(..., mask_key=exploratory_key)`` can restrict MBAE to them.

    Exploration happens under ``interaction_type()`` ``RANDOM`` or ``None``. Under
    ``DETERMINISTIC``, ``MODE`` and ``MEAN`` the action is left as it is (the actor
    already wrote its mean) and the mask is all False.

    Edge cases:

    * A row that takes the mean gets ``loc`` projected into a bounded spec, so a policy
      whose mean is not squashed (a linear output layer) still acts inside the bounds;
      without a spec, or with an unbounded one, ``loc`` is taken as it is.
    * ``τ = 1`` (``k = 0``, or a schedule with ``minimum=1``) keeps every sample: the module then
      only writes an all-True mask.
    * The batch may have any shape; the action's last dimension is its only event
      dimension. A log-probability written by the actor refers to the sample, also on
      rows that took the mean.

    Keyword Args:
        spec (TensorSpec, optional): the action spec; a
            :class:`~torchrl.data.Bounded` spec bounds the mean on the rows that take it.
            Defaults to ``None``.
        schedule (TemperatureSchedule, optional): ``τ`` as a function of the frames.
            Defaults to ``TemperatureSchedule()`` (``"log"``, ``K = 100_000``, ``c = 3``,
            ``τ_min = 0.25``).
        action_key (NestedKey): Defaults to ``"action"``.
        loc_key (NestedKey): the policy mean. Defaults to ``"loc"``.
        exploratory_key (NestedKey): where the mask is written. Defaults to
            ``"exploratory"``.

    Attributes:
        frames (Tensor): buffer, frames passed to :meth:`step` so far.
        temperature (Tensor): the current ``τ`` (the schedule's buffer).
        last_exploratory_fraction (Tensor): buffer, the share of rows that explored in
            the last exploring call.

        All of them are in the ``state_dict``.

    .. note:: Call :meth:`step` in the training loop, as for
        :class:`~torchrl.modules.AdditiveGaussianModule`.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.data import Bounded
        >>> from torchrl_mbae.modules import TemperatureGateModule, TemperatureSchedule
        >>> gate = TemperatureGateModule(spec=Bounded(-1.0, 1.0, shape=(2,)),
        ...                              schedule=TemperatureSchedule(annealing_num_steps=100, minimum=0.35))
        >>> gate.step(10_000)  # far past K: tau is at its floor
        >>> gate.temperature
        tensor(0.3500)
        >>> _ = torch.manual_seed(0)
        >>> td = TensorDict({"action": torch.full((1000, 2), 0.5), "loc": torch.full((1000, 2), 3.0)},
        ...                 [1000])
        >>> td = gate(td)
        >>> td["exploratory"].shape, td["exploratory"].float().mean()  # about tau
        (torch.Size([1000, 1]), tensor(0.3530))
        >>> sorted(td["action"].unique().tolist())  # the sample, or the mean projected into [-1, 1]
        [0.5, 1.0]
    """

    def __init__(
        self,
        *,
        spec: TensorSpec | None = None,
        schedule: TemperatureSchedule | None = None,
        action_key: NestedKey = "action",
        loc_key: NestedKey = "loc",
        exploratory_key: NestedKey = "exploratory",
    ) -> None:
        if schedule is not None and not isinstance(schedule, TemperatureSchedule):
            raise TypeError(f"schedule must be a TemperatureSchedule, got {type(schedule).__name__}")
        self.action_key = action_key
        self.loc_key = loc_key
        self.exploratory_key = exploratory_key
        self.in_keys = [action_key, loc_key]
        self.out_keys = [action_key, exploratory_key]
        super().__init__()
        self.schedule = TemperatureSchedule() if schedule is None else schedule
        self.register_buffer("frames", torch.zeros((), dtype=torch.long))
        self.register_buffer("last_exploratory_fraction", torch.zeros(()))
        self.schedule.at(0)
        self.spec = spec

    @property
    def temperature(self) -> torch.Tensor:
        """The current ``τ``."""
        return self.schedule.temperature

    def step(self, frames: int = 1) -> None:
        """Advances the temperature schedule by ``frames`` frames.

        Args:
            frames (int, optional): frames since the last call. Defaults to ``1``.
        """
        self.frames.add_(frames)
        self.schedule.at(int(self.frames))

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get(self.action_key)
        batch_shape = action.shape[:-1]
        if exploration_type() not in (ExplorationType.RANDOM, None):
            tensordict.set(
                self.exploratory_key,
                torch.zeros(*batch_shape, 1, dtype=torch.bool, device=action.device),
            )
            return tensordict
        exploratory = (
            torch.rand(*batch_shape, 1, device=action.device) < self.temperature
        )
        loc = self._project(tensordict.get(self.loc_key).to(action.dtype))
        tensordict.set(self.action_key, torch.where(exploratory, action, loc))
        tensordict.set(self.exploratory_key, exploratory)
        self.last_exploratory_fraction.copy_(exploratory.float().mean())
        return tensordict

    def _project(self, loc: torch.Tensor) -> torch.Tensor:
        bounds = self._action_bounds(loc)
        if bounds is None:
            return loc
        low, high = bounds
        return torch.maximum(torch.minimum(loc, high), low)
