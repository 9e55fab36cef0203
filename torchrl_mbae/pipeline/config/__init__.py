"""The training config: its schema, its checks and its composition, importing nothing heavier than Hydra.

- :mod:`.schema`: one dataclass per section, with each key's default, why and rule (:mod:`.rules`);
  :mod:`.learners`, the algo section's, one per learner. The allowed choices are
  :mod:`torchrl_mbae.choices`'s.
- :mod:`.checks`: :func:`validate_config`, each value against its rule and what a schema cannot say
  (rules between keys, paths, packages); :mod:`.preflight`, the machine a config names (its device,
  its serial port).
- :mod:`.compose`: :func:`compose_config`, the Hydra config of command-line style overrides, each bad one
  a one-line :class:`ConfigError`; :mod:`.presets`, what a preset is for; :mod:`.resolvers`, the
  resolvers ``conf/`` uses.
- :mod:`.sources`: where each value comes from (``python train.py --explain``); :mod:`.help`,
  ``python train.py --help``.

Examples:
    >>> from torchrl_mbae.pipeline.config import compose_config, validate_config
    >>> cfg = compose_config(["env=membrane_target", "mbae.p=0.25"])
    >>> validate_config(cfg)
    >>> cfg.env.id, cfg.mbae.p
    ('MembraneTarget-v0', 0.25)
"""
from torchrl_mbae.pipeline.config.checks import (
    CHECKPOINT_NAME,
    ConfigError,
    batch_seed_offset,
    checkpoint_path,
    known_not_to_learn,
    robot_port,
    seed_dirs,
    validate_config,
)
from torchrl_mbae.pipeline.config.compose import CONFIG_DIR, check_overrides, compose_config
from torchrl_mbae.pipeline.config.schema import TrainConfig

__all__ = [
    "CHECKPOINT_NAME",
    "CONFIG_DIR",
    "ConfigError",
    "batch_seed_offset",
    "TrainConfig",
    "check_overrides",
    "checkpoint_path",
    "compose_config",
    "known_not_to_learn",
    "robot_port",
    "seed_dirs",
    "validate_config",
]
