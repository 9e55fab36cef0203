"""``python train.py --help``: every config key with its type, default, allowed values and why, from the schema."""
from __future__ import annotations

import dataclasses
import inspect
import re
from pathlib import Path
from typing import Any

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING

from torchrl_mbae.pipeline.config.learners import ALGO_SCHEMAS, AlgoConfig
from torchrl_mbae.pipeline.config.schema import TrainConfig

__all__ = ["HELP_NAME", "key_help", "register_help"]

HELP_NAME = "torchrl_mbae"
_FIELD = re.compile(r"^\s+(\w+):\s")
# a value no rule allows: its message says what the rule allows
_NOTHING = object()


def _comments(cls: type) -> dict[str, str]:
    """The ``# ...`` lines above each field of a schema dataclass and of the dataclasses it extends, joined, by
    field name. A comment covers the fields after it up to the next comment or blank line, as the schema groups
    them (``action_lr_init`` and ``action_lr_end`` share theirs); a subclass's comment wins."""
    comments = {}
    for klass in reversed(cls.__mro__):
        if dataclasses.is_dataclass(klass):
            comments.update({name: why for name, why in _own_comments(klass).items() if why})
    return comments


def _own_comments(cls: type) -> dict[str, str]:
    comments, pending, current = {}, [], ""
    for line in inspect.getsource(cls).splitlines():
        stripped = line.strip()
        if stripped.startswith("#"):
            pending.append(stripped.lstrip("# ").strip())
            continue
        match = _FIELD.match(line)
        if match:
            current = " ".join(pending) if pending else current
            comments[match[1]] = current
        elif not stripped:
            current = ""
        pending = []
    return comments


def _type_name(annotation: Any) -> str:
    return (annotation if isinstance(annotation, str) else getattr(annotation, "__name__", str(annotation))).replace(
        "typing.", "")


def _default(field: dataclasses.Field) -> Any:
    if field.default_factory is not dataclasses.MISSING:
        return field.default_factory()
    return None if field.default is dataclasses.MISSING else field.default


def _summary(cls: type) -> str:
    return (inspect.getdoc(cls) or "").split("\n\n")[0].replace("\n", " ")


def key_help(cls: type = TrainConfig, prefix: str = "", *, skip: tuple[str, ...] = ()) -> list[str]:
    """One line per config key: ``section.key (type, default D; allowed): why``, sections in schema order.

    The algo section lists the keys every learner has, then each learner's own (``[algo=td3]``), with that
    learner's defaults; ``skip`` leaves out fields (the ones listed already).

    Examples:
        >>> next(line for line in key_help() if line.startswith("mbae.p "))
        'mbae.p (float, default 0.25; a finite number in [0, 1]): the probability, per action (of the exploring ones with mbae.gated), that MBAE moves it'
        >>> lines = key_help()
        >>> lines[lines.index("[algo=td3] TD3 with TorchRL's TD3Loss; TorchRL's sota-implementations/td3/config.yaml.") + 1]
        "algo.std (float, default 0.1; a finite positive number): AdditiveGaussianModule's std, absolute (td3/utils.py's 0.1; the action bounds here are [-1, 1])"
    """
    lines, comments = [], _comments(cls)
    for field in dataclasses.fields(cls):
        if field.name in skip:
            continue
        default = _default(field)
        if dataclasses.is_dataclass(default):
            lines.append(f"[{prefix}{field.name}] {_summary(type(default))}".rstrip())
            lines += key_help(type(default), f"{prefix}{field.name}.")
            if isinstance(default, AlgoConfig):
                lines += _learner_help(f"{prefix}{field.name}.")
            continue
        rule = field.metadata.get("rule")
        allowed = rule(_NOTHING) if rule is not None else None
        if isinstance(default, str) and "${" in default:
            # an interpolation: shown without its $, which OmegaConf and Hydra's template would both read
            default = "derived " + default.replace("${", "{")
        # a key with no default (OmegaConf's ???) is set by a config group: the env's name, the learner's
        details = f"{_type_name(field.type)}, " + ("set by its group" if default == MISSING else f"default {default!r}")
        if allowed:
            details += f"; {allowed.removeprefix('must be ')}"
        why = comments.get(field.name)
        lines.append(f"{prefix}{field.name} ({details})" + (f": {why}" if why else ""))
    return lines


def _learner_help(prefix: str) -> list[str]:
    """Each learner's own algo keys, and the shared ones whose default is the learner's own; its name is its
    heading's."""
    shared = {field.name: _default(field) for field in dataclasses.fields(AlgoConfig)}
    lines = []
    for learner, schema in ALGO_SCHEMAS.items():
        same = tuple(field.name for field in dataclasses.fields(schema)
                     if field.name == "name" or field.name in shared and _default(field) == shared[field.name])
        lines.append(f"[{prefix.rstrip('.')}={learner}] {_summary(schema)}")
        lines += key_help(schema, prefix, skip=same)
    return lines


def group_help(config_dir: Path) -> list[str]:
    """``<group>: <option>, ...`` for each config group a user chooses from (the folders of ``config_dir``;
    Hydra's own listing also shows the per-learner schemas, which ``algo=`` selects).

    Examples:
        >>> from torchrl_mbae.pipeline.config import CONFIG_DIR
        >>> [line for line in group_help(CONFIG_DIR) if line.startswith(("algo", "mbae"))]
        ['algo: cacla, cacla_on_policy, ppo, sac, td3', 'mbae: off, on']
    """
    return [f"{folder.name}: {', '.join(sorted(path.stem for path in folder.glob('*.yaml')))}"
            for folder in sorted(config_dir.iterdir()) if folder.is_dir() and any(folder.glob("*.yaml"))]


def register_help(config_dir: Path) -> None:
    """Stores the help page as Hydra's ``hydra/help`` option ``torchrl_mbae`` (``train.py --help`` selects it)."""
    keys = "\n".join(f"  {line}" if not line.startswith("[") else f"\n{line}" for line in key_help())
    groups = "\n".join(group_help(config_dir))
    template = (
        "torchrl-mbae: train an agent, `python train.py [group=option ...] [key=value ...]` "
        "(docs/guide.md).\n\n== Config groups ==\n" + groups + "\n\n== Config keys ==\n"
        "key (type, default; allowed): why\n" + keys + "\n\n== Flags ==\n$FLAGS_HELP"
    )
    ConfigStore.instance().store(group="hydra/help", name=HELP_NAME,
                                 node={"app_name": "torchrl-mbae", "header": "", "footer": "", "template": template})
