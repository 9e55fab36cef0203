"""Validation of the composed Hydra config, before any work is done."""
from __future__ import annotations

from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

__all__ = ["ConfigError", "validate_config", "validate_group_choices", "checkpoint_path"]

ENV_BACKENDS = ("particle", "gym", "dmc")
ALGOS = ("cacla",)
WEIGHTINGS = ("none", "td", "var")
TARGET_UPDATES = ("hard", "soft")
LOSS_FUNCTIONS = ("l2", "l1", "smooth_l1")
LOGGERS = ("csv", "tensorboard", "wandb")
ACTIVATIONS = ("relu", "tanh", "elu", "leaky_relu")
CHECKPOINT_NAME = "last.pt"


class ConfigError(ValueError):
    """A configuration value that cannot work. The message is one line: the key, the value, what is allowed."""


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _positive_int(value: Any) -> str | None:
    return None if _is_int(value) and value > 0 else "must be a positive integer"


def _non_negative_int(value: Any) -> str | None:
    return None if _is_int(value) and value >= 0 else "must be a non-negative integer"


def _positive_number(value: Any) -> str | None:
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and value > 0
    return None if ok else "must be a positive number"


def _non_negative_number(value: Any) -> str | None:
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and value >= 0
    return None if ok else "must be a non-negative number"


def _boolean(value: Any) -> str | None:
    return None if isinstance(value, bool) else "must be true or false"


def _in_unit_interval(value: Any) -> str | None:
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and 0 <= value <= 1
    return None if ok else "must be a number in [0, 1]"


def _one_of(allowed: Iterable[str]) -> Callable[[Any], str | None]:
    allowed = tuple(allowed)
    return lambda value: None if value in allowed else f"must be one of {', '.join(allowed)}"


def _optional(check: Callable[[Any], str | None]) -> Callable[[Any], str | None]:
    return lambda value: None if value is None else check(value)


def _positive_int_list(value: Any) -> str | None:
    ok = OmegaConf.is_list(value) and len(value) > 0 and all(_is_int(v) and v > 0 for v in value)
    return None if ok else "must be a non-empty list of positive integers"


_CHECKS: tuple[tuple[str, Callable[[Any], str | None]], ...] = (
    ("seed", _non_negative_int),
    ("num_threads", _positive_int),
    ("env.name", lambda v: None if isinstance(v, str) and v else "must be a non-empty string"),
    ("env.backend", _one_of(ENV_BACKENDS)),
    ("env.max_episode_steps", _positive_int),
    ("env.obs_norm", _boolean),
    ("env.obs_norm_init_steps", _positive_int),
    ("collector.total_frames", _positive_int),
    ("collector.frames_per_batch", _positive_int),
    ("collector.num_envs", _positive_int),
    ("collector.init_random_frames", _non_negative_int),
    ("replay_buffer.size", _positive_int),
    ("replay_buffer.batch_size", _positive_int),
    ("optim.utd_ratio", _non_negative_number),
    ("replay_buffer.transition_log", _boolean),
    ("optim.actor_lr", _positive_number),
    ("optim.value_lr", _positive_number),
    ("optim.weight_decay", _non_negative_number),
    ("optim.grad_clip", _optional(_positive_number)),
    ("network.actor_hidden", _positive_int_list),
    ("network.value_hidden", _positive_int_list),
    ("network.activation", _one_of(ACTIVATIONS)),
    ("algo.name", _one_of(ALGOS)),
    ("algo.gamma", _in_unit_interval),
    ("algo.std", _positive_number),
    ("algo.weighting", _one_of(WEIGHTINGS)),
    ("algo.loss_function", _one_of(LOSS_FUNCTIONS)),
    ("algo.target_update", _one_of(TARGET_UPDATES)),
    ("algo.target_update_interval", _positive_int),
    ("algo.tau", _in_unit_interval),
    ("eval.every_frames", _non_negative_int),
    ("eval.episodes", _positive_int),
    ("eval.num_envs", _positive_int),
    ("checkpoint.every_frames", _non_negative_int),
    ("logger.backend", _one_of(LOGGERS)),
)


# checked only with mbae=on, the only time these sections are read
_MBAE_CHECKS: tuple[tuple[str, Callable[[Any], str | None]], ...] = (
    ("mbae.p", _in_unit_interval),
    ("mbae.action_lr_init", _non_negative_number),
    ("mbae.action_lr_end", _non_negative_number),
    ("mbae.annealing_num_steps", _optional(_positive_int)),
    ("mbae.schedule", _one_of(("linear", "temperature"))),
    ("mbae.temperature_exponent", _positive_number),
    ("mbae.temperature_min", _in_unit_interval),
    ("mbae.normalize", _one_of(("std", "l2", "none"))),
    ("mbae.random_length", _boolean),
    ("mbae.num_samples", _positive_int),
    ("mbae.start_from", _one_of(("sample", "mean"))),
    ("mbae.step_scale", _one_of(("policy_std", "range"))),
    ("mbae.use_reward_model", _boolean),
    ("mbae.value_use_target", _boolean),
    ("world_model.type", _one_of(("gan", "mse"))),
    ("world_model.hidden", _positive_int_list),
    ("world_model.dropout", lambda v: None if isinstance(v, (int, float)) and 0 <= v < 1 else "must be in [0, 1)"),
    ("world_model.lr", _positive_number),
    ("world_model.every", _positive_int),
    ("world_model.pretrain_frames", _non_negative_int),
    ("world_model.reward_hidden", _positive_int_list),
    ("world_model.reward_lr", _positive_number),
    ("dyna.every", _non_negative_int),
)
_GAN_CHECKS: tuple[tuple[str, Callable[[Any], str | None]], ...] = (
    ("world_model.noise_dim", _positive_int),
    ("world_model.discriminator_hidden", _positive_int_list),
    ("world_model.discriminator_lr", _positive_number),
    ("world_model.mse_coeff", _non_negative_number),
    ("world_model.adversarial_coeff", _non_negative_number),
)


def _fail(key: str, value: Any, reason: str) -> ConfigError:
    return ConfigError(f"{key}={value!r} is invalid: {reason}")


def validate_group_choices(overrides: Iterable[str], config_dir: str | Path) -> None:
    """Checks ``group=option`` overrides against the files in ``config_dir/<group>/``.

    Hydra's own message for a missing option spans several lines; this one names the override and
    the options in one.

    Examples:
        >>> from torchrl_mbae.pipeline.compose import CONFIG_DIR
        >>> validate_group_choices(["env=partcle"], CONFIG_DIR)
        Traceback (most recent call last):
        ...
        torchrl_mbae.pipeline.config.ConfigError: env='partcle' is invalid: must be one of ...
    """
    config_dir = Path(config_dir)
    for override in overrides:
        key, sep, value = override.lstrip("+~").partition("=")
        group = config_dir / key
        if not sep or "." in key or not group.is_dir():
            continue
        options = sorted(path.stem for path in group.glob("*.yaml"))
        if value.strip("'\"") not in options:
            raise _fail(key, value, f"must be one of {', '.join(options)}")


def checkpoint_path(path: str | Path) -> Path:
    """The checkpoint file a ``resume``/``init_from`` value points to: a file, or a run directory."""
    path = Path(path).expanduser()
    if path.is_dir():
        path = path / "checkpoints" / CHECKPOINT_NAME
    return path


def validate_config(cfg: DictConfig) -> None:
    """Checks every value the pipeline reads; raises :class:`ConfigError` on the first bad one.

    Examples:
        >>> from omegaconf import OmegaConf
        >>> from torchrl_mbae.pipeline.compose import compose_config
        >>> cfg = compose_config(["collector.total_frames=-5"])
        >>> validate_config(cfg)
        Traceback (most recent call last):
        ...
        torchrl_mbae.pipeline.config.ConfigError: collector.total_frames=-5 is invalid: must be a positive integer
    """
    checks = list(_CHECKS)
    if OmegaConf.select(cfg, "mbae.enabled", default=False):
        checks += _MBAE_CHECKS
        if OmegaConf.select(cfg, "world_model.type") == "gan":
            checks += _GAN_CHECKS
    for key, check in checks:
        value = OmegaConf.select(cfg, key, default="<missing>")
        if value == "<missing>":
            raise ConfigError(f"{key} is missing from the config")
        reason = check(value)
        if reason is not None:
            raise _fail(key, value, reason)
    if cfg.env.backend == "gym" and not cfg.env.get("id"):
        raise ConfigError(f"env.id is missing: env.backend=gym needs a gymnasium id (env {cfg.env.name!r})")
    if cfg.env.backend == "dmc" and not (cfg.env.get("domain") and cfg.env.get("task")):
        raise ConfigError(f"env.domain and env.task are needed by env.backend=dmc (env {cfg.env.name!r})")
    collector = cfg.collector
    if collector.frames_per_batch % collector.num_envs:
        raise _fail(
            "collector.frames_per_batch",
            collector.frames_per_batch,
            f"must be a multiple of collector.num_envs={collector.num_envs}",
        )
    if cfg.replay_buffer.batch_size > cfg.replay_buffer.size:
        raise _fail(
            "replay_buffer.batch_size",
            cfg.replay_buffer.batch_size,
            f"must not exceed replay_buffer.size={cfg.replay_buffer.size}",
        )
    if cfg.eval.num_envs > cfg.eval.episodes:
        raise _fail("eval.num_envs", cfg.eval.num_envs, f"must not exceed eval.episodes={cfg.eval.episodes}")
    for key in ("resume", "init_from"):
        value = cfg.get(key)
        if value is None:
            continue
        if not Path(value).expanduser().exists():
            raise _fail(key, value, "no such file or directory")
        if not checkpoint_path(value).is_file():
            raise _fail(key, value, f"no checkpoint at {checkpoint_path(value)}")
    if cfg.get("resume") is not None and cfg.get("init_from") is not None:
        raise ConfigError("resume and init_from are exclusive: resume restores everything, init_from only the modules")
    if cfg.logger.backend != "csv":
        _require_package(cfg.logger.backend, f"logger.backend={cfg.logger.backend}")


def _require_package(name: str, what: str) -> None:
    import importlib.util

    if importlib.util.find_spec(name) is None:
        raise ConfigError(f"{what} needs the {name} package: pip install 'torchrl-mbae[{name}]'")
