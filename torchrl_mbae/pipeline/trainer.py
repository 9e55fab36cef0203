"""The training loop: collect, store, update, evaluate, log, checkpoint."""
from __future__ import annotations

import errno
import functools
import logging
import os
import random
import statistics
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf
from tensordict import TensorDictBase
from torchrl.collectors import BaseCollector
from torchrl.envs import TransformedEnv
from torchrl.envs.utils import ExplorationType
from tqdm.contrib.logging import logging_redirect_tqdm

from torchrl_mbae.pipeline.agent import Agent
from torchrl_mbae.pipeline.builders import make_seed_batch_agent
from torchrl_mbae.pipeline.builders.common import make_replay_buffer
from torchrl_mbae.pipeline.checkpoint import load_checkpoint, load_modules, save_checkpoint
from torchrl_mbae.pipeline.collector import make_collector
from torchrl_mbae.pipeline.config import (
    CHECKPOINT_NAME, ConfigError, checkpoint_path, robot_port, seed_dirs, validate_config,
)
from torchrl_mbae.pipeline.config.preflight import disk_space_problem
from torchrl_mbae.pipeline.env import evaluation_env_config, make_env, make_robot_lease, observation_norm_stats
from torchrl_mbae.pipeline.evaluate import evaluate_seeds
from torchrl_mbae.pipeline.guard import DivergenceError, DivergenceGuard
from torchrl_mbae.pipeline.load import run_checkpoint
from torchrl_mbae.pipeline.logger import drop_rows_after, make_logger
from torchrl_mbae.pipeline.progress import TrainingProgress, frames_to_collect
from torchrl_mbae.pipeline.provenance import record_provenance
from torchrl_mbae.pipeline.replay_state import replay_state
from torchrl_mbae.pipeline.replay_updates import ReplayUpdates, mean_outputs
from torchrl_mbae.pipeline.resume import check_resumable, restore_replay
from torchrl_mbae.pipeline.run_state import RunState, env_generator
from torchrl_mbae.pipeline.seed_sampler import seed_columns
from torchrl_mbae.pipeline.stop import StopSignals
from torchrl_mbae.pipeline.threads import keep_num_threads
from torchrl_mbae.pipeline.transition_log import TransitionLog

__all__ = ["Trainer", "train", "OutputError", "WRITE_ERRNOS"]

# the eval env's seed is offset so that evaluation never replays the training episodes
_EVAL_SEED_OFFSET = 10_000
#: what a write into the run directory meets on a full disk, or in a read-only or foreign folder
WRITE_ERRNOS = (errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EACCES, errno.EPERM)


class OutputError(RuntimeError):
    """The run could not write its outputs (logs, the transition log): a full disk, a read-only or foreign
    folder. The message is one line: the file, the reason, and the checkpoint that was kept."""


def _next_multiple(every: int, frames: int) -> int:
    """The first multiple of ``every`` after ``frames`` (0 when ``every`` is 0: never)."""
    return (frames // every + 1) * every if every else 0


class Trainer:
    """A training run assembled from a composed config.

    With ``num_seeds = S > 1`` it trains S agents (seeds ``seed … seed+S−1``) as one batch: S · num_envs envs,
    one replay row per env step holding every seed's transition, one batched update for all of them. Frame
    counts (``collector.total_frames``, the evaluation and checkpoint schedules, the logs' steps) are each
    seed's, and each seed logs into ``<run dir>/seed_<k>/`` as a run of its own would into ``<run dir>``.

    Args:
        cfg (DictConfig): the composed config (see ``conf/config.yaml``); validated first.
        run_dir (str or Path): where logs and checkpoints go (the Hydra run directory).

    Examples:
        >>> import tempfile
        >>> from torchrl_mbae.pipeline.config import compose_config
        >>> cfg = compose_config(["collector.total_frames=200", "collector.init_random_frames=100",
        ...                       "optim.utd_ratio=0.02", "collector.frames_per_batch=100",
        ...                       "eval.episodes=2", "eval.num_envs=2", "progress_bar=false"])
        >>> summary = Trainer(cfg, tempfile.mkdtemp()).train()
        >>> summary["frames"]
        200
    """

    def __init__(self, cfg: DictConfig, run_dir: str | Path) -> None:
        validate_config(cfg)
        self.cfg, self.run_dir = cfg, Path(run_dir)
        # a robot on a real port that a worker drives: lent to the worker for the collection
        self.robot_lease = make_robot_lease(robot_port(cfg))
        torch.set_num_threads(cfg.num_threads)
        # every global RNG a library may draw from (the pipeline's own draws are torch's)
        torch.manual_seed(cfg.seed)
        np.random.seed(cfg.seed)
        random.seed(cfg.seed)
        resume = load_checkpoint(checkpoint_path(cfg.resume)) if cfg.resume else None
        # init_from may name one seed of a seed batch, or a whole batch of as many seeds as this one
        init = run_checkpoint(cfg.init_from, num_seeds=cfg.num_seeds) if cfg.init_from else None
        if resume is not None:
            check_resumable(cfg, resume)
        saved = resume or init
        self.num_seeds = cfg.num_seeds
        # each seed's own directory: the run directory itself for one seed
        self.seed_dirs = seed_dirs(self.run_dir, self.num_seeds)
        self.env = make_env(cfg.env, num_envs=self.num_seeds * cfg.collector.num_envs, seed=cfg.seed,
                            device=cfg.device, obs_stats=saved["obs_stats"] if saved else None,
                            num_seeds=self.num_seeds)
        self.eval_env = self._make_eval_env()
        self.agent: Agent = make_seed_batch_agent(cfg, self.env)
        self.run = RunState(generators=(env_generator(self.env), env_generator(self.eval_env)))
        self.guard = DivergenceGuard(check_parameters_every=cfg.guard.check_params_every,
                                     collapse_updates=cfg.guard.collapse_updates)
        self.replay_buffer = make_replay_buffer(cfg)
        self._check_disk_space()
        self.transition_log = TransitionLog(self.run_dir / "transitions") if cfg.replay_buffer.transition_log else None
        if self.transition_log is not None and len(self.transition_log) and resume is None:
            raise ConfigError(
                f"{self.transition_log.directory} already holds {len(self.transition_log)} batches of an earlier run, "
                f"which a new run would add to: resume it (resume={self.run_dir}) or choose another hydra.run.dir"
            )
        self._stop = StopSignals()
        on_policy = self.agent.on_policy
        self.replay_updates = ReplayUpdates(
            # an on-policy learner's own step runs on each collected batch, not on replay
            {name: step for name, step in self.agent.loss_steps.items() if on_policy is None or name != on_policy.name},
            self.replay_buffer, self.guard, modules=self.agent.modules, batch_size=cfg.replay_buffer.batch_size,
            waiting=self.agent.agent_steps, stop_requested=lambda: self._stop.requested, num_seeds=self.num_seeds,
        )
        self._collector: BaseCollector | None = None
        self._last_checkpoint: tuple[Path, int] | None = None
        if resume is not None:
            self._load_state(resume)
            if Path(cfg.resume).resolve() == self.run_dir.resolve():
                # resumed in its own directory: what it logged after the checkpoint is logged again
                for seed_dir in self.seed_dirs:
                    drop_rows_after(seed_dir / cfg.logger.exp_name, self.run.frames)
        elif init is not None:
            # a module the source run did not have (a world model, after a CACLA-only sim run) starts fresh
            load_modules(self.agent.modules, init, [name for name in self.agent.transferable if name in init["modules"]])
            # the target networks start from the loaded weights, not the random ones
            for step in self.agent.loss_steps.values():
                if step.target_updater is not None:
                    step.target_updater.init_()
        # a resumed run logs into its own run directory, its steps continuing from the checkpoint's; each seed's
        # logger records the config a run of that seed alone would have
        config = OmegaConf.to_container(cfg, resolve=True)
        self.loggers = [
            make_logger(cfg.logger, seed_dir, config=config if self.num_seeds == 1 else {**config, "seed": cfg.seed + offset})
            for offset, seed_dir in enumerate(self.seed_dirs)
        ]

    def _check_disk_space(self) -> None:
        """Refuses, in one line, a run whose checkpoints (and transition log) the run directory's disk cannot
        hold: the replay rows a checkpoint saves (twice while one replaces the last), or every collected row
        with the log on. A row counts the env's entries alone, so this is a lower bound."""
        cfg = self.cfg
        row = self.env.fake_tensordict().reshape(-1)[0]
        # a replay row holds every seed's transition
        row_bytes = self.num_seeds * sum(value.numel() * value.element_size() for value in row.values(True, True))
        frames = cfg.collector.total_frames
        rows = frames if cfg.replay_buffer.transition_log else 2 * min(cfg.replay_buffer.size, frames)
        # what this run directory holds already is rewritten or continued, not added
        written = sum(path.stat().st_size for folder in ("checkpoints", "transitions")
                      for path in (self.run_dir / folder).glob("**/*") if path.is_file())
        problem = disk_space_problem(self.run_dir, bytes_needed=rows * row_bytes - written)
        if problem is not None:
            key = "collector.total_frames" if cfg.replay_buffer.transition_log else "replay_buffer.size"
            raise ConfigError(f"{key}={OmegaConf.select(cfg, key)} is invalid: the run {problem} (at least {row_bytes} "
                              f"bytes a row of {cfg.env.name})")

    def _make_eval_env(self) -> TransformedEnv:
        cfg = self.cfg
        return make_env(evaluation_env_config(cfg), num_envs=self.num_seeds * cfg.eval.num_envs,
                        seed=cfg.seed + _EVAL_SEED_OFFSET,
                        device=cfg.device, obs_stats=self._obs_stats(), num_seeds=self.num_seeds)

    def _obs_stats(self) -> tuple[torch.Tensor, torch.Tensor] | None:
        """The training env's observation statistics (one row per seed where each seed measured its own)."""
        return observation_norm_stats(self.env, num_seeds=self.num_seeds)

    # ---------------------------------------------------------------- state
    def state_dict(self, *, at_batch_boundary: bool = True) -> dict[str, Any]:
        """Everything a resumed run needs to continue where this one is.

        Only at a batch boundary, and from a single-process collector (which steps the run's own envs;
        the workers of the other kinds step theirs), does it hold the envs' state between two steps.
        """
        carrier_from = self._collector_of_own_envs if at_batch_boundary else None
        return {
            **self.run.state_dict(carrier_from, keep_resumed_carrier=self._collector is None),
            "modules": {name: module.state_dict() for name, module in self.agent.modules.items()},
            "optimizers": {name: step.optimizer.state_dict() for name, step in self.agent.loss_steps.items()},
            # a hard target update counts the updates since its last copy
            "target_updaters": {name: step.target_updater.counter for name, step in self.agent.loss_steps.items()
                                if hasattr(step.target_updater, "counter")},
            # with a transition log the rows are on disk already: the checkpoint holds the buffer's cursor and
            # points at the log, by its place in the run directory (which may be moved) and its batch count
            "replay_buffer": replay_state(self.replay_buffer, with_rows=self.transition_log is None),
            "transition_log": None if self.transition_log is None else {
                "path": os.path.relpath(self.transition_log.directory, self.run_dir),
                "batches": len(self.transition_log),
            },
            "obs_stats": self._obs_stats(),
            "config": OmegaConf.to_container(self.cfg, resolve=True),
        }

    @property
    def _collector_of_own_envs(self) -> BaseCollector | None:
        """The collector when it steps this run's own envs (``single``); the other kinds' workers step theirs."""
        return self._collector if self.cfg.collector.kind == "single" else None

    def _load_state(self, state: dict[str, Any]) -> None:
        load_modules(self.agent.modules, state, self.agent.modules)
        for name, step in self.agent.loss_steps.items():
            step.optimizer.load_state_dict(state["optimizers"][name])
        for name, counter in state.get("target_updaters", {}).items():
            self.agent.loss_steps[name].target_updater.counter = counter
        restore_replay(self.replay_buffer, state, capacity=self.cfg.replay_buffer.size, resume_dir=self.cfg.resume,
                       transition_log=self.transition_log)
        self.run.load_state_dict(state)

    def save(self, *, at_batch_boundary: bool = True) -> Path:
        """Writes the checkpoint ``<run dir>/checkpoints/last.pt``, unless the state holds a NaN or an inf.

        A non-finite state raises :class:`DivergenceError` and leaves the last checkpoint in place.
        """
        path = self.run_dir / "checkpoints" / CHECKPOINT_NAME
        state = self.state_dict(at_batch_boundary=at_batch_boundary)
        self.guard.check_state(state, frames=self.run.frames, updates=self.run.updates)
        save_checkpoint(path, state)
        self._last_checkpoint = (path, self.run.frames)
        return path

    # ---------------------------------------------------------------- steps
    def _make_collector(self) -> BaseCollector | None:
        """The collector for the frames still to collect (``None`` if there are none)."""
        cfg, collector_cfg = self.cfg, self.cfg.collector
        if self.run.frames >= collector_cfg.total_frames:
            return None
        single = collector_cfg.kind == "single"
        return make_collector(
            # each worker makes its own env, normalised with this run's statistics
            self.env if single else functools.partial(make_env, cfg.env, num_envs=collector_cfg.num_envs,
                                                      device=cfg.device, obs_stats=self._obs_stats()),
            self.agent.policy,
            kind=collector_cfg.kind,
            num_workers=collector_cfg.num_workers,
            # the collector counts the frames of all seeds' envs
            frames_per_batch=self.num_seeds * collector_cfg.frames_per_batch,
            total_frames=self.num_seeds * (collector_cfg.total_frames - self.run.frames),
            init_random_frames=self.num_seeds * max(collector_cfg.init_random_frames - self.run.frames, 0),
            exploration_type=ExplorationType.RANDOM,
            device=cfg.device,
            seed=None if single else cfg.seed,
        )

    def _pretraining(self) -> bool:
        return self.cfg.mbae.enabled and self.run.frames < self.cfg.world_model.pretrain_frames

    def _process_batch(self, batch: TensorDictBase, collect_time: float) -> list[dict[str, float]]:
        """Stores a collected ``[envs, time]`` batch and runs the updates it is owed; returns each seed's metrics."""
        cfg, run, agent = self.cfg, self.run, self.agent
        data = batch.reshape(-1)
        if agent.gate is not None and run.frames < cfg.collector.init_random_frames:
            # the collector's uniformly random warm-up actions explore too (the policy did not run)
            data.set("exploratory", torch.ones(*data.shape, 1, dtype=torch.bool, device=data.device))
        frames = data.numel() // self.num_seeds
        seed_metrics = [{"train/collect_fps": frames / max(collect_time, 1e-9), **metrics}
                        for metrics in agent.seed_metrics(data)]
        if self.transition_log is not None:
            self.transition_log.append(data)
        # from data, which holds the warm-up's exploration flag
        self.replay_buffer.extend(data if self.num_seeds == 1 else seed_columns(data.reshape(batch.shape), self.num_seeds))
        run.frames += frames
        agent.step_schedules(frames)
        if run.frames < cfg.collector.init_random_frames:
            return seed_metrics
        if agent.on_policy is not None and not self._pretraining():
            outputs = agent.on_policy(batch)
            run.on_policy_steps += len(outputs)
            seed_metrics[0] |= {f"{agent.on_policy.name}/{key}": value for key, value in mean_outputs(outputs)[0].items()}
        if self.replay_updates.loss_steps and len(self.replay_buffer) >= cfg.replay_buffer.batch_size:
            run.update_credit += frames * cfg.optim.utd_ratio
            for metrics, update_metrics in zip(seed_metrics, self.replay_updates(run, pretraining=self._pretraining())):
                metrics |= update_metrics
        return seed_metrics

    def _log_batch(self, data: TensorDictBase, seed_metrics: list[dict[str, float]], progress: TrainingProgress) -> None:
        for logger, rows, metrics in zip(self.loggers, data.reshape(self.num_seeds, -1), seed_metrics):
            done = rows.get(("next", "done")).squeeze(-1)
            if done.any():
                finished = rows.get(("next", "episode_reward"))[done].squeeze(-1)
                progress.add_returns(finished.tolist())
                metrics["train/reward"] = finished.mean().item()
                metrics["train/episode_length"] = rows.get(("next", "step_count"))[done].float().mean().item()
            for key, value in metrics.items():
                logger.log_scalar(key, value, step=self.run.frames)

    def evaluate(self) -> list[dict[str, float]]:
        """Evaluates the actor's mean action and logs ``eval/*``; returns each seed's result.

        The progress bar and the summary show the median over the seeds."""
        if self.robot_lease is not None:
            self.robot_lease.check_held("evaluate")
        results = evaluate_seeds(self.eval_env, self.agent.actor, episodes=self.cfg.eval.episodes,
                                 max_steps=self.cfg.env.max_episode_steps, num_seeds=self.num_seeds)
        for logger, result in zip(self.loggers, results):
            for key in ("reward", "reward_std", "episode_length", "terminated"):
                logger.log_scalar(f"eval/{key}", result[key], step=self.run.frames)
        self.run.last_eval = statistics.median(result["reward"] for result in results)
        self.run.last_eval_frames = self.run.frames
        return results

    # ---------------------------------------------------------------- loop
    def train(self) -> dict[str, Any]:
        """Runs until ``collector.total_frames`` frames, a stop signal, or divergence; returns a summary.

        SIGINT (Ctrl-C) and SIGTERM end the batch in hand (cutting its update loop short between two
        updates, the rest stays owed), write the checkpoint and return with ``"interrupted"`` set to
        the signal's name. A second signal exits at once, writing nothing: the last checkpoint written
        stays the newest. A non-finite loss or parameter raises :class:`DivergenceError` and writes
        nothing: the last checkpoint stays the last good one.
        """
        with self._stop:
            # which code computes the frames from here on (provenance.json; the report trusts only recorded code)
            # the run resumed from: the directory of its checkpoint (<run dir>/checkpoints/last.pt)
            resumed_run = None if self.cfg.resume is None else checkpoint_path(self.cfg.resume).parent.parent
            for seed_dir in self.seed_dirs:
                record_provenance(seed_dir, start_frame=self.run.frames, resumed_from=None if resumed_run is None
                                  else resumed_run / seed_dir.relative_to(self.run_dir))
            if self.robot_lease is not None:
                # the trainer's envs let go of the robot for the collector's worker: evaluate first
                if self.run.frames == 0:
                    self.evaluate()
                self.robot_lease.hand_over([self.env, self.eval_env])
            self._collector = self._make_collector()
            self.run.restore_runtime(self._collector_of_own_envs)
            try:
                # TorchRL's log lines (the replay storage's first allocation, ...) print above the bar, not into it
                with logging_redirect_tqdm(loggers=[logging.getLogger("torchrl")]):
                    return self._train()
            finally:
                self._stop_collector()

    def _stop_collector(self) -> None:
        if self._collector is not None:
            # TorchRL's shutdown raises the thread count by the number of workers: the run keeps num_threads
            with keep_num_threads(self.cfg.num_threads):
                self._collector.shutdown()
            self._collector = None

    def _train(self) -> dict[str, Any]:
        cfg, run, collector = self.cfg, self.run, self._collector
        total = frames_to_collect(frames=run.frames, total_frames=cfg.collector.total_frames,
                                  frames_per_batch=cfg.collector.frames_per_batch)
        progress = TrainingProgress(total=total, initial=run.frames, enabled=cfg.progress_bar)
        start, start_frames = time.perf_counter(), run.frames
        if run.frames == 0 and run.last_eval_frames is None:  # (a robot's worker: train() evaluated)
            self.evaluate()
        # a resumed run evaluates where the run it continues would have, even if that one stopped first
        next_eval = _next_multiple(cfg.eval.every_frames, run.last_eval_frames or 0)
        next_checkpoint = _next_multiple(cfg.checkpoint.every_frames, run.frames)
        # with a batch boundary every state is consistent; inside a batch's processing it is not
        consistent = True
        try:
            if run.update_credit >= 1:
                # a stop cut the last update loop short: make up what is owed on the same data
                consistent = False
                self.replay_updates(run, pretraining=self._pretraining())
                consistent = True
            batches = iter(collector) if collector is not None else iter(())
            # a stop skips the boundary tasks: a resumed run does them, after making up any owed updates
            while not self._stop.requested:
                # the boundary tasks of the batch just processed (or of the checkpoint resumed from)
                if next_eval and run.frames >= next_eval:
                    self.evaluate()
                    next_eval = _next_multiple(cfg.eval.every_frames, run.frames)
                if next_checkpoint and run.frames >= next_checkpoint:
                    self.save()
                    next_checkpoint = _next_multiple(cfg.checkpoint.every_frames, run.frames)
                if self._stop.requested:
                    break
                collect_start = time.perf_counter()
                # the collector closes its env as it yields the last batch, and TorchRL's batched env then
                # raises the process's thread count: the last updates and the last evaluation keep num_threads
                with keep_num_threads(cfg.num_threads):
                    data = next(batches, None)
                if data is None:
                    break
                consistent = False
                seed_metrics = self._process_batch(data, time.perf_counter() - collect_start)
                for metrics in seed_metrics:
                    metrics["train/fps"] = (run.frames - start_frames) / (time.perf_counter() - start)
                self._log_batch(data.reshape(-1), seed_metrics, progress)
                # the workers' copies of the policy (world model, value, MBAE's annealing) catch up
                collector.update_policy_weights_()
                consistent = True
                progress.advance(data.numel() // self.num_seeds, last_eval=run.last_eval)
            if not self._stop.requested and run.last_eval_frames != run.frames:
                if self.robot_lease is not None:
                    self._stop_collector()
                    self.robot_lease.take_back()
                    self.eval_env = self._make_eval_env()
                self.evaluate()
            progress.show(last_eval=run.last_eval)
            path = self.save()
        except DivergenceError as error:
            raise DivergenceError(f"training diverged: {error}; {self._last_good_checkpoint()}") from None
        except OSError as error:
            if error.errno not in WRITE_ERRNOS:
                raise
            # the checkpoint would meet the same disk: the last one written stays the newest
            raise OutputError(f"cannot write {error.filename or 'the run outputs'}: {error.strerror}; "
                              f"{self._last_good_checkpoint()}") from None
        except BaseException:
            # whatever stopped training between batches, keep what was learned and collected up to here
            if consistent:
                self.save(at_batch_boundary=False)
            raise
        finally:
            progress.close()
        elapsed = time.perf_counter() - start
        return {
            "frames": run.frames,
            "updates": run.updates,
            "on_policy_steps": run.on_policy_steps,
            "eval_reward": run.last_eval,
            "fps": (run.frames - start_frames) / max(elapsed, 1e-9),
            "seconds": elapsed,
            "interrupted": self._stop.requested,
            "stopped_by": self._stop.signal_name,
            "checkpoint": str(path),
            "run_dir": str(self.run_dir),
        }

    def _last_good_checkpoint(self) -> str:
        if self._last_checkpoint is not None:
            path, frames = self._last_checkpoint
            return f"the last good checkpoint is {path} (frame {frames}), and it was kept"
        if self.cfg.resume:
            return f"no checkpoint was written; the run resumed from {checkpoint_path(self.cfg.resume)} is intact"
        return "no checkpoint was written before it"


def train(cfg: DictConfig, run_dir: str | Path) -> dict[str, Any]:
    """Builds a :class:`Trainer` and runs it."""
    return Trainer(cfg, run_dir).train()
