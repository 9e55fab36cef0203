"""The training loop: collect, store, update, evaluate, log, checkpoint."""
from __future__ import annotations

import functools
import logging
import os
import random
import time
from collections import defaultdict, deque
from pathlib import Path
from typing import Any

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf
from tensordict import TensorDictBase
from torchrl.collectors import BaseCollector
from torchrl.envs import TransformedEnv
from torchrl.envs.utils import ExplorationType
from tqdm import tqdm
from tqdm.contrib.logging import logging_redirect_tqdm

from torchrl_mbae.pipeline.agent import Agent
from torchrl_mbae.pipeline.builders import make_agent
from torchrl_mbae.pipeline.builders.common import make_replay_buffer
from torchrl_mbae.pipeline.checkpoint import (
    config_changes,
    load_checkpoint,
    load_modules,
    non_finite_entries,
    rng_state,
    save_checkpoint,
    set_rng_state,
    tensordict_from_state,
    tensordict_state,
)
from torchrl_mbae.pipeline.collector import make_collector
from torchrl_mbae.pipeline.config import CHECKPOINT_NAME, ConfigError, checkpoint_path, robot_port, validate_config
from torchrl_mbae.pipeline.env import make_env, observation_norm_stats
from torchrl_mbae.pipeline.evaluate import evaluate
from torchrl_mbae.pipeline.guard import DivergenceError, DivergenceGuard
from torchrl_mbae.pipeline.logger import drop_rows_after, make_logger
from torchrl_mbae.pipeline.provenance import record_provenance
from torchrl_mbae.pipeline.replay_state import load_replay_state, replay_state
from torchrl_mbae.pipeline.schema import TrainConfig
from torchrl_mbae.pipeline.stop import StopSignals
from torchrl_mbae.pipeline.threads import keep_num_threads
from torchrl_mbae.pipeline.transition_log import TransitionLog

__all__ = ["Trainer", "train", "RESUME_MAY_CHANGE"]

# the eval env's seed is offset so that evaluation never replays the training episodes
_EVAL_SEED_OFFSET = 10_000

#: The config keys (and key prefixes) a resumed run may set differently from the run it resumes:
#: how long it runs, how it reports, how often it evaluates and checkpoints. They change no
#: learning, so the guarantee of docs/guide.md ("Reliability") holds across them.
RESUME_MAY_CHANGE = (
    "collector.total_frames",
    "eval",
    "checkpoint",
    "logger",
    "progress_bar",
    "num_threads",
    "resume",
    "resume_force",
    "init_from",
    "guard",
)


def _generator(env) -> torch.Generator | None:
    """The torch generator of a pure-torch env (the particle world), whose draws a resume continues."""
    # read from the instance dict, since batched envs forward unknown attributes to closed workers
    generator = vars(env.base_env).get("rng")
    return generator if isinstance(generator, torch.Generator) else None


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
        # a robot on a real port that a worker drives: the trainer's envs let go of it before the worker
        # starts, and the eval env takes it back once the worker has stopped (config.robot_port's rules)
        self._robot_port = robot_port(cfg)
        self.run_dir = Path(run_dir)
        torch.set_num_threads(cfg.num_threads)
        # every global RNG a library may draw from (the pipeline's own draws are torch's)
        torch.manual_seed(cfg.seed)
        np.random.seed(cfg.seed)
        random.seed(cfg.seed)
        resume = load_checkpoint(checkpoint_path(cfg.resume)) if cfg.resume else None
        init = load_checkpoint(checkpoint_path(cfg.init_from)) if cfg.init_from else None
        if resume is not None and not cfg.resume_force:
            self._check_resumable(resume["config"])
        if resume is not None and cfg.collector.total_frames < resume["frames"]:
            raise ConfigError(
                f"collector.total_frames={cfg.collector.total_frames} is below the {resume['frames']} frames of the "
                f"checkpoint resumed (resume={cfg.resume}): a resumed run continues to a larger collector.total_frames"
            )
        saved = resume or init
        self.env = make_env(
            cfg.env,
            num_envs=cfg.collector.num_envs,
            seed=cfg.seed,
            device=cfg.device,
            obs_stats=saved["obs_stats"] if saved else None,
        )
        self.eval_env = self._make_eval_env()
        self.agent: Agent = make_agent(cfg, self.env)
        self._env_generator = _generator(self.env)
        self._eval_env_generator = _generator(self.eval_env)
        self.guard = DivergenceGuard(
            check_parameters_every=cfg.guard.check_params_every,
            collapse_updates=cfg.guard.collapse_updates,
        )
        self.replay_buffer = make_replay_buffer(cfg)
        self.transition_log = (
            TransitionLog(self.run_dir / "transitions") if cfg.replay_buffer.transition_log else None
        )
        if self.transition_log is not None and len(self.transition_log) and resume is None:
            raise ConfigError(
                f"{self.transition_log.directory} already holds {len(self.transition_log)} batches of an earlier run, "
                f"which a new run would add to: resume it (resume={self.run_dir}) or choose another hydra.run.dir"
            )
        self.frames = 0
        # replay updates (every learner's world model; the off-policy learners' own steps too), and an
        # on-policy learner's optimisation steps on its collected batches
        self.updates = 0
        self.on_policy_steps = 0
        # updates owed to the collected frames (optim.utd_ratio): a fraction, or more after a stop
        # that cut an update loop short
        self.update_credit = 0.0
        self.last_eval: float | None = None
        self.last_eval_frames: int | None = None
        # what the collector needs restored once it exists: RNG states, env generators, the env's carrier
        self._pending_runtime: dict[str, Any] | None = None
        self._collector: BaseCollector | None = None
        self._stop = StopSignals()
        self._last_checkpoint: tuple[Path, int] | None = None
        # a resumed run's env carrier, kept for a checkpoint written without a collector (no frames left)
        self._resumed_carrier: dict[str, Any] | None = None
        if resume is not None:
            self._load_state(resume)
            if Path(cfg.resume).resolve() == self.run_dir.resolve():
                # resumed in its own directory: what it logged after the checkpoint is logged again
                drop_rows_after(self.run_dir / cfg.logger.exp_name, self.frames)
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

    def _make_eval_env(self) -> TransformedEnv:
        cfg = self.cfg
        return make_env(cfg.env, num_envs=cfg.eval.num_envs, seed=cfg.seed + _EVAL_SEED_OFFSET, device=cfg.device,
                        obs_stats=observation_norm_stats(self.env))

    def _check_resumable(self, saved_config: dict[str, Any]) -> None:
        current = OmegaConf.to_container(self.cfg, resolve=True)
        schema_defaults = OmegaConf.to_container(OmegaConf.structured(TrainConfig))
        changes = config_changes(saved_config, current, may_change=RESUME_MAY_CHANGE, defaults=schema_defaults)
        if changes:
            more = [change.partition(":")[0] for change in changes[4:]]
            shown = "; ".join(changes[:4]) + (f"; and in {', '.join(more)}" if more else "")
            raise ConfigError(
                f"resume={self.cfg.resume}: the config differs from the checkpoint's in {shown}. On resume only "
                f"{', '.join(RESUME_MAY_CHANGE)} may change; resume_force=true resumes anyway"
            )

    # ---------------------------------------------------------------- state
    def state_dict(self, *, at_batch_boundary: bool = True) -> dict[str, Any]:
        """Everything a resumed run needs to continue where this one is.

        Only at a batch boundary does it hold the collector's carrier (the envs' state between two
        steps, for an env whose state lives in the tensordict), which lets a resumed run continue
        the very episodes in progress.
        """
        carrier = self._resumed_carrier if self._collector is None else None
        if at_batch_boundary and self._collector_holds_envs and self._env_generator is not None:
            # the collector keeps the envs' current step and its trajectory counter privately
            carrier = {
                "tensordict": tensordict_state(self._collector._carrier),
                "traj_pool": self._collector._traj_pool.state_dict() if self._collector.track_traj_ids else None,
            }
        return {
            "frames": self.frames,
            "updates": self.updates,
            "on_policy_steps": self.on_policy_steps,
            "update_credit": self.update_credit,
            "last_eval_frames": self.last_eval_frames,
            "modules": {name: module.state_dict() for name, module in self.agent.modules.items()},
            "optimizers": {name: step.optimizer.state_dict() for name, step in self.agent.loss_steps.items()},
            # a hard target update counts the updates since its last copy
            "target_updaters": {
                name: step.target_updater.counter
                for name, step in self.agent.loss_steps.items()
                if hasattr(step.target_updater, "counter")
            },
            # with a transition log the rows are on disk already: the checkpoint holds the buffer's cursor and
            # points at the log, by its place in the run directory (which may be moved) and its batch count
            "replay_buffer": replay_state(self.replay_buffer, with_rows=self.transition_log is None),
            "transition_log": None if self.transition_log is None else {
                "path": os.path.relpath(self.transition_log.directory, self.run_dir),
                "batches": len(self.transition_log),
            },
            "obs_stats": observation_norm_stats(self.env),
            "rng": rng_state(),
            "env_rng": self._env_generator.get_state() if self._env_generator is not None else None,
            "eval_env_rng": self._eval_env_generator.get_state() if self._eval_env_generator is not None else None,
            "carrier": carrier,
            "config": OmegaConf.to_container(self.cfg, resolve=True),
        }

    @property
    def _collector_holds_envs(self) -> bool:
        # a single-process collector steps the trainer's own envs; the multi-worker kinds step theirs in
        # the workers, so a run resumed with them starts new episodes
        return self._collector is not None and self.cfg.collector.kind == "single"

    def _load_state(self, state: dict[str, Any]) -> None:
        load_modules(self.agent.modules, state, self.agent.modules)
        for name, step in self.agent.loss_steps.items():
            step.optimizer.load_state_dict(state["optimizers"][name])
        for name, counter in state.get("target_updaters", {}).items():
            self.agent.loss_steps[name].target_updater.counter = counter
        if state["transition_log"] is None:
            load_replay_state(self.replay_buffer, state["replay_buffer"], capacity=self.cfg.replay_buffer.size)
        else:
            self._restore_from_log(state)
        self.frames = state["frames"]
        self.updates = state["updates"]
        self.on_policy_steps = state.get("on_policy_steps", 0)  # not in checkpoints before 2026-12-21
        self.update_credit = state["update_credit"]
        self.last_eval_frames = state.get("last_eval_frames", self.frames)
        # building the collector resets the envs and may draw random numbers: these wait for it
        self._pending_runtime = {key: state.get(key) for key in ("rng", "env_rng", "eval_env_rng", "carrier")}
        self._resumed_carrier = state.get("carrier")
        self._restore_runtime()

    def _restore_from_log(self, state: dict[str, Any]) -> None:
        """The replay buffer from the transition log of the run resumed, exactly as it was at the checkpoint;
        this run's log holds the same batches after it (the log's own, truncated, or a copy)."""
        saved, capacity = state["transition_log"], self.cfg.replay_buffer.size
        if isinstance(saved, str):
            # a checkpoint from before the log's place and count were saved: its absolute path, every batch
            source, batches = TransitionLog.existing(saved), None
        else:
            batches = saved["batches"]
            source = TransitionLog.existing(Path(self.cfg.resume) / saved["path"], batches=batches)
        if self.transition_log is not None:
            if self.transition_log.directory.resolve() == source.directory.resolve():
                # the batches a killed run logged after its checkpoint are collected again
                self.transition_log.truncate(batches)
            else:
                self.transition_log.copy_from(source, batches)
        rows = source.load(max_frames=capacity, batches=batches)
        if rows is None:
            return
        rows = rows[-capacity:]
        if isinstance(saved, str) or state["replay_buffer"] is None:
            self.replay_buffer.extend(rows)
        else:
            load_replay_state(self.replay_buffer, state["replay_buffer"], capacity=capacity, log_rows=rows,
                              rows_before=state["frames"] - rows.numel())

    def _restore_runtime(self) -> None:
        """Restores the RNG states, the envs' generators and the collector's carrier of a resumed checkpoint."""
        runtime = self._pending_runtime
        set_rng_state(runtime["rng"])
        for generator, saved in ((self._env_generator, runtime["env_rng"]), (self._eval_env_generator, runtime["eval_env_rng"])):
            if generator is not None and saved is not None:
                generator.set_state(saved)
        carrier = runtime["carrier"]
        if self._collector_holds_envs and carrier is not None:
            self._collector._carrier.update(tensordict_from_state(carrier["tensordict"]))
            if carrier["traj_pool"] is not None and self._collector.track_traj_ids:
                self._collector._traj_pool.load_state_dict(carrier["traj_pool"])

    def save(self, *, at_batch_boundary: bool = True) -> Path:
        """Writes the checkpoint ``<run dir>/checkpoints/last.pt``, unless the state holds a NaN or an inf.

        A non-finite state raises :class:`DivergenceError` and leaves the last checkpoint in place.
        """
        path = self.run_dir / "checkpoints" / CHECKPOINT_NAME
        state = self.state_dict(at_batch_boundary=at_batch_boundary)
        # every float in it: the networks and optimisers, the observation statistics, the replay, the carrier
        bad = non_finite_entries(state)
        if bad:
            raise DivergenceError(
                f"{bad[0]} is non-finite at frame {self.frames} (update {self.updates}) "
                f"({len(bad)} non-finite tensors: {', '.join(bad[:6])}{', ...' if len(bad) > 6 else ''})"
            )
        save_checkpoint(path, state)
        self._last_checkpoint = (path, self.frames)
        return path

    # ---------------------------------------------------------------- loop
    def _make_collector(self) -> BaseCollector | None:
        """The collector for the frames still to collect (``None`` if there are none)."""
        cfg, collector_cfg = self.cfg, self.cfg.collector
        if self.frames >= collector_cfg.total_frames:
            return None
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

    def _update(self) -> dict[str, float]:
        """Runs the whole updates the credit holds; a stop request ends them between two updates,
        and what was not run stays owed in the credit (and so in the checkpoint)."""
        outputs: dict[str, list[TensorDictBase]] = defaultdict(list)
        pretraining = self._pretraining()
        # an on-policy learner's step runs on the collected batch (_on_policy_update), not on replay
        on_policy_name = self.agent.on_policy.name if self.agent.on_policy is not None else None
        default_rows = self.cfg.replay_buffer.batch_size
        while self.update_credit >= 1 and not self._stop.requested:
            due = {
                name: step
                for name, step in self.agent.loss_steps.items()
                if name != on_policy_name
                and self.updates % step.every == 0
                and not (pretraining and name in self.agent.agent_steps)
            }
            rows = {name: step.batch_size or default_rows for name, step in due.items()}
            # one sample serves every due step: its first rows are a uniform sample of their own
            batch = self.replay_buffer.sample(max(rows.values())) if due else None
            for name, step in due.items():
                output = step(batch if rows[name] == batch.numel() else batch[: rows[name]])
                self.guard.check_losses(name, output, frames=self.frames, updates=self.updates + 1)
                outputs[name].append(output)
            self.updates += 1
            self.update_credit -= 1
            if self.guard.parameters_due(self.updates):
                self.guard.check_parameters(self.agent.modules, frames=self.frames, updates=self.updates)
        return {
            f"{name}/{key}": value
            for name, step_outputs in outputs.items()
            for key, value in _mean_outputs(step_outputs).items()
        }

    def _pretraining(self) -> bool:
        return self.cfg.mbae.enabled and self.frames < self.cfg.world_model.pretrain_frames

    def _on_policy_update(self, data: TensorDictBase) -> dict[str, float]:
        """An on-policy learner's epochs over the batch just collected (``[envs, time]``)."""
        on_policy = self.agent.on_policy
        if on_policy is None or self._pretraining():
            return {}
        outputs = on_policy(data)
        self.on_policy_steps += len(outputs)
        return {f"{on_policy.name}/{key}": value for key, value in _mean_outputs(outputs).items()}

    def _exploration_metrics(self, data: TensorDictBase) -> dict[str, float]:
        """The exploration gate's temperature and share of exploring actions; MBAE's share of the
        batch's actions, its step and its fallbacks, and the world model's error on this batch, which
        it has not been trained on yet."""
        metrics = {}
        if self.agent.gate is not None:
            metrics["explore/temperature"] = self.agent.gate.temperature.item()
            metrics["explore/exploratory_fraction"] = data.get("exploratory").float().mean().item()
        mbae = self.agent.mbae
        if mbae is None:
            return metrics
        metrics |= {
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

    def _process_batch(self, batch: TensorDictBase, collect_time: float) -> None:
        """Stores a collected ``[envs, time]`` batch, runs the updates it is owed and logs."""
        cfg = self.cfg
        data = batch.reshape(-1)
        if self.agent.gate is not None and self.frames < cfg.collector.init_random_frames:
            # the collector's uniformly random warm-up actions explore too (the policy did not run)
            data.set("exploratory", torch.ones(*data.shape, 1, dtype=torch.bool, device=data.device))
        metrics = {"train/collect_fps": data.numel() / max(collect_time, 1e-9)}
        metrics.update(self._exploration_metrics(data))
        if self.transition_log is not None:
            self.transition_log.append(data)
        self.replay_buffer.extend(data)
        self.frames += data.numel()
        for annealed in (self.agent.gate, self.agent.mbae):
            if annealed is not None:
                annealed.step(data.numel())
        warm = self.frames >= cfg.collector.init_random_frames
        if warm:
            metrics.update(self._on_policy_update(batch))
        replay_steps = len(self.agent.loss_steps) - (self.agent.on_policy is not None)
        if warm and replay_steps and len(self.replay_buffer) >= cfg.replay_buffer.batch_size:
            self.update_credit += data.numel() * cfg.optim.utd_ratio
            metrics.update(self._timed_update())
        metrics["train/fps"] = (self.frames - self._run_start_frames) / (time.perf_counter() - self._run_start)
        self._log_batch(data, metrics)

    def _timed_update(self) -> dict[str, float]:
        updates_before, update_start = self.updates, time.perf_counter()
        metrics = self._update()
        if self.updates > updates_before:
            metrics["train/updates_per_s"] = (self.updates - updates_before) / max(time.perf_counter() - update_start, 1e-9)
        return metrics

    def evaluate(self) -> dict[str, float]:
        """Evaluates the actor's mean action and logs ``eval/*``."""
        if self._robot_port is not None and self._collector is not None:
            raise RuntimeError(f"the collector's worker holds the robot on {self._robot_port}: the trainer "
                               "evaluates only before the worker starts and after it stops")
        result = evaluate(
            self.eval_env,
            self.agent.actor,
            episodes=self.cfg.eval.episodes,
            max_steps=self.cfg.env.max_episode_steps,
        )
        for key in ("reward", "reward_std", "episode_length", "terminated"):
            self.logger.log_scalar(f"eval/{key}", result[key], step=self.frames)
        self.last_eval = result["reward"]
        self.last_eval_frames = self.frames
        return result

    def train(self) -> dict[str, Any]:
        """Runs until ``collector.total_frames`` frames, a stop signal, or divergence; returns a summary.

        SIGINT (Ctrl-C) and SIGTERM end the batch in hand (cutting its update loop short between two
        updates, the rest stays owed), write the checkpoint and return with ``"interrupted"`` set to
        the signal's name. A second signal exits at once, writing nothing: the last checkpoint written stays
        the newest. A non-finite loss or parameter
        raises :class:`DivergenceError` and writes nothing: the last checkpoint stays the last good one.
        """
        with self._stop:
            # which code computes the frames from here on (provenance.json; the report trusts only recorded code)
            record_provenance(self.run_dir, start_frame=self.frames, resumed_from=self.cfg.resume)
            if self._robot_port is not None:
                if self.frames == 0:
                    self.evaluate()
                self._release_robot()
            self._collector = self._make_collector()
            if self._pending_runtime is not None:
                self._restore_runtime()
                self._pending_runtime = None
            try:
                # TorchRL's log lines (the replay storage's first allocation, ...) print above the bar, not into it
                with logging_redirect_tqdm(loggers=[logging.getLogger("torchrl")]):
                    return self._train(self._collector)
            finally:
                if self._collector is not None:
                    with keep_num_threads(self.cfg.num_threads):
                        self._collector.shutdown()
                self._collector = None

    def _release_robot(self) -> None:
        """Closes the trainer's envs, and with them its hold on the robot's port, for the worker to open."""
        from torchrl_mbae_envs.membrane.robot_registry import is_open

        self.env.close()
        self.eval_env.close()
        if is_open(self._robot_port):
            raise RuntimeError(f"another env of this process still holds the robot on {self._robot_port}, which "
                               f"the collector's worker is to open: close it first")

    def _take_back_robot(self) -> None:
        """Stops the collector's worker, which lets go of the robot, and opens the eval env on it again."""
        if self._collector is not None:
            # TorchRL's shutdown raises the thread count by the number of workers: the evaluation keeps num_threads
            with keep_num_threads(self.cfg.num_threads):
                self._collector.shutdown()
            self._collector = None
        self.eval_env = self._make_eval_env()

    def _train(self, collector: BaseCollector | None) -> dict[str, Any]:
        cfg = self.cfg
        progress = tqdm(
            total=cfg.collector.total_frames,
            initial=self.frames,
            unit="frames",
            disable=not cfg.progress_bar,
            dynamic_ncols=True,
        )
        start = self._run_start = time.perf_counter()
        start_frames = self._run_start_frames = self.frames
        if self.frames == 0 and self.last_eval_frames is None:  # (a robot's worker: train() evaluated)
            self.evaluate()
        # a resumed run evaluates where the run it continues would have, even if that one stopped first
        next_eval = self._next_multiple(cfg.eval.every_frames, self.last_eval_frames or 0)
        next_checkpoint = self._next_multiple(cfg.checkpoint.every_frames, self.frames)
        # with a batch boundary every state is consistent; inside a batch's processing it is not
        consistent = True
        try:
            if self.update_credit >= 1:
                # a stop cut the last update loop short: make up what is owed on the same data
                consistent = False
                self._timed_update()
                consistent = True
            batches = iter(collector) if collector is not None else iter(())
            # a stop skips the boundary tasks: a resumed run does them, after making up any owed updates
            while not self._stop.requested:
                # the boundary tasks of the batch just processed (or of the checkpoint resumed from)
                if next_eval and self.frames >= next_eval:
                    self.evaluate()
                    next_eval = self._next_multiple(cfg.eval.every_frames, self.frames)
                if next_checkpoint and self.frames >= next_checkpoint:
                    self.save()
                    next_checkpoint = self._next_multiple(cfg.checkpoint.every_frames, self.frames)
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
                self._process_batch(data, time.perf_counter() - collect_start)
                # the workers' copies of the policy (world model, value, MBAE's annealing) catch up
                collector.update_policy_weights_()
                consistent = True
                progress.update(data.numel())
                progress.set_postfix(self._postfix(), refresh=False)
            if not self._stop.requested and self.last_eval_frames != self.frames:
                if self._robot_port is not None:
                    self._take_back_robot()
                self.evaluate()
            # the bar's last line shows the last evaluation
            progress.set_postfix(self._postfix(), refresh=False)
            path = self.save()
        except DivergenceError as error:
            raise DivergenceError(f"training diverged: {error}; {self._last_good_checkpoint()}") from None
        except BaseException:
            # whatever stopped training between batches, keep what was learned and collected up to here
            if consistent:
                self.save(at_batch_boundary=False)
            raise
        finally:
            progress.close()
        stopped_by = self._stop.signal_name
        elapsed = time.perf_counter() - start
        return {
            "frames": self.frames,
            "updates": self.updates,
            "on_policy_steps": self.on_policy_steps,
            "eval_reward": self.last_eval,
            "fps": (self.frames - start_frames) / max(elapsed, 1e-9),
            "seconds": elapsed,
            "interrupted": stopped_by is not None,
            "stopped_by": stopped_by,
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

    @staticmethod
    def _next_multiple(every: int, frames: int) -> int:
        """The first multiple of ``every`` after ``frames`` (0 when ``every`` is 0: never)."""
        return (frames // every + 1) * every if every else 0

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
