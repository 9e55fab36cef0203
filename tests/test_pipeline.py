"""The Hydra pipeline end to end: train.py, evaluation logs, checkpoints, resume, Ctrl-C, bad configs."""
import csv
import json
import os
import signal
import subprocess
import sys
import time
from collections import defaultdict
from pathlib import Path

import pytest
import torch

from torchrl_mbae.pipeline.config import ConfigError, compose_config, validate_config
from torchrl_mbae.pipeline.loss_step import LossStep
from torchrl_mbae.pipeline.trainer import Trainer

from conftest import short_run

REPO = Path(__file__).resolve().parents[1]
SHORT = short_run()


def read_scalar(run_dir: Path, name: str) -> list[tuple[int, float]]:
    with open(run_dir / "logs" / "scalars" / f"{name}.csv") as file:
        return [(int(step), float(value)) for step, value in csv.reader(file)]


def run_train_cli(*overrides: str, timeout: float = 300) -> subprocess.CompletedProcess:
    env = {**os.environ, "RL_WARNINGS": "0"}
    return subprocess.run(
        [sys.executable, str(REPO / "train.py"), *overrides],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def test_train_cli_trains_and_writes_eval_reward(tmp_path):
    result = run_train_cli(*SHORT, f"hydra.run.dir={tmp_path}")
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout[result.stdout.index("{"):])
    assert summary["frames"] == 1500 and not summary["interrupted"]
    rewards = read_scalar(tmp_path, "eval/reward")
    assert [step for step, _ in rewards] == [0, 500, 1000, 1500]
    assert all(value < 0 for _, value in rewards)
    # beside the return: its spread, the episodes' length and the share that ended by termination
    assert [step for step, _ in read_scalar(tmp_path, "eval/episode_length")] == [0, 500, 1000, 1500]
    assert all(0.0 <= value <= 1.0 for _, value in read_scalar(tmp_path, "eval/terminated"))
    # training returns, losses and throughput are logged too
    for name in ("train/reward", "cacla/loss_actor", "cacla/loss_value", "cacla/positive_td_fraction", "train/fps"):
        assert read_scalar(tmp_path, name), name
    assert (tmp_path / "checkpoints" / "last.pt").is_file()


def test_resume_continues_from_the_checkpoint_with_the_replay_buffer(tmp_path):
    first_dir, second_dir = tmp_path / "first", tmp_path / "second"
    first = Trainer(compose_config(SHORT), first_dir)
    first.train()
    saved = torch.load(first_dir / "checkpoints" / "last.pt", weights_only=False)
    assert saved["frames"] == 1500

    resumed = Trainer(compose_config([*SHORT, "collector.total_frames=2500", f"resume={first_dir}"]), second_dir)
    assert resumed.run.frames == 1500 and resumed.run.updates == first.run.updates
    assert len(resumed.replay_buffer) == 1500
    stored = first.replay_buffer.storage.get(torch.arange(1500))
    restored = resumed.replay_buffer.storage.get(torch.arange(1500))
    assert torch.equal(stored["observation"], restored["observation"])
    assert torch.equal(stored["action"], restored["action"])
    for name, parameter in first.agent.actor.named_parameters():
        assert torch.equal(parameter, dict(resumed.agent.actor.named_parameters())[name])
    # the random-action warm-up is not repeated
    assert resumed._make_collector().init_random_frames in (0, None)

    summary = resumed.train()
    assert summary["frames"] == 2500 and len(resumed.replay_buffer) == 2500
    steps = [step for step, _ in read_scalar(second_dir, "eval/reward")]
    assert steps[0] > 1500 and steps[-1] == 2500


def test_a_checkpoint_from_before_a_new_key_resumes_at_its_default(tmp_path):
    run = tmp_path / "run"
    first_leg = [*SHORT, "mbae=off", "collector.init_random_frames=250"]
    Trainer(compose_config([*first_leg, "collector.total_frames=500"]), run).train()
    # a checkpoint written before world_model.batch_size existed (and before checkpoints had a digest)
    checkpoint = run / "checkpoints" / "last.pt"
    saved = torch.load(checkpoint, weights_only=False)
    del saved["config"]["world_model"]["batch_size"], saved["sha256"]
    torch.save(saved, checkpoint)
    resumed = Trainer(compose_config([*first_leg, f"resume={run}"]), tmp_path / "resumed")
    assert resumed.run.frames == 500
    with pytest.raises(ConfigError, match=r"differs from the checkpoint's in world_model.batch_size: '<absent>' -> 64"):
        Trainer(compose_config([*first_leg, "world_model.batch_size=64", f"resume={run}"]), tmp_path / "other")


def test_init_from_loads_the_modules_only(tmp_path):
    first = Trainer(compose_config(SHORT), tmp_path / "first")
    first.train()
    started = Trainer(compose_config([*SHORT, f"init_from={tmp_path / 'first'}"]), tmp_path / "second")
    assert started.run.frames == 0 and len(started.replay_buffer) == 0
    for (name, trained), (_, loaded) in zip(first.agent.value.named_parameters(), started.agent.value.named_parameters()):
        assert torch.equal(trained, loaded), name
    first_env_norm = first.env.transform[-1]
    assert torch.equal(first_env_norm.loc, started.env.transform[-1].loc)


@pytest.mark.parametrize("stop_signal", [signal.SIGINT, signal.SIGTERM])
def test_a_stop_signal_writes_a_checkpoint_and_exits_with_its_status(tmp_path, stop_signal):
    # SIGTERM is what timeout, SLURM preemption and docker stop send
    env = {**os.environ, "RL_WARNINGS": "0"}
    overrides = [o for o in SHORT if not o.startswith("collector.total_frames")]
    process = subprocess.Popen(
        [sys.executable, str(REPO / "train.py"), *overrides, "collector.total_frames=10_000_000",
         "checkpoint.every_frames=0", "eval.every_frames=0", f"hydra.run.dir={tmp_path}"],
        cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    # wait until training has logged its first batch, then interrupt
    deadline = time.monotonic() + 240
    while not (tmp_path / "logs" / "scalars" / "train" / "fps.csv").exists():
        assert process.poll() is None, process.communicate()
        assert time.monotonic() < deadline, "training never started"
        time.sleep(0.2)
    process.send_signal(stop_signal)
    stdout, stderr = process.communicate(timeout=120)
    # a stopped run is not a finished one: the status says which signal stopped it
    assert process.returncode == 128 + stop_signal, stderr
    summary = json.loads(stdout[stdout.index("{"):])
    assert summary["interrupted"] and summary["stopped_by"] == stop_signal.name
    assert 0 < summary["frames"] < 10_000_000
    assert f"stopped by {stop_signal.name} at frame {summary['frames']}" in stderr
    resumed = Trainer(compose_config([*SHORT, f"resume={tmp_path}"]), tmp_path / "resumed")
    # nothing collected before the interrupt is lost
    assert resumed.run.frames == summary["frames"] and len(resumed.replay_buffer) == summary["frames"]


@pytest.mark.parametrize(
    "overrides, message",
    [
        (["collector.total_frames=-5"], "collector.total_frames=-5 is invalid: must be a positive integer"),
        (["collector.init_random_frames=-1"], "collector.init_random_frames=-1 is invalid"),
        (["replay_buffer.batch_size=512", "replay_buffer.size=100"],
         "replay_buffer.batch_size=512 is invalid: must not exceed replay_buffer.size=100"),
        (["resume=/nonexistent/run"], "resume='/nonexistent/run' is invalid: no such file or directory"),
        (["collector.frames_per_batch=1001"], "must be a multiple of collector.num_envs=10"),
        (["algo.weighting=adv"], "algo.weighting='adv' is invalid: must be one of none, td, var"),
        (["env.backend=unity"], "env.backend='unity' is invalid: must be one of particle, gym, dmc"),
        (["optim.actor_lr=0"], "optim.actor_lr=0.0 is invalid: must be a finite positive number"),
        (["mbae.p=1.5"], "mbae.p=1.5 is invalid: must be a finite number in [0, 1]"),
        (["mbae.normalize=unit"], "mbae.normalize='unit' is invalid: must be one of std, l2, none"),
        (["world_model.noise_dim=0"], "world_model.noise_dim=0 is invalid: must be a positive integer"),
        (["world_model.batch_size=0"], "world_model.batch_size=0 is invalid: must be a positive integer"),
        (["world_model.batch_size=512", "replay_buffer.size=100", "replay_buffer.batch_size=32"],
         "world_model.batch_size=512 is invalid: must not exceed replay_buffer.size=100"),
    ],
)
def test_bad_config_is_rejected_with_one_clear_line(overrides, message):
    with pytest.raises(ConfigError) as error:
        validate_config(compose_config(overrides))
    assert message in str(error.value) and "\n" not in str(error.value)


@pytest.fixture
def pty_port():
    """A serial port that exists and that nothing answers (the checks below open nothing)."""
    leader, follower = os.openpty()
    yield os.ttyname(follower)
    os.close(leader)
    os.close(follower)


@pytest.mark.parametrize(
    "overrides, message",
    [
        (["eval.every_frames=512"], "eval.every_frames=512 is invalid with collector.kind=multi_async and "
         "env.port={port!r}: the worker holds the robot's port for the whole run, so the trainer can evaluate "
         "only before and after it; use eval.every_frames=0 (evaluate at the start and the end), env.port=emulator "
         "or collector.kind=single"),
        (["collector.kind=multi_sync", "collector.num_workers=2"], "collector.num_workers=2 is invalid with "
         "collector.kind=multi_sync and env.port={port!r}: one robot on one serial port takes one worker; use "
         "collector.num_workers=1 or env.port=emulator"),
        (["eval.every_frames=512", "env.port=emulator"], None),
        (["eval.every_frames=512", "collector.kind=single"], None),
        ([], None),
    ],
)
def test_a_robot_in_a_worker_process_is_checked_before_its_port_is_opened(overrides, message, pty_port):
    cfg = compose_config(["env=membrane_hw_target", f"env.port={pty_port}", "collector.kind=multi_async",
                          "eval.every_frames=0", *overrides])
    if message is None:
        validate_config(cfg)
        return
    with pytest.raises(ConfigError) as error:
        validate_config(cfg)
    assert str(error.value) == message.format(port=pty_port)


def test_resume_dir_without_a_checkpoint_is_rejected(tmp_path):
    with pytest.raises(ConfigError, match="no checkpoint at"):
        validate_config(compose_config([f"resume={tmp_path}"]))


def test_unknown_env_name_lists_the_options():
    with pytest.raises(ConfigError, match=r"env='partcle' is invalid: must be one of .*particle"):
        compose_config(["env=partcle"])


@pytest.mark.parametrize(
    "overrides, message",
    [
        (["env=partcle"], "config error: env='partcle' is invalid: must be one of"),
        (["collector.total_frames=-5"], "config error: collector.total_frames=-5 is invalid"),
    ],
)
def test_cli_fails_before_any_work_with_one_line(tmp_path, overrides, message):
    assert_fails_before_any_work_with_one_line(tmp_path, overrides, message)


def assert_fails_before_any_work_with_one_line(run_dir: Path, overrides: list[str], message: str) -> None:
    result = run_train_cli(*overrides, f"hydra.run.dir={run_dir}")
    assert result.returncode != 0
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert lines == [lines[0]] and message in lines[0]
    assert not (run_dir / "checkpoints").exists() and not (run_dir / "logs").exists()


def test_cli_rejects_evaluation_while_a_worker_holds_the_robot_s_port(tmp_path, pty_port):
    assert_fails_before_any_work_with_one_line(
        tmp_path, ["env=membrane_hw_target", f"env.port={pty_port}", "collector.kind=multi_async"],
        f"config error: eval.every_frames=2560 is invalid with collector.kind=multi_async and env.port={pty_port!r}")


def test_updates_follow_the_update_to_data_ratio(tmp_path):
    overrides = [*SHORT, "optim.utd_ratio=0.05", "mbae=off", "collector.init_random_frames=1000"]
    trainer = Trainer(compose_config(overrides), tmp_path)
    trainer.train()
    # updates start with the batch that completes the warm-up: 2 batches of 500 frames at 0.05
    assert trainer.run.updates == 50


def test_the_world_model_trains_every_other_update_on_its_own_batch_size(tmp_path, monkeypatch):
    overrides = [*SHORT, "mbae=on", "optim.utd_ratio=0.05", "collector.init_random_frames=1000",
                 "world_model.every=2", "world_model.batch_size=96"]
    trainer = Trainer(compose_config(overrides), tmp_path)
    rows_by_step, sampled = defaultdict(list), []
    names = {id(step): name for name, step in trainer.agent.loss_steps.items()}
    step_call, sample = LossStep.__call__, trainer.replay_buffer.sample

    def recording_step(self, batch):
        rows_by_step[names[id(self)]].append(batch.numel())
        return step_call(self, batch)

    def recording_sample(batch_size=None):
        sampled.append(batch_size)
        return sample(batch_size)

    monkeypatch.setattr(LossStep, "__call__", recording_step)
    monkeypatch.setattr(trainer.replay_buffer, "sample", recording_sample)
    trainer.train()
    assert trainer.run.updates == 50
    # updates 0, 2, ..., 48 train the world and reward models on 96 rows; the agent takes 64 of them
    assert rows_by_step["world_model"] == rows_by_step["reward_model"] == [96] * 25
    assert rows_by_step["cacla"] == [64] * 50
    assert sampled == [96, 64] * 25


def test_the_last_evaluation_keeps_the_configured_thread_count(tmp_path, monkeypatch):
    # TorchRL's collector, shut down as it yields the last batch, raises the thread count (and so does
    # closing a SerialEnv)
    monkeypatch.setattr("torchrl._THREAD_POOL_INIT", 8)
    threads_at_eval = []
    trainer = Trainer(compose_config([*SHORT, "env=reacher", "mbae=off", "num_threads=1"]), tmp_path)
    evaluate = trainer.evaluate
    monkeypatch.setattr(trainer, "evaluate", lambda: threads_at_eval.append(torch.get_num_threads()) or evaluate())
    trainer.train()
    assert threads_at_eval == [1, 1, 1, 1] and torch.get_num_threads() == 1


def test_transition_log_makes_every_batch_durable_and_feeds_resume(tmp_path):
    first_dir = tmp_path / "first"
    first = Trainer(compose_config([*SHORT, "mbae=off", "replay_buffer.transition_log=true"]), first_dir)
    first.train()
    assert len(list((first_dir / "transitions").glob("batch_*.pt"))) == 3
    saved = torch.load(first_dir / "checkpoints" / "last.pt", weights_only=False)
    # the checkpoint holds the buffer's cursor, not its rows, and the log by its place and batch count
    assert all(rows.shape[0] == 0 for rows in saved["replay_buffer"]["_storage"]["_storage"].values())
    assert saved["transition_log"] == {"path": "transitions", "batches": 3}
    resumed = Trainer(
        compose_config([*SHORT, "mbae=off", "replay_buffer.transition_log=true", f"resume={first_dir}"]),
        tmp_path / "second",
    )
    assert len(resumed.replay_buffer) == 1500
    stored = first.replay_buffer.storage.get(torch.arange(1500))
    assert torch.equal(stored["action"], resumed.replay_buffer.storage.get(torch.arange(1500))["action"])
    # the resumed run's own log starts with the batches it inherited
    inherited = sorted((tmp_path / "second" / "transitions").glob("batch_*.pt"))
    assert [path.read_bytes() for path in inherited] == [
        path.read_bytes() for path in sorted((first_dir / "transitions").glob("batch_*.pt"))]


def test_an_exception_in_training_still_writes_the_checkpoint(tmp_path, monkeypatch):
    trainer = Trainer(compose_config([*SHORT, "mbae=off", "checkpoint.every_frames=0"]), tmp_path)
    calls = []

    def failing_evaluate():
        calls.append(trainer.run.frames)
        if len(calls) > 1:
            raise RuntimeError("the robot fell over")
        return {"reward": 0.0}

    monkeypatch.setattr(trainer, "evaluate", failing_evaluate)
    with pytest.raises(RuntimeError, match="the robot fell over"):
        trainer.train()
    resumed = Trainer(compose_config([*SHORT, "mbae=off", f"resume={tmp_path}"]), tmp_path / "resumed")
    assert resumed.run.frames == 500 and len(resumed.replay_buffer) == 500


@pytest.mark.parametrize("world_model", ["gan", "mse"])
def test_mbae_pipeline_logs_its_metrics(tmp_path, world_model):
    # the schema's MBAE, on every action (the particle world's preset, on the exploring ones, is in test_reference_config)
    cfg = compose_config([*SHORT, "preset=none", "mbae=on", f"world_model={world_model}", "dyna.every=2"])
    trainer = Trainer(cfg, tmp_path)
    trainer.train()
    fractions = [value for _, value in read_scalar(tmp_path, "mbae/fraction")]
    # random actions during the warm-up, then MBAE changes about a quarter of the actions
    assert fractions[0] == 0.0 and all(0.15 < value < 0.35 for value in fractions[1:])
    for name in ("mbae/delta_norm", "mbae/nonfinite_total", "dyna/loss_dyna", "world_model/heldout_" +
                 ("generator_mse" if world_model == "gan" else "loss_world_model")):
        assert read_scalar(tmp_path, name), name
    if world_model == "gan":
        for name in ("world_model/discriminator_real_score", "world_model/discriminator_fake_score"):
            assert read_scalar(tmp_path, name), name
    # the step size anneals with the collected frames, and the annealing is checkpointed
    saved = torch.load(tmp_path / "checkpoints" / "last.pt", weights_only=False)
    assert saved["modules"]["mbae"]["frames"].item() == 1500
    assert saved["modules"]["mbae"]["action_lr"].item() == pytest.approx(0.1)


def test_load_run_gives_back_the_trained_policy(tmp_path):
    result = run_train_cli(*SHORT, "mbae=off", "algo.std=0.3", f"hydra.run.dir={tmp_path}")
    assert result.returncode == 0, result.stderr
    from torchrl_mbae.pipeline.load import load_run

    env, agent, cfg = load_run(tmp_path, num_envs=3)
    assert cfg.algo.std == 0.3
    saved = torch.load(tmp_path / "checkpoints" / "last.pt", weights_only=False)
    for name, parameter in agent.actor.named_parameters():
        assert torch.equal(parameter, saved["modules"]["actor"][name])
    # the run's own overrides come back (the std), and its observation statistics
    assert agent.actor.module[0].module[1].log_std.exp()[0].item() == pytest.approx(0.3)
    assert torch.equal(env.transform[-1].loc, saved["obs_stats"][0])
    assert env.batch_size == (3,)


@pytest.mark.parametrize("backend", ["tensorboard", "wandb"])
def test_optional_logger_backends_need_their_package(backend, tmp_path):
    import importlib.util

    cfg = compose_config([*SHORT, f"logger={backend}"])
    if importlib.util.find_spec(backend) is None:
        with pytest.raises(ConfigError, match=f"logger.backend={backend} needs the {backend} package: pip install"):
            validate_config(cfg)
    else:
        validate_config(cfg)


@pytest.mark.parametrize("env", sorted(p.stem for p in (REPO / "conf" / "env").glob("*.yaml")))
@pytest.mark.parametrize("mbae", ["on", "off"])
def test_every_shipped_config_validates(env, mbae):
    validate_config(compose_config([f"env={env}", f"mbae={mbae}"]))


def test_decoupled_scoring_trains_a_second_critic_that_mbae_does_not_climb(tmp_path):
    trainer = Trainer(compose_config([*SHORT, "algo.decoupled_scoring=true"]), tmp_path)
    loss = trainer.agent.loss_steps["cacla"].loss
    start = loss.scoring_network_params.flatten_keys().clone()
    # the optimiser has the actor's group and one per critic
    assert len(trainer.agent.loss_steps["cacla"].optimizer.param_groups) == 3
    trainer.train()
    trained = loss.scoring_network_params.flatten_keys()
    assert any(not torch.equal(start[key], trained[key]) for key in start.keys())
    # MBAE climbs the first critic (its target, as the preset says), not the scoring one
    climbed = {id(tensor) for tensor in trainer.agent.mbae.value_network.parameters()}
    assert not climbed & {id(tensor) for tensor in loss.scoring_network_params.values(True, True)}
    saved = torch.load(tmp_path / "checkpoints" / "last.pt", weights_only=True)["modules"]["cacla"]
    assert any(key.startswith("scoring_network_params") for key in saved)
