"""Where each value of a composed config comes from: ``python train.py --explain [overrides]``.

Hydra merges, in order, the schema, the primary config, each group's file and the command line's values;
the last to set a key gives its value. :func:`value_sources` replays that order on Hydra's defaults list
and records, per key, the file (or the dataclass, or the command line) that set it last.
"""
from __future__ import annotations

import inspect
import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from hydra.core.global_hydra import GlobalHydra
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf

import torchrl_mbae
from torchrl_mbae.pipeline.config.compose import compose_config, hydra_initialized

__all__ = ["value_sources", "explain_config"]

COMMAND_LINE = "command line"


def _leaves(node: Any, prefix: str = "") -> dict[str, Any]:
    """The dotted keys of a plain nested mapping's leaves (an empty mapping is a leaf)."""
    if not isinstance(node, Mapping) or not node:
        return {prefix.rstrip("."): node}
    leaves = {}
    for key, value in node.items():
        leaves.update(_leaves(value, f"{prefix}{key}."))
    return leaves


def _describe(config_path: str, node: DictConfig, key: str) -> str:
    """A yaml file by its path in ``conf/``; a dataclass stored in Hydra's ConfigStore (the schema, a learner's
    algo section) by its module and the section's class that declares ``key``."""
    parent = key.rpartition(".")[0]
    schema = OmegaConf.get_type(OmegaConf.select(node, parent) if parent else node)
    if schema in (None, dict):
        return f"conf/{config_path}.yaml"
    module = Path(inspect.getsourcefile(schema)).relative_to(Path(torchrl_mbae.__file__).parents[1])
    return f"{module.as_posix()} ({schema.__name__})"


def value_sources(overrides: Sequence[str] = ()) -> dict[str, str]:
    """Each dotted key these command-line style overrides set, and what set it last: a ``conf/`` file, a schema
    dataclass or the command line. A key under a mapping a file set whole (``env.kwargs``) is that file's.

    Examples:
        >>> sources = value_sources(["mbae.p=0.5"])
        >>> sources["algo.gamma"], sources["env.n_dims"], sources["mbae.p"]
        ('conf/preset/particle10d_reference.yaml', 'conf/env/particle.yaml', 'command line')
        >>> sources["collector.total_frames"], sources["algo.std"]
        ('torchrl_mbae/pipeline/config/schema.py (CollectorConfig)', 'conf/preset/particle10d_reference.yaml')
    """
    with hydra_initialized():
        loader = GlobalHydra.instance().config_loader()
        defaults = loader.compute_defaults_list("config", list(overrides), RunMode.RUN)
        config_sources = loader.get_sources()
        sources = {}
        for default in defaults.defaults:
            if default.config_path.startswith("hydra/"):
                continue
            source = next(source for source in config_sources if source.is_config(default.config_path))
            node = source.load_config(default.config_path).config
            values = {key: value for key, value in OmegaConf.to_container(node).items() if key not in ("defaults", "hydra")}
            prefix = f"{default.package}." if default.package else ""
            sources.update({f"{prefix}{key}": _describe(default.config_path, node, key) for key in _leaves(values)})
    for override in defaults.config_overrides:
        sources[override.key_or_group] = COMMAND_LINE
    return sources


def _source(key: str, sources: Mapping[str, str]) -> str:
    while key not in sources and "." in key:
        key = key.rpartition(".")[0]
    return sources.get(key, "?")


def _shown(value: Any) -> str:
    return value if isinstance(value, str) else json.dumps(value)


def explain_config(overrides: Sequence[str] = ()) -> list[str]:
    """The config these overrides compose, one ``key: value  # where it comes from`` line a key, after a line of
    the group choices; an interpolated value also shows what it reads.

    Examples:
        >>> lines = explain_config(["env=membrane_target"])
        >>> lines[0]
        '# algo=cacla env=membrane_target logger=csv mbae=on preset=membrane_target_default world_model=gan'
        >>> next(line for line in lines if line.startswith("env.max_episode_steps:"))
        'env.max_episode_steps: 256  # conf/env/membrane_target.yaml'
        >>> next(line for line in lines if line.startswith("dyna.lr:"))
        'dyna.lr: 0.001  # torchrl_mbae/pipeline/config/schema.py (DynaConfig), ${optim.value_lr}'
    """
    cfg = compose_config(overrides)
    sources = value_sources(overrides)
    with hydra_initialized():
        choices = GlobalHydra.instance().config_loader().compute_defaults_list(
            "config", list(overrides), RunMode.RUN).overrides.known_choices
    groups = " ".join(f"{group}={choice}" for group, choice in sorted(choices.items())
                      if choice is not None and not group.startswith("hydra") and "@" not in group)
    raw = _leaves(OmegaConf.to_container(cfg))
    lines = [f"# {groups}"]
    for key, value in _leaves(OmegaConf.to_container(cfg, resolve=True)).items():
        where = _source(key, sources)
        if isinstance(raw[key], str) and "${" in raw[key]:
            where += f", {raw[key]}"
        lines.append(f"{key}: {_shown(value)}  # {where}")
    return lines
