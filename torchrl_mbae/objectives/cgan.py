"""The conditional-GAN loss of the stochastic world model (SMBAE)."""
from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDict, TensorDictBase, TensorDictParams
from tensordict.nn import dispatch, TensorDictModuleBase
from tensordict.utils import NestedKey, unravel_key
from torchrl.objectives.common import LossModule

from torchrl_mbae.objectives.world_model import check_reduction, run_with_params, squared_error

__all__ = ["ConditionalGANLoss"]


class ConditionalGANLoss(LossModule):
    r"""Least-squares conditional-GAN loss with an MSE term, in the style of pix2pix.

    With ``ŝ' = G(s, a, η)`` (one generator call per forward) and the real next
    observation ``s'``:

    .. math::

        L_G &= c_{mse} \, \mathrm{MSE}(ŝ', s') + c_{adv} \, \mathbb{E}[(D(s, a, ŝ') - 1)^2] \\
        L_D &= \tfrac{1}{2} \left( \mathbb{E}[(D(s, a, s') - 1)^2]
               + \mathbb{E}[D(s, a, \mathrm{sg}(ŝ'))^2] \right)

    The real target is 1 and the fake target 0. (The reference code used the
    reward as the real target; that was a bug.) The MSE is averaged over the
    observation's dimensions, the scores over their (single) dimension.

    Which term λ weights: docs/design.md states the generator loss as
    ``MSE + λ·adversarial`` with λ ≈ 0.1 (what the reference code amounts to);
    pix2pix writes it as ``adversarial + λ'·MSE``. The two are the same
    objective up to an overall factor when ``λ' = 1/λ``, and Adam is
    insensitive to such a factor. This class exposes both weights,
    ``mse_coeff`` (``c_mse``, default 1) and ``adversarial_coeff`` (``c_adv``,
    default 0.1), which gives that form.

    Gradients are separated so the two losses can go to two optimizers (or be
    summed): ``loss_generator`` reaches only the generator's parameters (the
    discriminator scores ``ŝ'`` with detached parameters) and
    ``loss_discriminator`` only the discriminator's (``ŝ'`` is detached).

    The real next observation is read under ``"next"``, as in every loss of
    this package (``("next", tensor_keys.observation)``). The discriminator
    must read the next observation at that same key; the generated one is put
    there on a copy.

    Args:
        generator (TensorDictModuleBase): e.g. a
            :class:`~torchrl_mbae.modules.ConditionalGANGenerator`; its
            ``out_keys[0]`` is ``ŝ'``.
        discriminator (TensorDictModuleBase): e.g. a
            :class:`~torchrl_mbae.modules.ConditionalGANDiscriminator`; its
            ``out_keys[0]`` is the score.

    Keyword Args:
        mse_coeff (float): ``c_mse``. Defaults to ``1.0``.
        adversarial_coeff (float): ``c_adv``. Defaults to ``0.1``.
        reduction (str): ``"mean"``, ``"sum"`` or ``"none"`` (one value per
            sample) over the batch, for both losses. Defaults to ``"mean"``.
            The diagnostics are always means.

    Returns (from :meth:`forward`):
        a TensorDict with ``"loss_generator"``, ``"loss_discriminator"`` and the
        detached diagnostics ``"generator_mse"`` (``MSE(ŝ', s')``),
        ``"discriminator_real_score"`` (mean ``D(s, a, s')``) and
        ``"discriminator_fake_score"`` (mean ``D(s, a, ŝ')``): its
        ``out_keys``, which :meth:`select_out_keys` can narrow.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl_mbae.modules import (
        ...     ConditionalGANDiscriminator, ConditionalGANGenerator, DenseNetMLP)
        >>> from torchrl_mbae.objectives import ConditionalGANLoss
        >>> generator = ConditionalGANGenerator(DenseNetMLP(4 + 2 + 3, 4), noise_dim=3)
        >>> discriminator = ConditionalGANDiscriminator(DenseNetMLP(4 + 2 + 4, 1))
        >>> loss = ConditionalGANLoss(generator, discriminator)
        >>> data = TensorDict({"observation": torch.randn(8, 4), "action": torch.randn(8, 2),
        ...                    ("next", "observation"): torch.randn(8, 4)}, [8])
        >>> losses = loss(data)
        >>> (losses["loss_generator"] + losses["loss_discriminator"]).backward()
        >>> sorted(losses.keys())  # doctest: +NORMALIZE_WHITESPACE
        ['discriminator_fake_score', 'discriminator_real_score', 'generator_mse',
         'loss_discriminator', 'loss_generator']
    """

    @dataclass
    class _AcceptedKeys:
        """Configurable tensordict keys (set with :meth:`set_keys`).

        Attributes:
            observation (NestedKey): the observation, read under ``"next"``:
                the real next observation is the MSE target and the
                discriminator's next-observation input. Defaults to
                ``"observation"``.
        """

        observation: NestedKey = "observation"

    tensor_keys: _AcceptedKeys
    default_keys = _AcceptedKeys
    out_keys = [
        "loss_generator",
        "loss_discriminator",
        "generator_mse",
        "discriminator_real_score",
        "discriminator_fake_score",
    ]

    generator: TensorDictModuleBase
    generator_params: TensorDictParams
    discriminator: TensorDictModuleBase
    discriminator_params: TensorDictParams

    def __init__(
        self,
        generator: TensorDictModuleBase,
        discriminator: TensorDictModuleBase,
        *,
        mse_coeff: float = 1.0,
        adversarial_coeff: float = 0.1,
        reduction: str = "mean",
    ) -> None:
        for name, value in (("mse_coeff", mse_coeff), ("adversarial_coeff", adversarial_coeff)):
            if value < 0:
                raise ValueError(f"{name} must be >= 0, got {value}.")
        super().__init__()
        self.convert_to_functional(generator, "generator")
        self.convert_to_functional(discriminator, "discriminator")
        self.register_coeff_buffer("mse_coeff", mse_coeff)
        self.register_coeff_buffer("adversarial_coeff", adversarial_coeff)
        self.reduction = check_reduction(reduction)

    @property
    def in_keys(self) -> list[NestedKey]:
        keys = [*self.generator.in_keys, *self.discriminator.in_keys]
        keys.append(unravel_key(("next", self.tensor_keys.observation)))
        return list(dict.fromkeys(keys))

    @dispatch
    def forward(self, tensordict: TensorDictBase) -> TensorDict:
        """The generator and discriminator losses on a batch of transitions."""
        next_observation_key = unravel_key(("next", self.tensor_keys.observation))
        if next_observation_key not in self.discriminator.in_keys:
            raise KeyError(
                f"The discriminator reads {self.discriminator.in_keys}, which does not "
                f"include the next-observation key {next_observation_key!r}; build it "
                "with that key or call set_keys(observation=...)."
            )
        batch_dims = tensordict.batch_dims
        real_next = tensordict.get(next_observation_key)
        fake_next = run_with_params(self.generator, self.generator_params, tensordict)
        real = tensordict.select(*self.discriminator.in_keys)
        fake = real.copy().set(next_observation_key, fake_next)
        fake_detached = real.copy().set(next_observation_key, fake_next.detach())

        real_score = run_with_params(self.discriminator, self.discriminator_params, real)
        fake_score = run_with_params(
            self.discriminator, self.discriminator_params, fake_detached
        )
        generator_score = run_with_params(
            self.discriminator, self.discriminator_params.detach(), fake
        )

        mse = squared_error(fake_next, real_next, batch_dims)
        adversarial = squared_error(generator_score, torch.ones_like(generator_score), batch_dims)
        real_error = squared_error(real_score, torch.ones_like(real_score), batch_dims)
        fake_error = squared_error(fake_score, torch.zeros_like(fake_score), batch_dims)

        def reduce(loss: torch.Tensor) -> torch.Tensor:
            return self._reduce_loss(loss, tensordict)

        def mean(value: torch.Tensor) -> torch.Tensor:
            return self._reduce_loss(value.detach(), tensordict, reduction="mean")

        return TensorDict(
            {
                "loss_generator": reduce(
                    self.mse_coeff * mse + self.adversarial_coeff * adversarial
                ),
                "loss_discriminator": reduce(0.5 * (real_error + fake_error)),
                "generator_mse": mean(mse),
                "discriminator_real_score": mean(real_score.reshape(mse.shape)),
                "discriminator_fake_score": mean(fake_score.reshape(mse.shape)),
            }
        )
