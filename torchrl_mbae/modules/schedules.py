"""The reference code's annealing schedules, shared by the exploration modules."""
from __future__ import annotations

import math

__all__ = ["log_temperature", "inverse_log_temperature"]


def log_temperature(
    frames: int, annealing_num_steps: int, *, exponent: float, minimum: float
) -> float:
    r"""The reference code's temperature ``τ(k) = clamp((1 - log(1 + k / K))^c, τ_min, 1)``.

    ``k`` is the number of frames seen, ``K = annealing_num_steps``, ``c = exponent`` and
    ``τ_min = minimum``. ``τ`` starts at 1, falls as ``k`` grows and stays at ``τ_min`` once
    it reaches it. (The reference code computed it per training round, ``k / K`` being the
    fraction of the rounds done, with ``c`` its ``initial_temperature`` and ``τ_min`` its
    ``min_epsilon``.)

    Edge case: past ``k / K = e - 1`` the base ``1 - log(1 + k / K)`` is negative, where a
    fractional power is undefined; ``τ`` is ``τ_min`` there, as the clamp gives just before.

    Args:
        frames (int): ``k``, frames seen so far (``>= 0``).
        annealing_num_steps (int): ``K`` (``> 0``).

    Keyword Args:
        exponent (float): ``c`` (``> 0``).
        minimum (float): ``τ_min``, in ``[0, 1]``.

    Examples:
        >>> from torchrl_mbae.modules.schedules import log_temperature
        >>> log_temperature(0, 100, exponent=3.0, minimum=0.35)
        1.0
        >>> round(log_temperature(10, 100, exponent=3.0, minimum=0.35), 4)
        0.7405
        >>> log_temperature(10_000, 100, exponent=3.0, minimum=0.35)
        0.35
    """
    base = max(1.0 - math.log1p(frames / annealing_num_steps), 0.0)
    return min(max(base**exponent, minimum), 1.0)


def inverse_log_temperature(
    frames: int, round_frames: int, *, initial: float, minimum: float
) -> float:
    r"""The reference code's temperature without an annealing schedule: ``τ = clamp(c / ln(r + 2), τ_min, 1)``.

    ``r = ⌊k / round_frames⌋`` is the number of whole training rounds done after ``k`` frames,
    ``c = initial`` (the reference code's ``initial_temperature``) and ``τ_min = minimum`` (its
    ``min_epsilon``). This is what a settings file without ``annealing_schedule`` ran, for example
    the paper's CACLA baseline on the particle world (``initial_temperature: 1.25``, rounds of
    10 episodes of 100 steps): ``τ`` is 1 for two rounds and reaches its floor of 0.35 after 34.

    Args:
        frames (int): ``k``, frames seen so far (``>= 0``).
        round_frames (int): frames per round (``> 0``).

    Keyword Args:
        initial (float): ``c`` (``> 0``).
        minimum (float): ``τ_min``, in ``[0, 1]``.

    Examples:
        >>> from torchrl_mbae.modules.schedules import inverse_log_temperature
        >>> inverse_log_temperature(1_999, 1_000, initial=1.25, minimum=0.35)  # round 1: 1.25 / ln 3 > 1
        1.0
        >>> round(inverse_log_temperature(2_000, 1_000, initial=1.25, minimum=0.35), 4)  # 1.25 / ln 4
        0.9017
        >>> inverse_log_temperature(34_000, 1_000, initial=1.25, minimum=0.35)
        0.35
    """
    rounds = frames // round_frames
    return min(max(initial / math.log(rounds + 2), minimum), 1.0)
