"""Composing the Hydra config from Python, the way ``train.py`` composes it from the command line.

Hydra's own messages for a bad override span several lines; :func:`compose_config` turns each into
one line naming the key, the value and what is allowed (a :class:`ConfigError`).
"""
from __future__ import annotations

import contextlib
import importlib.resources
from collections.abc import Iterator, Sequence
from dataclasses import fields, is_dataclass
from pathlib import Path

from hydra import compose, initialize_config_dir
from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
from hydra.core.global_hydra import GlobalHydra
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.errors import HydraException, MissingConfigException
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import ConfigAttributeError, ConfigKeyError, OmegaConfBaseException, ValidationError

from torchrl_mbae.pipeline.config.checks import ConfigError, validate_config
from torchrl_mbae.pipeline.config.learners import learner_of, learners_with
from torchrl_mbae.pipeline.config.presets import preset_problem
from torchrl_mbae.pipeline.config.renamed import renamed_override
from torchrl_mbae.pipeline.config.resolvers import register_resolvers
from torchrl_mbae.pipeline.config.schema import register_schema, section_schema

__all__ = ["CONFIG_DIR", "compose_config", "check_overrides", "hydra_initialized"]


def _config_dir() -> Path:
    """The repository's conf/ folder, installed as the package data ``torchrl_mbae.conf`` (pyproject.toml)."""
    try:
        return Path(str(importlib.resources.files("torchrl_mbae.conf")))
    except ModuleNotFoundError as error:
        # an editable install made before the configs became package data
        raise ModuleNotFoundError("torchrl_mbae.conf is not installed: reinstall the package (pip install -e .)") from error


CONFIG_DIR = _config_dir()
# what conf/config.yaml reads: the schema it starts from and its resolvers
register_schema()
register_resolvers()

# what a value of each annotated type must be, for a wrong-type message
_TYPE_NAMES = {
    "int": "an integer",
    "float": "a number",
    "bool": "true or false",
    "str": "a string",
    "List[int]": "a list of integers",
    "Optional[int]": "an integer or null",
    "Optional[float]": "a number or null",
    "Optional[str]": "a string or null",
}


def _schema_of(cause: OmegaConfBaseException) -> type | None:
    """The dataclass of the section a key error or a type error is in: the node's own type (a learner's algo
    section), else the schema's."""
    if is_dataclass(cause.object_type):
        return cause.object_type
    *section, _ = cause.full_key.split(".")
    return section_schema(section)


def _unknown_key(cause: ConfigKeyError | ConfigAttributeError) -> ConfigError:
    *section, name = cause.full_key.split(".")
    schema = _schema_of(cause)
    if schema is None:
        # inside a free-form mapping such as env.kwargs
        return ConfigError(f"{cause.full_key} is not set in the config: add it with +{cause.full_key}=...")
    keys = ", ".join(f.name for f in fields(schema))
    learner = learner_of(schema)
    if learner is None:
        where = f"the {'.'.join(section)} section" if section else "the config"
        return ConfigError(f"{cause.full_key} is not a config key: {where} has {keys}")
    others = " and ".join(f"algo={other}" for other in learners_with(name))
    owner = f"a key of {others}, not of" if others else "not a key of"
    return ConfigError(f"{cause.full_key} is {owner} algo={learner}, which has {keys}")


def _causes(error: BaseException | None) -> list[BaseException]:
    causes = []
    while error is not None:
        causes.append(error)
        error = error.__cause__ or error.__context__
    return causes


def _one_line(error: Exception) -> ConfigError:
    """The cause of a failed composition, as one line."""
    causes = _causes(error)
    for cause in causes:
        if isinstance(cause, MissingConfigException) and cause.missing_cfg_file and cause.options is not None:
            group, _, option = cause.missing_cfg_file.rpartition("/")
            return ConfigError(f"{group}={option!r} is invalid: must be one of {', '.join(sorted(cause.options))}")
        if isinstance(cause, (ConfigKeyError, ConfigAttributeError)) and cause.full_key:
            return _unknown_key(cause)
        if isinstance(cause, ValidationError) and cause.full_key:
            name = cause.full_key.rpartition(".")[2]
            schema = _schema_of(cause)
            annotation = next((f.type for f in fields(schema) if f.name == name), None) if schema else None
            expected = _TYPE_NAMES.get(annotation or "", "of the key's type")
            return ConfigError(f"{cause.full_key}={cause.value!r} is invalid: must be {expected}")
    first = causes[0]
    message = first.msg if isinstance(first, OmegaConfBaseException) else str(first)
    return ConfigError(" ".join(line.strip() for line in str(message).splitlines() if line.strip()))


@contextlib.contextmanager
def hydra_initialized() -> Iterator[None]:
    """Hydra initialised on ``conf/`` for the block, unless it is already (under ``train.py``'s ``hydra.main``)."""
    if GlobalHydra.instance().is_initialized():
        yield
        return
    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base=None):
        yield


def _compose(overrides: Sequence[str]) -> DictConfig:
    with hydra_initialized():
        return compose(config_name="config", overrides=list(overrides))


def _preset_for_another_learner(overrides: Sequence[str], error: Exception) -> ConfigError | None:
    """The preset's one line, where a preset file sets an algo key the chosen learner lacks.

    That merge fails before the preset can be checked; composed with a learner that has the key, the
    preset says which learners it is for.
    """
    if not str(error).startswith("In 'preset/"):
        return None
    cause = next((cause for cause in _causes(error) if isinstance(cause, (ConfigKeyError, ConfigAttributeError))), None)
    learner = learner_of(cause.object_type) if cause is not None else None
    if learner is None:
        return None
    others = [override for override in overrides if override.partition("=")[0].lstrip("+~") != "algo"]
    for other in learners_with(cause.full_key.rpartition(".")[2]):
        try:
            cfg = _compose([*others, f"algo={other}"])
        except (HydraException, OmegaConfBaseException):
            continue
        problem = preset_problem(cfg.preset, env=cfg.env.name, algo=learner)
        if problem is not None:
            return ConfigError(problem)
    return None


def compose_config(overrides: Sequence[str] = ()) -> DictConfig:
    """The training config for these command-line style overrides.

    Raises :class:`ConfigError` (one line) for an unknown key or group option, a wrong type, a preset
    composed with another env or learner than it is for (:mod:`.presets`), or a spelling that was
    replaced; ranges and cross-field rules are :func:`validate_config`'s.

    Examples:
        >>> cfg = compose_config(["env=particle", "collector.total_frames=1000"])
        >>> cfg.env.backend, cfg.collector.total_frames, cfg.preset.name
        ('particle', 1000, 'particle10d_reference')
        >>> compose_config(["collector.total_frame=1000"])
        Traceback (most recent call last):
        ...
        torchrl_mbae.pipeline.config.checks.ConfigError: collector.total_frame is not a config key: the collector section has total_frames, frames_per_batch, num_envs, init_random_frames, kind, num_workers
        >>> compose_config(["algo=td3"])
        Traceback (most recent call last):
        ...
        torchrl_mbae.pipeline.config.checks.ConfigError: preset=particle10d_reference is for algo=cacla, not algo=td3: add preset=none for td3's own defaults, or choose algo=cacla
    """
    presets = {path.stem for path in (CONFIG_DIR / "preset").glob("*.yaml")}
    for override in overrides:
        renamed = renamed_override(override, presets=presets)
        if renamed is not None:
            raise ConfigError(renamed)
    try:
        cfg = _compose(overrides)
    except (HydraException, OmegaConfBaseException) as error:
        raise _preset_for_another_learner(overrides, error) or _one_line(error) from None
    # the learner is the algo group's, whose schema the config has (algo.name=<other> is validate_config's error)
    problem = preset_problem(cfg.preset, env=cfg.env.name, algo=learner_of(OmegaConf.get_type(cfg.algo)))
    if problem is not None:
        raise ConfigError(problem)
    return cfg


def check_overrides(overrides: Sequence[str], *, multirun: bool = False) -> None:
    """Composes and validates the config of every job these command-line overrides start.

    With ``multirun``, each sweep (``seed=0,1``, ``mbae=on,off``) is expanded as Hydra's basic sweeper
    expands it, and each job's config is checked, so that a bad value fails before the first job.

    Examples:
        >>> check_overrides(["seed=0,1", "mbae.p=0.5,2"], multirun=True)
        Traceback (most recent call last):
        ...
        torchrl_mbae.pipeline.config.checks.ConfigError: mbae.p=2.0 is invalid: must be a finite number in [0, 1]
    """
    jobs = [list(overrides)]
    if multirun:
        try:
            parsed = OverridesParser.create().parse_overrides(list(overrides))
            jobs = [job for batch in BasicSweeper.split_arguments(parsed, None) for job in batch]
        except HydraException as error:
            raise _one_line(error) from None
    for job in jobs:
        validate_config(compose_config(job))
