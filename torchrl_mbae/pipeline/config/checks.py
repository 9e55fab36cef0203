"""Validation of the composed config, before any work is done.

:func:`check_schema` holds each value to its field's rule in the schema (:mod:`.schema`: a range, the
choices); :func:`validate_config` adds what a schema cannot say: rules between keys, paths that must
exist, optional packages.
"""
from __future__ import annotations

import importlib.util
from dataclasses import fields
from pathlib import Path

from omegaconf import DictConfig, ListConfig, OmegaConf

from torchrl_mbae.pipeline.config.learners import learner_of
from torchrl_mbae.pipeline.config.preflight import EMULATOR_PORT, available_memory, env_kwargs_problem, ray_available
from torchrl_mbae.pipeline.config.rules import Rule
from torchrl_mbae.pipeline.config.schema import TrainConfig, section_schema

__all__ = [
    "ConfigError", "check_schema", "validate_config", "checkpoint_path", "batch_seed_offset", "seed_dirs", "robot_port",
    "known_not_to_learn", "CHECKPOINT_NAME",
]

CHECKPOINT_NAME = "last.pt"
_FLOAT32_MAX = 3.4028234663852886e38
# the largest seed whose eval seed (seed + 10000) numpy still takes
_MAX_SEED = 2**32 - 1 - 10_000
# a replay row holds at least an observation, a next observation, an action, a reward and flags in
# float32: 64 bytes for the smallest env here (the 2-D particle world)
_MIN_ROW_BYTES = 64


class ConfigError(ValueError):
    """A configuration value that cannot work. The message is one line: the key, the value, what is allowed."""


def _fail(key: str, value, reason: str) -> ConfigError:
    return ConfigError(f"{key}={value!r} is invalid: {reason}")


def checkpoint_path(path: str | Path) -> Path:
    """The checkpoint file a ``resume``/``init_from`` value points to: a file, a run directory, or a seed's
    folder ``seed_<k>`` in a seed batch's run directory (then the batch's checkpoint, which holds every seed)."""
    path = Path(path).expanduser()
    if path.is_dir():
        path = path.parent if batch_seed_offset(path) is not None else path
        path = path / "checkpoints" / CHECKPOINT_NAME
    return path


def seed_dirs(run_dir: str | Path, num_seeds: int) -> list[Path]:
    """Each seed's own folder of a run: the run directory itself for one seed, ``<run_dir>/seed_<k>`` in a batch.

    Examples:
        >>> [path.name for path in seed_dirs("run", 1)], [path.name for path in seed_dirs("run", 2)]
        (['run'], ['seed_0', 'seed_1'])
    """
    run_dir = Path(run_dir)
    return [run_dir] if num_seeds == 1 else [run_dir / f"seed_{offset}" for offset in range(num_seeds)]


def batch_seed_offset(path: str | Path) -> int | None:
    """``k`` when ``path`` is seed ``k``'s folder of a seed batch (``<batch run>/seed_<k>``, with no checkpoint of
    its own and the batch's beside it), else ``None``.

    Examples:
        >>> import pathlib, tempfile
        >>> batch = pathlib.Path(tempfile.mkdtemp())
        >>> (batch / "checkpoints").mkdir(); (batch / "seed_2").mkdir()
        >>> _ = (batch / "checkpoints" / CHECKPOINT_NAME).write_bytes(b"")
        >>> batch_seed_offset(batch / "seed_2"), batch_seed_offset(batch)
        (2, None)
    """
    path = Path(path).expanduser()
    name, number = path.name.partition("_")[::2]
    if name != "seed" or not number.isdigit() or (path / "checkpoints" / CHECKPOINT_NAME).exists():
        return None
    return int(number) if (path.parent / "checkpoints" / CHECKPOINT_NAME).is_file() else None


def check_schema(cfg: DictConfig, schema: type = TrainConfig, *, prefix: str = "") -> str | None:
    """The first violation of ``schema`` in ``cfg`` as one line, or ``None``.

    It reports keys the schema does not have (``+foo=1`` adds them past OmegaConf), missing values,
    and values outside their field's rule (an interpolation is checked at its source); OmegaConf has
    checked the types already.

    Examples:
        >>> from torchrl_mbae.pipeline.config import compose_config
        >>> cfg = compose_config()
        >>> check_schema(cfg) is None
        True
        >>> cfg.optim.actor_lr = float("nan")
        >>> check_schema(cfg)
        'optim.actor_lr=nan is invalid: must be a finite positive number'
    """
    names = [schema_field.name for schema_field in fields(schema)]
    for name in cfg.keys():
        if name not in names:
            where = f"the {prefix.rstrip('.')} section" if prefix else "the config"
            return f"{prefix}{name} is not a config key: {where} has {', '.join(names)}"
    for schema_field in fields(schema):
        path = f"{prefix}{schema_field.name}"
        if OmegaConf.is_missing(cfg, schema_field.name):
            return f"{path} is missing: set it (e.g. {path}=...) or choose a config group that does"
        section = section_schema([schema_field.name], schema)
        if section is not None:
            # a learner's algo section is its own subclass of the field's (learners.py)
            node_type = OmegaConf.get_type(cfg[schema_field.name])
            section = node_type if isinstance(node_type, type) and issubclass(node_type, section) else section
            problem = check_schema(cfg[schema_field.name], section, prefix=f"{path}.")
            if problem is not None:
                return problem
            continue
        rule: Rule | None = schema_field.metadata.get("rule")
        # an interpolation (dyna.lr: ${optim.value_lr}) is checked where its value is set
        if rule is None or OmegaConf.is_interpolation(cfg, schema_field.name):
            continue
        value = cfg[schema_field.name]
        if value is None and schema_field.metadata.get("optional"):
            continue
        reason = rule(value)
        if reason is not None:
            shown = OmegaConf.to_container(value) if isinstance(value, ListConfig) else value
            return f"{path}={shown!r} is invalid: {reason}"
    return None


def validate_config(cfg: DictConfig) -> None:
    """Checks every value the pipeline reads; raises :class:`ConfigError` on the first bad one.

    Examples:
        >>> from torchrl_mbae.pipeline.config import compose_config
        >>> validate_config(compose_config(["collector.total_frames=-5"]))
        Traceback (most recent call last):
        ...
        torchrl_mbae.pipeline.config.checks.ConfigError: collector.total_frames=-5 is invalid: must be a positive integer
        >>> validate_config(compose_config(["eval.episodes=4", "eval.num_envs=8"]))
        Traceback (most recent call last):
        ...
        torchrl_mbae.pipeline.config.checks.ConfigError: eval.num_envs=8 is invalid: must not exceed eval.episodes=4
    """
    problem = check_schema(cfg)
    if problem is not None:
        raise ConfigError(problem)
    env = cfg.env
    if env.backend == "gym" and not env.id:
        raise ConfigError(f"env.id is missing: env.backend=gym needs a gymnasium id (env {env.name!r})")
    if env.backend == "dmc" and not (env.domain and env.task):
        raise ConfigError(f"env.domain and env.task are needed by env.backend=dmc (env {env.name!r})")
    learner = learner_of(OmegaConf.get_type(cfg.algo))
    if learner is not None and cfg.algo.name != learner:
        raise _fail("algo.name", cfg.algo.name, f"algo={learner} chose the learner: choose it with algo={cfg.algo.name}")
    # the CACLA keys, of the learners that have them
    if cfg.algo.get("normalize_advantage") and cfg.algo.weighting != "td":
        raise _fail("algo.normalize_advantage", True, f"needs algo.weighting='td', not {cfg.algo.weighting!r}")
    # the bool "exploratory" entry these read is written by the exploration gate
    needs_gate = (("algo.actor_exploratory_only", cfg.algo.get("actor_exploratory_only", False)),
             ("mbae.gated", cfg.mbae.gated))
    for name, value in needs_gate:
        if value and cfg.exploration.gate != "temperature":
            raise _fail(name, True, f"needs exploration.gate='temperature', not {cfg.exploration.gate!r}")
    for name, bounds in (("env.state_bounds", env.state_bounds), ("replay_buffer.reward_bounds", cfg.replay_buffer.reward_bounds)):
        if bounds is not None and max(abs(bound) for bound in bounds) > _FLOAT32_MAX:
            raise _fail(name, list(bounds), "must lie within ±3.4e38, the range of the float32 tensors it scales")
    if cfg.replay_buffer.reward_discount_scale and cfg.algo.gamma >= 1.0:
        raise _fail("algo.gamma", cfg.algo.gamma, "must be below 1 with replay_buffer.reward_discount_scale=true, which "
                    "scales the rewards by 1 - algo.gamma")
    if cfg.seed > _MAX_SEED:
        raise _fail("seed", cfg.seed, f"must be at most {_MAX_SEED} (the eval env's seed is seed + 10000, and "
                    "numpy's seeds are 32-bit)")
    for name, kwargs in (("env.kwargs", env.kwargs), ("eval.env_kwargs", cfg.eval.env_kwargs)):
        problem = env_kwargs_problem(env.id, dict(kwargs)) if env.backend == "gym" and kwargs else None
        if problem is not None:
            raise _fail(name, dict(kwargs), problem)
    if env.state_bounds is not None and not env.obs_norm:
        raise _fail("env.state_bounds", list(env.state_bounds), "needs env.obs_norm=true (it sets the ObservationNorm)")
    collector = cfg.collector
    if collector.init_random_frames >= collector.total_frames and cfg.resume is None:
        raise _fail(
            "collector.total_frames", collector.total_frames,
            f"the run would make no update, since its first collector.init_random_frames={collector.init_random_frames} "
            "frames are random actions: lower collector.init_random_frames or run longer "
            "(+experiment=smoke learns in a few seconds)",
        )
    if collector.frames_per_batch > collector.total_frames:
        raise _fail("collector.frames_per_batch", collector.frames_per_batch,
                    f"must not exceed collector.total_frames={collector.total_frames}")
    memory = available_memory()
    if memory is not None and cfg.replay_buffer.size * _MIN_ROW_BYTES > memory:
        raise _fail("replay_buffer.size", cfg.replay_buffer.size,
                    f"needs at least {cfg.replay_buffer.size * _MIN_ROW_BYTES / 2**30:.1f} GiB of memory (at "
                    f"{_MIN_ROW_BYTES} bytes a row, the least any env here stores), and {memory / 2**30:.1f} GiB are free")
    if collector.frames_per_batch % collector.num_envs:
        raise _fail(
            "collector.frames_per_batch",
            collector.frames_per_batch,
            f"must be a multiple of collector.num_envs={collector.num_envs}",
        )
    if collector.kind == "single" and collector.num_workers != 1:
        raise _fail("collector.num_workers", collector.num_workers, "must be 1 with collector.kind=single")
    if collector.kind == "multi_sync" and collector.frames_per_batch % (collector.num_workers * collector.num_envs):
        raise _fail(
            "collector.frames_per_batch",
            collector.frames_per_batch,
            f"must be a multiple of collector.num_workers × collector.num_envs = "
            f"{collector.num_workers * collector.num_envs} with collector.kind=multi_sync (an equal share per worker)",
        )
    if collector.kind == "ray" and not ray_available():
        raise ConfigError("collector.kind=ray needs Ray: pip install 'torchrl-mbae[ray]'")
    for name, rows in (("replay_buffer.batch_size", cfg.replay_buffer.batch_size),
                       ("world_model.batch_size", cfg.world_model.batch_size)):
        if rows is not None and rows > cfg.replay_buffer.size:
            raise _fail(name, rows, f"must not exceed replay_buffer.size={cfg.replay_buffer.size}")
    exp_name = Path(cfg.logger.exp_name)
    if exp_name.is_absolute() or ".." in exp_name.parts:
        raise _fail("logger.exp_name", cfg.logger.exp_name, "must be a folder inside the run directory: a relative "
                    "path without '..'")
    if cfg.eval.num_envs > cfg.eval.episodes:
        raise _fail("eval.num_envs", cfg.eval.num_envs, f"must not exceed eval.episodes={cfg.eval.episodes}")
    _check_learner(cfg)
    _check_robot_in_a_worker(cfg)
    _check_seed_batch(cfg)
    for key in ("resume", "init_from"):
        value = cfg[key]
        if value is None:
            continue
        if key == "resume" and batch_seed_offset(value) is not None:
            raise _fail(key, value, f"is one seed of a seed batch, which resumes as a whole: resume={Path(value).parent}")
        if not Path(value).expanduser().exists():
            raise _fail(key, value, "no such file or directory")
        if not checkpoint_path(value).is_file():
            raise _fail(key, value, f"no checkpoint at {checkpoint_path(value)}")
    if cfg.resume is not None and cfg.init_from is not None:
        raise ConfigError("resume and init_from are exclusive: resume restores everything, init_from only the modules")
    if cfg.logger.backend != "csv" and importlib.util.find_spec(cfg.logger.backend) is None:
        raise ConfigError(
            f"logger.backend={cfg.logger.backend} needs the {cfg.logger.backend} package: "
            f"pip install 'torchrl-mbae[{cfg.logger.backend}]'"
        )


def _check_seed_batch(cfg: DictConfig) -> None:
    """What ``num_seeds > 1`` runs today: an off-policy learner, with or without MBAE, in one process on a simulated
    task (the particle world's S·num_envs envs are one batched torch env, a MuJoCo task's S·num_envs copies)."""
    if cfg.num_seeds == 1:
        return
    requirements = (
        ("env.port", cfg.env.port, (None,), "a simulated task (one robot cannot be several seeds' envs)"),
        ("algo.name", cfg.algo.name, ("cacla", "td3", "sac"),
         "an off-policy learner, CACLA, TD3 or SAC (PPO's and on-policy CACLA's steps on each collected batch are "
         "not batched)"),
        ("collector.kind", cfg.collector.kind, ("single",), "collector.kind=single"),
        ("replay_buffer.transition_log", cfg.replay_buffer.transition_log, (False,), "replay_buffer.transition_log=false"),
        ("mbae.compile", cfg.mbae.compile, (False,), "mbae.compile=false (the compiled step is not vmapped)"),
    )
    for name, value, allowed, needed in requirements:
        if value not in allowed:
            raise _fail(name, value, f"num_seeds={cfg.num_seeds} trains its seeds as one batch, which needs {needed}")
    if cfg.seed + cfg.num_seeds - 1 > _MAX_SEED:
        raise _fail("num_seeds", cfg.num_seeds, f"seed + num_seeds - 1 must be at most {_MAX_SEED}")


def _check_learner(cfg: DictConfig) -> None:
    """The MBAE options a learner cannot give: DYNA and a target value need CACLA's off-policy critic, a
    step in units of the policy's std needs a Gaussian policy with one."""
    algo, mbae = cfg.algo, cfg.mbae
    if not mbae.enabled:
        return
    has_critic_target = algo.name == "cacla"
    learner = f"algo={algo.name}"
    if cfg.dyna.every and not has_critic_target:
        raise _fail("dyna.every", cfg.dyna.every,
                    f"DYNA trains a state-value network against its target; {learner} has none: set dyna.every=0")
    if mbae.value_use_target and algo.name in ("ppo", "cacla_on_policy"):
        raise _fail("mbae.value_use_target", True, f"{learner} has no target value network")
    if mbae.step_scale == "policy_std" and algo.name in ("td3", "sac"):
        raise _fail("mbae.step_scale", "policy_std",
                    f"algo={algo.name}'s policy has no action-space std: use mbae.step_scale=range")


def robot_port(cfg: DictConfig) -> str | None:
    """The serial port a multi-worker collector's worker drives the robot through, if it is one a process
    holds for exclusive use: a device or a pty, not ``emulator`` (then each process starts its own).
    ``env.port`` is set by the robot's env only (conf/env/membrane_hw_target.yaml)."""
    port = cfg.env.port
    if cfg.collector.kind == "single" or port is None or port == EMULATOR_PORT:
        return None
    return port


def _check_robot_in_a_worker(cfg: DictConfig) -> None:
    """A robot on a real port stepped by a worker process: the worker holds the port from its start to its
    end, so the trainer evaluates only before the worker starts and after it stops, and a second worker
    could not open it.

    Examples:
        >>> import os
        >>> from torchrl_mbae.pipeline.config import compose_config
        >>> _, pty = os.openpty()
        >>> validate_config(compose_config(["env=membrane_hw_target", f"env.port={os.ttyname(pty)}",
        ...                                 "collector.kind=multi_async"]))
        Traceback (most recent call last):
        ...
        torchrl_mbae.pipeline.config.checks.ConfigError: eval.every_frames=2560 is invalid with collector.kind=multi_async and env.port='/dev/pts/...': the worker holds the robot's port for the whole run, so the trainer can evaluate only before and after it; use eval.every_frames=0 (evaluate at the start and the end), env.port=emulator or collector.kind=single
    """
    port = robot_port(cfg)
    if port is None:
        return
    kind, workers = cfg.collector.kind, cfg.collector.num_workers
    if workers != 1:
        raise ConfigError(
            f"collector.num_workers={workers} is invalid with collector.kind={kind} and env.port={port!r}: one robot "
            f"on one serial port takes one worker; use collector.num_workers=1 or env.port=emulator"
        )
    if cfg.eval.every_frames:
        raise ConfigError(
            f"eval.every_frames={cfg.eval.every_frames} is invalid with collector.kind={kind} and env.port={port!r}: "
            f"the worker holds the robot's port for the whole run, so the trainer can evaluate only before and after "
            f"it; use eval.every_frames=0 (evaluate at the start and the end), env.port=emulator or collector.kind=single"
        )


# learner and env pairs measured not to learn, and where the docs say so
_KNOWN_NOT_TO_LEARN = {
    ("td3", "particle"): "docs/learners.md, \"TD3 and SAC at sota's defaults do not learn the particle world\"",
    ("sac", "particle"): "docs/learners.md, \"TD3 and SAC at sota's defaults do not learn the particle world\"",
}


def known_not_to_learn(cfg: DictConfig) -> str | None:
    """A one-line warning when the config's learner is documented not to learn its env, else ``None``.

    Examples:
        >>> from torchrl_mbae.pipeline.config import compose_config
        >>> known_not_to_learn(compose_config(["algo=td3", "preset=none"]))  # doctest: +ELLIPSIS
        'warning: algo=td3 on env=particle has not learned in the runs measured (docs/learners.md, ...)'
        >>> known_not_to_learn(compose_config()) is None
        True
    """
    where = _KNOWN_NOT_TO_LEARN.get((cfg.algo.name, cfg.env.name))
    if where is None:
        return None
    return f"warning: algo={cfg.algo.name} on env={cfg.env.name} has not learned in the runs measured ({where})"
