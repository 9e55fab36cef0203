"""Loading a finished (or running) training run back: its env and its trained agent."""
from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf
from torchrl.envs import TransformedEnv

from torchrl_mbae.pipeline.agent import Agent
from torchrl_mbae.pipeline.builders import make_agent
from torchrl_mbae.pipeline.checkpoint import CheckpointError, load_checkpoint, load_modules
from torchrl_mbae.pipeline.config import batch_seed_offset, checkpoint_path, compose_config
from torchrl_mbae.pipeline.env import evaluation_env_config, make_env

__all__ = ["load_run", "run_config", "run_checkpoint"]


def run_checkpoint(path: str | Path, *, num_seeds: int = 1) -> dict[str, Any]:
    """The checkpoint whose modules a run's trained agent is made of (``init_from``, :func:`load_run`,
    ``record``): the run's own, or for a seed's folder of a seed batch (``<batch run>/seed_<k>``) seed ``k``'s
    part of the batch's: its modules, observation statistics and config, as a run of that seed alone would
    have written them.

    ``num_seeds``: the seeds of the run that loads it. One (the default) takes one agent, so a batch's own run
    directory is refused in one line: it holds several. A seed batch of S takes a batch of S (seed ``k`` from
    seed ``k``, with each seed's observation statistics) or one agent, whose modules then start every seed.
    """
    offset = batch_seed_offset(path)
    state = load_checkpoint(checkpoint_path(path))
    saved_seeds = state["config"].get("num_seeds", 1)
    if offset is None and saved_seeds > 1:
        if saved_seeds == num_seeds:
            return state
        seeds = f"{Path(path) / 'seed_0'} … {Path(path) / f'seed_{saved_seeds - 1}'}"
        if num_seeds == 1:
            raise CheckpointError(f"{path} holds a batch of {saved_seeds} seeds' agents: name one seed's folder, {seeds}")
        raise CheckpointError(f"{path} holds a batch of {saved_seeds} seeds' agents, and this run trains {num_seeds}: "
                              f"name a batch of {num_seeds}, or one agent for every seed (a run, or a seed's folder: {seeds})")
    agent = state if offset is None else _one_seed(state, offset, path)
    if num_seeds == 1:
        return agent
    # one agent's modules start every seed; its observation statistics, one row, serve every seed's env rows
    modules = {name: {key: value.expand(num_seeds, *value.shape).clone() for key, value in module_state.items()}
               for name, module_state in agent["modules"].items()}
    return {**agent, "modules": modules}


def _one_seed(state: dict[str, Any], offset: int, path: str | Path) -> dict[str, Any]:
    """Seed ``offset``'s part of a batch's checkpoint ``state``, as a run of that seed alone would have written it."""
    num_seeds = state["config"].get("num_seeds", 1)
    if offset >= num_seeds:
        raise CheckpointError(f"{path}: the batch's checkpoint holds seeds seed_0 … seed_{num_seeds - 1}")
    loc_scale = state["obs_stats"]
    if loc_scale is not None and loc_scale[0].ndim == 2:
        loc_scale = tuple(stat[offset].clone() for stat in loc_scale)
    config = {**state["config"], "num_seeds": 1, "seed": state["config"]["seed"] + offset}
    modules = {name: {key: value[offset].clone() for key, value in module_state.items()}
               for name, module_state in state["modules"].items()}
    return {**state, "modules": modules, "obs_stats": loc_scale, "config": config}


def _run_overrides(path: Path) -> list[str]:
    """The command-line overrides a run was started with (from Hydra's ``.hydra/overrides.yaml``)."""
    run_dir = path if path.is_dir() else path.parent.parent
    saved = run_dir / ".hydra" / "overrides.yaml"
    if not saved.is_file():
        raise FileNotFoundError(f"{saved} is missing: {run_dir} is not a train.py run directory")
    skipped = ("hydra.", "resume=", "init_from=")
    return [o for o in OmegaConf.load(saved) if not o.startswith(skipped)]


def run_config(path: str | Path, *, overrides: Sequence[str] = ()) -> DictConfig:
    """The config a run was started with, with ``overrides`` applied after the run's own.

    Examples:
        >>> import pathlib, tempfile
        >>> run = pathlib.Path(tempfile.mkdtemp())  # what train.py leaves in a run directory
        >>> (run / ".hydra").mkdir()
        >>> _ = (run / ".hydra" / "overrides.yaml").write_text("- algo=td3\\n- preset=none\\n- seed=3\\n")
        >>> cfg = run_config(run, overrides=["algo.gamma=0.8"])
        >>> cfg.algo.name, cfg.algo.gamma, cfg.seed
        ('td3', 0.8, 3)
    """
    return compose_config([*_run_overrides(Path(path)), *overrides])


def load_run(
    path: str | Path, *, overrides: Sequence[str] = (), num_envs: int = 1, seed: int | None = None
) -> tuple[TransformedEnv, Agent, DictConfig]:
    """The env the run evaluated on (with the run's observation statistics and ``eval.env_kwargs``), the agent with
    every trained module loaded, and the config.

    Args:
        path: a run directory, a checkpoint file inside one, or a seed's folder of a seed batch
            (``<batch run>/seed_<k>``: that seed's agent).

    Keyword Args:
        overrides: config overrides applied after the run's own (for example ``env.kwargs.obs_noise_std=0``).
        num_envs: the env's batch size.
        seed: the env's seed; defaults to the run's.

    Examples:
        >>> from torchrl.envs.utils import ExplorationType, set_exploration_type
        >>> env, agent, cfg = load_run("outputs/my_run")  # doctest: +SKIP
        >>> with set_exploration_type(ExplorationType.DETERMINISTIC):  # doctest: +SKIP
        ...     episode = env.rollout(cfg.env.max_episode_steps, agent.actor)
    """
    path = Path(path)
    cfg = run_config(path, overrides=overrides)
    state = run_checkpoint(path)
    seed = cfg.seed if seed is None else seed
    env = make_env(evaluation_env_config(cfg), num_envs=num_envs, seed=seed, device=cfg.device,
                   obs_stats=state["obs_stats"])
    agent = make_agent(cfg, env)
    load_modules(agent.modules, state, agent.modules)
    return env, agent, cfg
