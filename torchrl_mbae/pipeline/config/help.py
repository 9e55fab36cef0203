"""``python train.py --help``: every config key with its type, default, allowed values and why, from the schema."""
from __future__ import annotations

import dataclasses
import inspect
import re
from typing import Any

from hydra.core.config_store import ConfigStore

from torchrl_mbae.pipeline.config.schema import TrainConfig

__all__ = ["HELP_NAME", "key_help", "register_help"]

HELP_NAME = "torchrl_mbae"
_FIELD = re.compile(r"^\s+(\w+):\s")
# a value no rule allows: its message says what the rule allows
_NOTHING = object()


def _comments(cls: type) -> dict[str, str]:
    """The ``# ...`` lines above each field of a schema dataclass, joined, by field name. A comment covers the
    fields after it up to the next comment or blank line, as the schema groups them (``action_lr_init`` and
    ``action_lr_end`` share theirs)."""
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


def key_help(cls: type = TrainConfig, prefix: str = "") -> list[str]:
    """One line per config key: ``section.key (type, default D; allowed): why``, sections in schema order.

    Examples:
        >>> next(line for line in key_help() if line.startswith("mbae.p "))
        'mbae.p (float, default 0.25; a finite number in [0, 1]): the probability, per action (of the exploring ones with exploring_only), that MBAE moves it'
        >>> next(line for line in key_help() if line.startswith("mbae.num_samples "))
        'mbae.num_samples (int, default 1; a positive integer): world-model draws the gradient is averaged over'
    """
    lines, comments = [], _comments(cls)
    for field in dataclasses.fields(cls):
        default = _default(field)
        if dataclasses.is_dataclass(default):
            summary = (inspect.getdoc(type(default)) or "").split("\n\n")[0].replace("\n", " ")
            lines.append(f"[{prefix}{field.name}] {summary}".rstrip())
            lines += key_help(type(default), f"{prefix}{field.name}.")
            continue
        rule = field.metadata.get("rule")
        allowed = rule(_NOTHING) if rule is not None else None
        if isinstance(default, str) and "${" in default:
            # an interpolation: shown without its $, which OmegaConf and Hydra's template would both read
            default = "derived " + default.replace("${", "{")
        details = f"{_type_name(field.type)}, default {default!r}"
        if allowed:
            details += f"; {allowed.removeprefix('must be ')}"
        why = comments.get(field.name)
        lines.append(f"{prefix}{field.name} ({details})" + (f": {why}" if why else ""))
    return lines


def register_help() -> None:
    """Stores the help page as Hydra's ``hydra/help`` option ``torchrl_mbae`` (``train.py --help`` selects it)."""
    keys = "\n".join(f"  {line}" if not line.startswith("[") else f"\n{line}" for line in key_help())
    template = (
        "torchrl-mbae: train an agent, `python train.py [group=option ...] [key=value ...]` "
        "(docs/guide.md).\n\n== Config groups ==\n$APP_CONFIG_GROUPS\n== Config keys ==\n"
        "key (type, default; allowed): why\n" + keys + "\n\n== Flags ==\n$FLAGS_HELP"
    )
    ConfigStore.instance().store(group="hydra/help", name=HELP_NAME,
                                 node={"app_name": "torchrl-mbae", "header": "", "footer": "", "template": template})
