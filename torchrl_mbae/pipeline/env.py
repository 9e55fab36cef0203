"""Building the training and evaluation environments from the ``env`` config section."""
from __future__ import annotations

import functools
from typing import TYPE_CHECKING

import torch
from omegaconf import DictConfig, OmegaConf
from torchrl.envs import (
    CatTensors,
    Compose,
    DoubleToFloat,
    EnvBase,
    ObservationNorm,
    ParallelEnv,
    RewardSum,
    SerialEnv,
    StepCounter,
    TransformedEnv,
)

from torchrl_mbae.pipeline.checkpoint import CheckpointError
from torchrl_mbae.pipeline.seed_batch import seed_share
from torchrl_mbae.transforms import bounds_to_loc_scale

if TYPE_CHECKING:
    from torchrl_mbae_envs.membrane.robot_lease import RobotLease

__all__ = ["make_env", "evaluation_env_config", "make_robot_lease", "observation_stats", "observation_norm_stats"]

# observation dimensions that barely move under random actions keep a usable scale
_MIN_OBSERVATION_SCALE = 1e-3


def _make_gym_env(env_id: str, kwargs: dict, device: str):
    import torchrl_mbae_envs  # noqa: F401  (registers the project's gymnasium ids)
    from torchrl.envs import GymEnv

    return GymEnv(env_id, device=device, **kwargs)


def _make_dmc_env(domain: str, task: str, kwargs: dict, device: str):
    from torchrl.envs import DMControlEnv

    env = DMControlEnv(domain, task, device=device, **kwargs)
    # dm_control splits the state over several keys; the policy reads one flat vector
    observation_keys = sorted(env.observation_spec.keys())
    return TransformedEnv(env, CatTensors(in_keys=observation_keys, out_key="observation", del_keys=True))


def _make_base_env(env_cfg: DictConfig, num_envs: int, device: str) -> EnvBase:
    kwargs = dict(env_cfg.kwargs)
    if env_cfg.backend == "particle":
        from torchrl_mbae_envs.particle import ParticleEnv

        return ParticleEnv(
            env_cfg.n_dims,
            batch_size=[num_envs],
            obstacles=env_cfg.obstacles,
            observe_position=env_cfg.observe_position,
            max_steps=env_cfg.max_episode_steps,
            device=device,
            **kwargs,
        )
    if env_cfg.backend == "gym":
        if num_envs > 1 and not env_cfg.parallel:
            # one gymnasium vector env: the same numbers as a SerialEnv of GymEnvs, without its per-env overhead
            import torchrl_mbae_envs  # noqa: F401  (registers the project's gymnasium ids)
            from torchrl_mbae.pipeline.sync_gym import SyncGymEnv

            return SyncGymEnv.from_id(env_cfg.id, num_envs, device=device, **kwargs)
        factory = functools.partial(_make_gym_env, env_cfg.id, kwargs, device)
    else:
        factory = functools.partial(_make_dmc_env, env_cfg.domain, env_cfg.task, kwargs, device)
    if num_envs == 1:
        return factory()
    batched = ParallelEnv if env_cfg.parallel else SerialEnv
    return batched(num_envs, factory)


def observation_stats(
    env: EnvBase, *, steps: int, key: str = "observation", num_seeds: int = 1
) -> tuple[torch.Tensor, torch.Tensor]:
    """Mean and standard deviation of ``key`` over about ``steps`` frames of uniformly random actions.

    With ``num_seeds > 1`` the env's rows are that many seeds' equal shares (seed ``k``'s at rows
    ``k · share …``), and each seed gets its own statistics, over about ``steps`` frames of its own rows, as a
    run of that seed alone would measure them: both tensors are then ``(num_seeds, dim)``.

    Examples:
        >>> from torchrl_mbae_envs.particle import ParticleEnv
        >>> _ = torch.manual_seed(0)  # the rollout's random actions
        >>> loc, scale = observation_stats(ParticleEnv(n_dims=2, batch_size=[8], seed=0), steps=800)
        >>> loc.shape, bool((scale > 3).all())
        (torch.Size([2]), True)
        >>> observation_stats(ParticleEnv(n_dims=2, batch_size=[8], seed=0), steps=800, num_seeds=4)[0].shape
        torch.Size([4, 2])
    """
    share = seed_share(max(env.batch_size.numel(), 1), num_seeds)
    rollout = env.rollout(max(steps // share, 1), break_when_any_done=False)
    observation = rollout.get(key).float()
    # one seed's rows, flattened over env rows and steps, and reduced seed by seed: one seed's statistics are
    # then the very numbers a single run computes over its rows
    per_seed = observation.reshape(num_seeds, -1, observation.shape[-1])
    loc = torch.stack([rows.mean(0) for rows in per_seed])
    scale = torch.stack([rows.std(0) for rows in per_seed]).clamp_min(_MIN_OBSERVATION_SCALE)
    return (loc[0], scale[0]) if num_seeds == 1 else (loc, scale)


def observation_norm_stats(env: TransformedEnv, *, num_seeds: int = 1) -> tuple[torch.Tensor, torch.Tensor] | None:
    """The ``(loc, scale)`` of the env's ObservationNorm, or ``None`` if it normalises nothing.

    Statistics that are each seed's own (see :func:`make_env`) come back one row per seed, ``(num_seeds, dim)``.
    """
    for transform in env.transform:
        if isinstance(transform, ObservationNorm):
            loc, scale = transform.loc, transform.scale
            if loc.ndim == 2:
                # one row per env row: each seed's first row holds that seed's statistics
                share = seed_share(loc.shape[0], num_seeds)
                loc, scale = loc[::share], scale[::share]
            return loc.clone(), scale.clone()
    return None


def make_env(
    env_cfg: DictConfig,
    *,
    num_envs: int = 1,
    seed: int | None = None,
    device: str = "cpu",
    obs_stats: tuple[torch.Tensor, torch.Tensor] | None = None,
    num_seeds: int = 1,
) -> TransformedEnv:
    """The env the config describes, with the pipeline's transforms.

    The transforms are ``DoubleToFloat``, ``StepCounter`` (truncating at ``env.max_episode_steps``),
    ``RewardSum`` and, with ``env.obs_norm``, an ``ObservationNorm`` of ``"observation"``. Its
    statistics are ``obs_stats`` when given (an evaluation env shares the training env's, a resumed
    run reuses the checkpoint's), otherwise those of the given ``env.state_bounds`` (mapped to
    ``[-1, 1]``) when set, and otherwise are measured over ``env.obs_norm_init_steps`` random steps.

    With ``num_seeds > 1`` the ``num_envs`` rows are the equal shares of a seed batch's seeds, and measured
    statistics are each seed's own (:func:`observation_stats`); ``obs_stats`` may then hold one row per seed.

    Examples:
        >>> from torchrl_mbae.pipeline.config import compose_config
        >>> env = make_env(compose_config(["env=particle"]).env, num_envs=4, seed=0)
        >>> env.batch_size, env.observation_spec["observation"].shape
        (torch.Size([4]), torch.Size([4, 10]))
    """
    env = TransformedEnv(
        _make_base_env(env_cfg, num_envs, device),
        Compose(DoubleToFloat(), StepCounter(max_steps=env_cfg.max_episode_steps), RewardSum()),
    )
    if seed is not None:
        env.set_seed(seed)
    if env_cfg.obs_norm:
        if obs_stats is None and env_cfg.state_bounds is not None:
            obs_stats = bounds_to_loc_scale(*env_cfg.state_bounds)
        if obs_stats is None:
            obs_stats = observation_stats(env, steps=env_cfg.obs_norm_init_steps, num_seeds=num_seeds)
        loc, scale = obs_stats
        observation_shape = env.observation_spec["observation"].shape[len(env.batch_size):]
        if loc.ndim and loc.shape[-1:] != observation_shape[-1:]:
            # statistics of another env (a checkpoint's): one line, not a broadcasting error at the first step
            raise CheckpointError(
                f"the checkpoint's observation statistics are for {loc.shape[-1]}-D observations, and env "
                f"{env_cfg.name!r} has {observation_shape[-1]}-D ones: resume and init_from need a run of the same env"
            )
        if loc.ndim == 2:
            if loc.shape[0] != num_seeds:
                raise CheckpointError(f"the observation statistics are {loc.shape[0]} seeds', and this env's "
                                      f"num_envs={num_envs} rows are {num_seeds} seeds': a seed batch needs its own")
            # each seed's statistics on each of its env rows
            share = seed_share(num_envs, num_seeds)
            loc, scale = loc.repeat_interleave(share, 0), scale.repeat_interleave(share, 0)
        env.append_transform(ObservationNorm(loc=loc, scale=scale, in_keys=["observation"], standard_normal=True))
    return env


def evaluation_env_config(cfg: DictConfig) -> DictConfig:
    """The env config a run evaluates on: ``cfg.env`` with ``cfg.eval.env_kwargs`` over its ``kwargs``.

    Examples:
        >>> from torchrl_mbae.pipeline.config import compose_config
        >>> cfg = compose_config(["env=membrane_stack", "+env.kwargs.start_offset=2.0",
        ...                       "+eval.env_kwargs.start_offset=null"])
        >>> dict(cfg.env.kwargs), dict(evaluation_env_config(cfg).kwargs)
        ({'obs_noise_std': 0.01, 'start_offset': 2.0}, {'obs_noise_std': 0.01, 'start_offset': None})
    """
    if not cfg.eval.env_kwargs:
        return cfg.env
    return OmegaConf.merge(cfg.env, {"kwargs": cfg.eval.env_kwargs})


def make_robot_lease(port: str | None) -> RobotLease | None:
    """The :class:`~torchrl_mbae_envs.membrane.robot_lease.RobotLease` of the robot on ``port`` that a
    collector's worker drives (``config.robot_port``), or ``None`` when no worker needs the port alone."""
    if port is None:
        return None
    from torchrl_mbae_envs.membrane.robot_lease import RobotLease

    return RobotLease(port)
