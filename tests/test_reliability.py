"""Training that fails loudly and loses nothing: the divergence guard, safe loading,
stop signals and the update credit, resume's config check and its bit-for-bit guarantee, clear
errors for bad checkpoints, devices and serial ports, and the protocol's overlong-piece error."""
import logging
import os
import pickle
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
import torch
from tensordict import TensorDict

from torchrl_mbae.pipeline.checkpoint import CheckpointError, load_checkpoint
from torchrl_mbae.pipeline.config import ConfigError, compose_config
from torchrl_mbae.pipeline.guard import DivergenceError, DivergenceGuard
from torchrl_mbae.pipeline.trainer import Trainer
from torchrl_mbae.pipeline.transition_log import TransitionLog
from torchrl_mbae_envs.membrane.protocol import MAX_ENCODED_SIZE, BadLength, FrameDecoder, decode

from conftest import short_run

REPO = Path(__file__).resolve().parents[1]
# 4 batches of 500 frames; updates start with the first batch, 10 per batch, and a hard target copy
# every 7 updates, so that its counter crosses the checkpoints
RUN = short_run({"collector.total_frames": 2000, "algo.target_update_interval": 7})
UPDATES_PER_FRAME = 0.02


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory) -> Path:
    """A whole MBAE run (2,000 frames), to resume from and to compare with."""
    run_dir = tmp_path_factory.mktemp("finished")
    Trainer(compose_config(RUN), run_dir).train()
    return run_dir


def stop_at_update(trainer: Trainer, update: int, signum: int = signal.SIGINT) -> None:
    """Sends ``signum`` to this process in the middle of the trainer's ``update``-th update."""
    check_losses = trainer.guard.check_losses

    def check_and_signal(name, output, **kwargs):
        check_losses(name, output, **kwargs)
        if kwargs["updates"] == update and name == "cacla":
            os.kill(os.getpid(), signum)

    trainer.guard.check_losses = check_and_signal


def all_tensors(state, prefix=""):
    if isinstance(state, torch.Tensor):
        return {prefix: state}
    items = state.items() if isinstance(state, dict) else enumerate(state) if isinstance(state, (list, tuple)) else ()
    found = {}
    for key, value in items:
        found.update(all_tensors(value, f"{prefix}/{key}"))
    return found


# ---------------------------------------------------------------- resume's guarantee
def test_a_run_stopped_mid_update_and_resumed_equals_the_uninterrupted_run_bit_for_bit(finished_run, tmp_path):
    stopped = Trainer(compose_config(RUN), tmp_path / "stopped")
    # the 13th update is the 3rd of the second batch: 7 updates of it stay owed
    stop_at_update(stopped, 13)
    summary = stopped.train()
    assert summary["stopped_by"] == "SIGINT" and summary["frames"] == 1000 and summary["updates"] == 13
    saved = load_checkpoint(tmp_path / "stopped" / "checkpoints" / "last.pt")
    assert saved["update_credit"] == pytest.approx(7.0)

    resumed = Trainer(compose_config([*RUN, f"resume={tmp_path / 'stopped'}"]), tmp_path / "resumed")
    resumed.train()
    expected = load_checkpoint(finished_run / "checkpoints" / "last.pt")
    got = load_checkpoint(tmp_path / "resumed" / "checkpoints" / "last.pt")
    assert (got["frames"], got["updates"]) == (expected["frames"], expected["updates"]) == (2000, 40)
    # every parameter, optimiser moment, RNG state and stored transition is the same
    for state in (expected, got):
        # the checkpoint holds the rows written, not the storage's capacity
        storage = state["replay_buffer"]["_storage"]
        assert all(value.shape[0] == storage["_len"] for value in storage["_storage"].values())
    for part in ("modules", "optimizers", "replay_buffer", "rng", "env_rng", "eval_env_rng", "target_updaters"):
        want, have = all_tensors(expected[part]), all_tensors(got[part])
        assert want.keys() == have.keys(), part
        for key in want:
            assert torch.equal(want[key], have[key]), f"{part}{key}"
    assert expected["target_updaters"] == got["target_updaters"]
    # the evaluations the resumed run made are the ones the uninterrupted run made at those frames
    def evals(run_dir):
        return (run_dir / "logs" / "scalars" / "eval" / "reward.csv").read_text().splitlines()

    assert evals(tmp_path / "resumed") == evals(finished_run)[-len(evals(tmp_path / "resumed")):]
    assert evals(tmp_path / "resumed")[0].startswith("1000,")


def test_a_second_signal_during_an_update_exits_at_once_and_keeps_the_last_consistent_checkpoint(tmp_path):
    # in a child process: the second signal ends the process
    script = textwrap.dedent(f"""
        import os, signal, sys
        from torchrl_mbae.pipeline.config import compose_config
        from torchrl_mbae.pipeline.trainer import Trainer
        trainer = Trainer(compose_config({[*RUN, 'mbae=off']!r}), {str(tmp_path)!r})
        check_losses = trainer.guard.check_losses
        def check_and_signal(name, output, **kwargs):
            check_losses(name, output, **kwargs)
            if kwargs["updates"] == 13:
                os.kill(os.getpid(), signal.SIGINT)
                os.kill(os.getpid(), signal.SIGINT)
        trainer.guard.check_losses = check_and_signal
        trainer.train()
    """)
    result = subprocess.run([sys.executable, "-c", script], cwd=REPO, capture_output=True, text=True, timeout=600)
    assert result.returncode == 130, result.stderr
    assert ("second SIGINT: exiting now without a new checkpoint; the last checkpoint written stays the newest"
            in result.stderr.splitlines()) and "Traceback" not in result.stderr
    saved = load_checkpoint(tmp_path / "checkpoints" / "last.pt")
    # the checkpoint of frame 500, not a half-updated one of frame 1000
    assert (saved["frames"], saved["updates"], saved["update_credit"]) == (500, 10, 0.0)
    resumed = Trainer(compose_config([*RUN, "mbae=off", f"resume={tmp_path}"]), tmp_path / "resumed")
    summary = resumed.train()
    assert summary["updates"] == UPDATES_PER_FRAME * summary["frames"] == 40


@pytest.mark.parametrize("where", ["collecting", "writing a checkpoint"])
def test_a_second_signal_anywhere_exits_with_one_line_and_resumes_bit_for_bit(finished_run, tmp_path, where):
    # after frame 500's checkpoint: during the next batch's collection, or during the next checkpoint's write
    script = textwrap.dedent(f"""
        import os, signal
        from torchrl_mbae.pipeline import trainer as trainer_module
        from torchrl_mbae.pipeline.config import compose_config
        trainer = trainer_module.Trainer(compose_config({RUN!r}), {str(tmp_path / "stopped")!r})
        def twice():
            os.kill(os.getpid(), signal.SIGTERM)
            os.kill(os.getpid(), signal.SIGINT)
        if {where!r} == "collecting":
            process = trainer._process_batch
            def process_and_stop(data, seconds):
                metrics = process(data, seconds)
                if trainer.run.frames == 1000:
                    twice()
                return metrics
            trainer._process_batch = process_and_stop
        else:
            save = trainer_module.save_checkpoint
            def save_and_stop(path, state):
                if state["frames"] == 1000:
                    twice()
                return save(path, state)
            trainer_module.save_checkpoint = save_and_stop
        trainer.train()
    """)
    result = subprocess.run([sys.executable, "-c", script], cwd=REPO, capture_output=True, text=True, timeout=600)
    assert result.returncode == 130, result.stderr
    assert ("second SIGINT: exiting now without a new checkpoint; the last checkpoint written stays the newest"
            in result.stderr.splitlines()) and "Traceback" not in result.stderr
    assert load_checkpoint(tmp_path / "stopped" / "checkpoints" / "last.pt")["frames"] == 500
    Trainer(compose_config([*RUN, f"resume={tmp_path / 'stopped'}"]), tmp_path / "resumed").train()
    expected = load_checkpoint(finished_run / "checkpoints" / "last.pt")
    got = load_checkpoint(tmp_path / "resumed" / "checkpoints" / "last.pt")
    for part in ("modules", "optimizers", "replay_buffer", "carrier"):
        want, have = all_tensors(expected[part]), all_tensors(got[part])
        assert want.keys() == have.keys() and all(torch.equal(want[key], have[key]) for key in want), part


# ---------------------------------------------------------------- divergence guard
def test_divergence_stops_with_one_line_and_keeps_the_last_good_checkpoint(tmp_path):
    # a learning rate this large overflows the networks within a few updates
    overrides = [*RUN, "mbae=off", "collector.init_random_frames=1000", "optim.actor_lr=1e30", "optim.value_lr=1e30"]
    trainer = Trainer(compose_config(overrides), tmp_path)
    with pytest.raises(DivergenceError) as error:
        trainer.train()
    message = str(error.value)
    checkpoint = tmp_path / "checkpoints" / "last.pt"
    assert "\n" not in message
    assert message.startswith("training diverged: cacla/loss_") and " at frame 1000 (update " in message
    assert message.endswith(f"the last good checkpoint is {checkpoint} (frame 500), and it was kept")
    saved = load_checkpoint(checkpoint)
    assert saved["frames"] == 500
    assert all(torch.isfinite(t).all() for t in all_tensors(saved["modules"]).values() if t.is_floating_point())


def test_a_non_finite_state_is_never_written_over_the_last_checkpoint(tmp_path):
    trainer = Trainer(compose_config([*RUN, "mbae=off", "collector.total_frames=500", "collector.init_random_frames=250"]), tmp_path)
    trainer.train()
    with torch.no_grad():
        next(trainer.agent.value.parameters()).fill_(float("nan"))
    with pytest.raises(DivergenceError, match=r"^modules\.value\.module\.0\.weight is non-finite at frame 500"):
        trainer.save()
    saved = load_checkpoint(tmp_path / "checkpoints" / "last.pt")
    assert torch.isfinite(saved["modules"]["value"]["module.0.weight"]).all()


def test_a_collapsed_actor_loss_is_warned_about_once_per_streak(caplog):
    guard = DivergenceGuard(collapse_updates=3)
    zero = TensorDict(loss_actor=torch.tensor(0.0), loss_value=torch.tensor(0.3))
    with caplog.at_level(logging.WARNING, logger="torchrl_mbae.pipeline.guard"):
        for update in range(1, 7):
            guard.check_losses("cacla", zero, frames=100 * update, updates=update)
    assert [record.getMessage()[:60] for record in caplog.records] == [
        "cacla/loss_actor has been exactly 0 for 3 updates at frame 3"
    ]
    # a policy that does not explore is expected to have nothing to learn
    caplog.clear()
    quiet = DivergenceGuard(collapse_updates=1)
    quiet.check_losses("cacla", zero, frames=1, updates=1, exploring=False)
    assert not caplog.records


# ---------------------------------------------------------------- safe loading
class _Payload:
    """Touches a file when unpickled: proof that loading ran code."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (Path.touch, (self.marker,))


def _plant(path: Path, marker: Path, *, zipped: bool) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    if zipped:
        torch.save({"frames": _Payload(marker), "modules": {}}, path)
    else:
        path.write_bytes(pickle.dumps(_Payload(marker), protocol=2))


@pytest.mark.parametrize("zipped", [True, False], ids=["torch-file", "raw-pickle"])
@pytest.mark.parametrize("how", ["resume", "init_from", "load_run"])
def test_a_planted_checkpoint_payload_does_not_run(finished_run, tmp_path, how, zipped):
    run_dir = tmp_path / "run"
    # load_run reads the run's overrides first
    (run_dir / ".hydra").mkdir(parents=True)
    (run_dir / ".hydra" / "overrides.yaml").write_text("[]\n")
    checkpoint, marker = run_dir / "checkpoints" / "last.pt", tmp_path / "payload_ran"
    _plant(checkpoint, marker, zipped=zipped)
    with pytest.raises(CheckpointError) as error:
        if how == "load_run":
            from torchrl_mbae.pipeline.load import load_run

            load_run(run_dir)
        else:
            Trainer(compose_config([*RUN, f"{how}={run_dir}"]), tmp_path / "new")
    assert not marker.exists()
    assert str(checkpoint) in str(error.value) and "\n" not in str(error.value)
    assert "holds a Python object" in str(error.value)


def test_a_planted_transition_log_payload_does_not_run(tmp_path):
    log = TransitionLog(tmp_path / "transitions")
    log.append(TensorDict(x=torch.ones(4), batch_size=[4]))
    marker = tmp_path / "payload_ran"
    _plant(log.files()[0], marker, zipped=True)
    with pytest.raises(CheckpointError, match=r"transition-log file .*batch_00000000\.pt holds a Python object"):
        log.load(max_frames=4)
    assert not marker.exists()


# ---------------------------------------------------------------- unreadable checkpoints
@pytest.mark.parametrize(
    "damage, message",
    [
        (lambda data: b"", "is empty (0 bytes)"),
        (lambda data: data[: len(data) // 2], "is truncated or corrupt"),
        (lambda data: bytes(range(256)) * 40, "is not a torch file of plain data"),
    ],
    ids=["empty", "truncated", "random"],
)
def test_a_damaged_checkpoint_is_named_in_one_line(finished_run, tmp_path, damage, message):
    checkpoint = tmp_path / "checkpoints" / "last.pt"
    checkpoint.parent.mkdir()
    checkpoint.write_bytes(damage((finished_run / "checkpoints" / "last.pt").read_bytes()))
    with pytest.raises(CheckpointError) as error:
        Trainer(compose_config([*RUN, f"resume={tmp_path}"]), tmp_path / "new")
    assert str(error.value).startswith(f"checkpoint {checkpoint} {message}") and "\n" not in str(error.value)


# ---------------------------------------------------------------- resume checks the config
@pytest.mark.parametrize(
    "overrides, named",
    [
        # the particle world's preset drops out too: more than four keys, the rest named
        (["env=membrane_target"], "env.name"),
        (["mbae=off"], "mbae.enabled: True -> False"),
        (["network.actor_hidden=[32]"], "network.actor_hidden: [128, 64, 32] -> [32]"),
    ],
)
def test_resume_with_another_config_names_the_keys_in_one_line(finished_run, tmp_path, overrides, named):
    with pytest.raises(ConfigError) as error:
        Trainer(compose_config([*RUN, *overrides, f"resume={finished_run}"]), tmp_path)
    message = str(error.value)
    assert message.startswith(f"resume={finished_run}: the config differs from the checkpoint's in ")
    assert named in message and "resume_force=true resumes anyway" in message and "\n" not in message


def test_resume_may_change_the_length_logging_eval_and_checkpoint_frequency(finished_run, tmp_path):
    overrides = ["collector.total_frames=2500", "eval.every_frames=1000", "checkpoint.every_frames=0", "logger=csv"]
    resumed = Trainer(compose_config([*RUN, *overrides, f"resume={finished_run}"]), tmp_path)
    assert resumed.train()["frames"] == 2500


def test_a_forced_resume_into_another_network_size_says_which_module_does_not_fit(finished_run, tmp_path):
    cfg = compose_config([*RUN, "network.actor_hidden=[32]", "resume_force=true", f"resume={finished_run}"])
    with pytest.raises(CheckpointError) as error:
        Trainer(cfg, tmp_path)
    message = str(error.value)
    assert message.startswith("module 'actor' of the checkpoint does not fit this config: ") and "\n" not in message
    assert "size mismatch for module.0.module.0.0.weight: copying a param with shape torch.Size([128, 10])" in message


# ---------------------------------------------------------------- the machine a config names
def test_an_unknown_device_is_a_config_error(tmp_path):
    with pytest.raises(ConfigError, match=r"^device='banana' is invalid: must be cpu, cuda, cuda:N or mps$"):
        Trainer(compose_config([*RUN, "device=banana"]), tmp_path)


def test_a_missing_serial_port_is_a_config_error_before_any_camera_opens(tmp_path):
    # the camera does not exist either: the port must be reported first, and nothing opened
    cfg = compose_config(["env=membrane_hw_target", "env.port=/dev/ttyNOPE", "env.camera=/dev/video_nope"])
    with pytest.raises(ConfigError, match=r"^env\.port='/dev/ttyNOPE' is invalid: no such device \(serial ports here: "):
        Trainer(cfg, tmp_path)


# ---------------------------------------------------------------- the serial protocol
def test_decode_rejects_an_overlong_piece_as_bad_length_like_the_stream_decoder():
    frame = b"\x00" + b"\x55" * (MAX_ENCODED_SIZE + 1) + b"\x00"
    with pytest.raises(BadLength, match=f"more than {MAX_ENCODED_SIZE} bytes between delimiters"):
        decode(frame)
    decoder = FrameDecoder()
    decoder.feed(frame)
    assert dict(decoder.error_counts) == {"BadLength": 1}
