"""The training loop: collect, store, update, evaluate, log, checkpoint."""
from __future__ import annotations

import functools
import signal
import time
from collections import defaultdict, deque
from pathlib import Path
from typing import Any

import torch
from omegaconf import DictConfig, OmegaConf
from tensordict import TensorDictBase
from torchrl.collectors import BaseCollector
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.envs.utils import ExplorationType
from tqdm import tqdm

from torchrl_mbae.pipeline.agent import Agent
from torchrl_mbae.pipeline.builders import make_agent
from torchrl_mbae.pipeline.checkpoint import (
    load_checkpoint,
    load_modules,
    rng_state,
    save_checkpoint,
    set_rng_state,
)
from torchrl_mbae.pipeline.collector import make_collector
from torchrl_mbae.pipeline.config import CHECKPOINT_NAME, checkpoint_path, validate_config
from torchrl_mbae.pipeline.env import make_env, observation_norm_stats
from torchrl_mbae.pipeline.evaluate import evaluate
from torchrl_mbae.pipeline.logger import make_logger
from torchrl_mbae.pipeline.transition_log import TransitionLog

__all__ = ["Trainer", "train"]

# the eval env's seed is offset so that evaluation never replays the training episodes
_EVAL_SEED_OFFSET = 10_000


def _mean_outputs(outputs: list[TensorDictBase]) -> dict[str, float]:
    """The mean of every scalar entry over a list of loss outputs."""
    stacked = torch.stack([output.select(*output.keys()) for output in outputs])
    return {key: value.float().mean().item() for key, value in stacked.items() if value[0].numel() == 1}


class Trainer:
    """A training run assembled from a composed config.

    Args:
        cfg (DictConfig): the composed config (see ``conf/config.yaml``); validated first.
        run_dir (str or Path): where logs and checkpoints go (the Hydra run directory).

    Examples:
        >>> import tempfile
        >>> from torchrl_mbae.pipeline.compose import compose_config
        >>> cfg = compose_config(["collector.total_frames=200", "collector.init_random_frames=100",
        ...                       "optim.utd_ratio=0.02", "collector.frames_per_batch=100",
        ...                       "eval.episodes=2", "eval.num_envs=2", "progress_bar=false"])
        >>> summary = Trainer(cfg, tempfile.mkdtemp()).train()
        >>> summary["frames"]
        200
    """

    def __init__(self, cfg: DictConfig, run_dir: str | Path) -> None:
        validate_config(cfg)
        self.cfg = cfg
        self.run_dir = Path(run_dir)
        torch.set_num_threads(cfg.num_threads)
        torch.manual_seed(cfg.seed)
        resume = load_checkpoint(checkpoint_path(cfg.resume)) if cfg.resume else None
        init = load_checkpoint(checkpoint_path(cfg.init_from)) if cfg.init_from else None
        saved = resume or init
        self.env = make_env(
            cfg.env,
            num_envs=cfg.collector.num_envs,
            seed=cfg.seed,
            device=cfg.device,
            obs_stats=saved["obs_stats"] if saved else None,
        )
        self.eval_env = make_env(
            cfg.env,
            num_envs=cfg.eval.num_envs,
            seed=cfg.seed + _EVAL_SEED_OFFSET,
            device=cfg.device,
            obs_stats=observation_norm_stats(self.env),
        )
        self.agent: Agent = make_agent(cfg, self.env)
        # a pure-torch env (the particle world) owns a torch generator, whose resets a resume continues;
        # read from the instance dict, since batched envs forward unknown attributes to closed workers
        generator = vars(self.env.base_env).get("rng")
        self._env_generator = generator if isinstance(generator, torch.Generator) else None
        self.replay_buffer = TensorDictReplayBuffer(
            storage=LazyTensorStorage(cfg.replay_buffer.size, device=cfg.device),
            batch_size=cfg.replay_buffer.batch_size,
        )
        self.transition_log = (
            TransitionLog(self.run_dir / "transitions") if cfg.replay_buffer.transition_log else None
        )
        self.frames = 0
        self.updates = 0
        # fractional updates owed to the collected frames (optim.utd_ratio)
        self.update_credit = 0.0
        if resume is not None:
            self._load_state(resume)
        elif init is not None:
            # a module the source run did not have (a world model, after a CACLA-only sim run) starts fresh
            available = [name for name in self.agent.transferable if name in init["modules"]]
            load_modules(self.agent.modules, init, available)
            # the target networks start from the loaded weights, not the random ones
            for step in self.agent.loss_steps.values():
                if step.target_updater is not None:
                    step.target_updater.init_()
        # a resumed run logs into its own run directory, its steps continuing from the checkpoint's
        self.logger = make_logger(cfg.logger, self.run_dir, config=OmegaConf.to_container(cfg, resolve=True))
        self.recent_returns: deque[float] = deque(maxlen=20)
        self.last_eval: float | None = None
        self.last_eval_frames: int | None = None
        self._stop_requested = False

    # ---------------------------------------------------------------- state
    def state_dict(self) -> dict[str, Any]:
        """Everything a resumed run needs to continue where this one is."""
        return {
            "frames": self.frames,
            "updates": self.updates,
            "update_credit": self.update_credit,
            "modules": {name: module.state_dict() for name, module in self.agent.modules.items()},
            "optimizers": {name: step.optimizer.state_dict() for name, step in self.agent.loss_steps.items()},
            # with a transition log the data is on disk already; the checkpoint only points at it
            "replay_buffer": None if self.transition_log else self.replay_buffer.state_dict(),
            "transition_log": str(self.transition_log.directory) if self.transition_log else None,
            "obs_stats": observation_norm_stats(self.env),
            "rng": rng_state(),
            "env_rng": self._env_generator.get_state() if self._env_generator is not None else None,
            "config": OmegaConf.to_container(self.cfg, resolve=True),
        }

    def _load_state(self, state: dict[str, Any]) -> None:
        load_modules(self.agent.modules, state, self.agent.modules)
        for name, step in self.agent.loss_steps.items():
            step.optimizer.load_state_dict(state["optimizers"][name])
        if state["replay_buffer"] is not None:
            self.replay_buffer.load_state_dict(state["replay_buffer"])
        else:
            stored = TransitionLog(state["transition_log"]).load(max_frames=self.cfg.replay_buffer.size)
            if stored is not None:
                self.replay_buffer.extend(stored[-self.cfg.replay_buffer.size:])
                if self.transition_log is not None:
                    # this run's log starts with what it inherited, so resuming from it loses nothing
                    self.transition_log.append(stored)
        self.frames = state["frames"]
        self.updates = state["updates"]
        self.update_credit = state["update_credit"]
        set_rng_state(state["rng"])
        if self._env_generator is not None and state.get("env_rng") is not None:
            self._env_generator.set_state(state["env_rng"])

    def save(self) -> Path:
        """Writes the checkpoint ``<run dir>/checkpoints/last.pt``."""
        return save_checkpoint(self.run_dir / "checkpoints" / CHECKPOINT_NAME, self.state_dict())

    # ---------------------------------------------------------------- loop
    def _make_collector(self) -> BaseCollector:
        cfg, collector_cfg = self.cfg, self.cfg.collector
        single = collector_cfg.kind == "single"
        return make_collector(
            # each worker makes its own env, normalised with this run's statistics
            self.env if single else functools.partial(make_env, cfg.env, num_envs=collector_cfg.num_envs,
                                                      device=cfg.device, obs_stats=observation_norm_stats(self.env)),
            self.agent.policy,
            kind=collector_cfg.kind,
            num_workers=collector_cfg.num_workers,
            frames_per_batch=collector_cfg.frames_per_batch,
            total_frames=collector_cfg.total_frames - self.frames,
            init_random_frames=max(collector_cfg.init_random_frames - self.frames, 0),
            exploration_type=ExplorationType.RANDOM,
            device=cfg.device,
            seed=None if single else cfg.seed,
        )

    def _request_stop(self, signum, frame) -> None:
        # a second Ctrl-C interrupts at once
        signal.signal(signal.SIGINT, signal.default_int_handler)
        self._stop_requested = True

    def _update(self, num_updates: int) -> dict[str, float]:
        outputs: dict[str, list[TensorDictBase]] = defaultdict(list)
        pretraining = self.cfg.mbae.enabled and self.frames < self.cfg.world_model.pretrain_frames
        for _ in range(num_updates):
            batch = self.replay_buffer.sample()
            for name, step in self.agent.loss_steps.items():
                if self.updates % step.every == 0 and not (pretraining and name in self.agent.agent_steps):
                    outputs[name].append(step(batch))
            self.updates += 1
        return {
            f"{name}/{key}": value
            for name, step_outputs in outputs.items()
            for key, value in _mean_outputs(step_outputs).items()
        }

    def _exploration_metrics(self, data: TensorDictBase) -> dict[str, float]:
        """MBAE's share of the batch's actions, its step and its fallbacks, and the world model's
        error on this batch, which it has not been trained on yet."""
        mbae = self.agent.exploration
        if mbae is None:
            return {}
        metrics = {
            "mbae/fraction": data.get("mbae").float().mean().item() if "mbae" in data.keys() else 0.0,
            "mbae/delta_norm": mbae.last_mean_delta_norm.item(),
            "mbae/nonfinite_total": mbae.num_nonfinite.item(),
            "mbae/action_lr": mbae.action_lr.item(),
        }
        world_model_loss = self.agent.loss_steps["world_model"].loss
        world_model_loss.eval()
        with torch.no_grad():
            heldout = world_model_loss(data)
        world_model_loss.train()
        for key, value in heldout.items():
            metrics[f"world_model/heldout_{key}"] = value.item()
        return metrics

    def _log_batch(self, data: TensorDictBase, metrics: dict[str, float]) -> None:
        done = data.get(("next", "done")).squeeze(-1)
        if done.any():
            finished = data.get(("next", "episode_reward"))[done].squeeze(-1)
            self.recent_returns.extend(finished.tolist())
            metrics["train/reward"] = finished.mean().item()
            metrics["train/episode_length"] = data.get(("next", "step_count"))[done].float().mean().item()
        for key, value in metrics.items():
            self.logger.log_scalar(key, value, step=self.frames)

    def _process_batch(self, data: TensorDictBase, collect_time: float) -> None:
        """Stores a collected batch, runs the updates it is owed and logs."""
        cfg = self.cfg
        metrics = {"train/collect_fps": data.numel() / max(collect_time, 1e-9)}
        metrics.update(self._exploration_metrics(data))
        if self.transition_log is not None:
            self.transition_log.append(data)
        self.replay_buffer.extend(data)
        self.frames += data.numel()
        if self.agent.exploration is not None:
            self.agent.exploration.step(data.numel())
        warm = self.frames >= cfg.collector.init_random_frames
        if warm and len(self.replay_buffer) >= cfg.replay_buffer.batch_size:
            self.update_credit += data.numel() * cfg.optim.utd_ratio
            num_updates = int(self.update_credit)
            self.update_credit -= num_updates
            if num_updates:
                update_start = time.perf_counter()
                metrics.update(self._update(num_updates))
                metrics["train/updates_per_s"] = num_updates / max(time.perf_counter() - update_start, 1e-9)
        metrics["train/fps"] = (self.frames - self._run_start_frames) / (time.perf_counter() - self._run_start)
        self._log_batch(data, metrics)

    def evaluate(self) -> dict[str, float]:
        """Evaluates the actor's mean action and logs ``eval/*``."""
        result = evaluate(
            self.eval_env,
            self.agent.actor,
            episodes=self.cfg.eval.episodes,
            max_steps=self.cfg.env.max_episode_steps,
        )
        for key in ("reward", "reward_std", "episode_length"):
            self.logger.log_scalar(f"eval/{key}", result[key], step=self.frames)
        self.last_eval = result["reward"]
        self.last_eval_frames = self.frames
        return result

    def train(self) -> dict[str, Any]:
        """Runs until ``collector.total_frames`` frames, or Ctrl-C; returns a summary."""
        cfg = self.cfg
        previous_handler = signal.signal(signal.SIGINT, self._request_stop)
        self._stop_requested = False
        collector = self._make_collector()
        progress = tqdm(
            total=cfg.collector.total_frames,
            initial=self.frames,
            unit="frames",
            disable=not cfg.progress_bar,
            dynamic_ncols=True,
        )
        start = self._run_start = time.perf_counter()
        start_frames = self._run_start_frames = self.frames
        if self.frames == 0:
            self.evaluate()
        next_eval = self._next_multiple(cfg.eval.every_frames)
        next_checkpoint = self._next_multiple(cfg.checkpoint.every_frames)
        try:
            collect_start = time.perf_counter()
            for data in collector:
                collect_time = time.perf_counter() - collect_start
                self._process_batch(data.reshape(-1), collect_time)
                # the workers' copies of the policy (world model, value, MBAE's annealing) catch up
                collector.update_policy_weights_()
                if next_eval and self.frames >= next_eval:
                    self.evaluate()
                    next_eval = self._next_multiple(cfg.eval.every_frames)
                if next_checkpoint and self.frames >= next_checkpoint:
                    self.save()
                    next_checkpoint = self._next_multiple(cfg.checkpoint.every_frames)
                progress.update(data.numel())
                progress.set_postfix(self._postfix(), refresh=False)
                if self._stop_requested:
                    break
                collect_start = time.perf_counter()
        except BaseException:
            # whatever stopped training, keep what was learned and collected up to here
            self.save()
            raise
        finally:
            collector.shutdown()
            progress.close()
            signal.signal(signal.SIGINT, previous_handler)
        interrupted = self._stop_requested
        if not interrupted and self.last_eval_frames != self.frames:
            self.evaluate()
        path = self.save()
        elapsed = time.perf_counter() - start
        return {
            "frames": self.frames,
            "updates": self.updates,
            "eval_reward": self.last_eval,
            "fps": (self.frames - start_frames) / max(elapsed, 1e-9),
            "seconds": elapsed,
            "interrupted": interrupted,
            "checkpoint": str(path),
            "run_dir": str(self.run_dir),
        }

    def _next_multiple(self, every: int) -> int:
        return (self.frames // every + 1) * every if every else 0

    def _postfix(self) -> dict[str, str]:
        postfix = {}
        if self.recent_returns:
            postfix["return"] = f"{sum(self.recent_returns) / len(self.recent_returns):.2f}"
        if self.last_eval is not None:
            postfix["eval"] = f"{self.last_eval:.2f}"
        return postfix


def train(cfg: DictConfig, run_dir: str | Path) -> dict[str, Any]:
    """Builds a :class:`Trainer` and runs it."""
    return Trainer(cfg, run_dir).train()
