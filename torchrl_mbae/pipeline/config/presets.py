"""Presets: the learner settings chosen for one env and one learner, by name (``preset=<name>``).

A preset file (``conf/preset/<name>.yaml``) says what it is for in its ``preset`` section: its env and its
learners. Composing it with another env or learner is an error naming the preset and what to choose,
rather than a config that silently takes, or silently loses, settings no one chose for that pair.
"""
from __future__ import annotations

from omegaconf import DictConfig

__all__ = ["preset_problem"]


def preset_problem(preset: DictConfig, *, env: str, algo: str) -> str | None:
    """Why ``preset`` (a config's ``preset`` section) does not go with ``env`` and the learner ``algo``, or ``None``.

    Examples:
        >>> from omegaconf import OmegaConf
        >>> preset = OmegaConf.create({"name": "particle10d_reference", "env": "particle", "algos": ["cacla"]})
        >>> preset_problem(preset, env="particle", algo="td3")
        "preset=particle10d_reference is for algo=cacla, not algo=td3: add preset=none for td3's own defaults, or choose algo=cacla"
        >>> preset_problem(preset, env="particle", algo="cacla") is None
        True
    """
    if preset.env is not None and preset.env != env:
        # only a preset chosen by name meets another env: an env's own preset is its env's
        return (f"preset={preset.name} is for env={preset.env}, not env={env}: leave out env={env}, or the preset "
                f"(env={env}'s own is preset={env}_default)")
    if preset.algos is not None and algo not in preset.algos:
        algos = " or ".join(f"algo={name}" for name in preset.algos)
        return (f"preset={preset.name} is for {algos}, not algo={algo}: add preset=none for {algo}'s own defaults, "
                f"or choose {algos}")
    return None
