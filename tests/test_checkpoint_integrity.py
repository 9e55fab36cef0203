"""Checkpoints and the transition log under moves, kills and damage: nothing lost, nothing doubled, nothing
non-finite or uninitialised written, and a damaged file refused."""
import errno
import shutil

import pytest
import torch

from torchrl_mbae.pipeline import checkpoint as checkpoint_module
from torchrl_mbae.pipeline.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from torchrl_mbae.pipeline.config import ConfigError, compose_config
from torchrl_mbae.pipeline.guard import DivergenceError
from torchrl_mbae.pipeline.trainer import OutputError, Trainer
from torchrl_mbae.pipeline.transition_log import TransitionLog

from conftest import short_run

# 250-frame batches, the first random; a checkpoint every batch
LOGGED = short_run({
    "mbae.enabled": "false", "collector.frames_per_batch": 250, "collector.init_random_frames": 250,
    "checkpoint.every_frames": 250, "eval.every_frames": 500, "replay_buffer.size": 600,
    "replay_buffer.transition_log": "true",
})


def logged(frames: int, *overrides: str):
    return compose_config([*LOGGED, f"collector.total_frames={frames}", *overrides])


def learned(run_dir) -> dict[str, torch.Tensor]:
    state = load_checkpoint(run_dir / "checkpoints" / "last.pt")
    return {f"{name}.{key}": value for name, module in state["modules"].items() for key, value in module.items()}


def logged_frames(run_dir) -> int:
    return TransitionLog(run_dir / "transitions").load(max_frames=10**9).numel()


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("uninterrupted")
    Trainer(logged(1500), run_dir).train()
    return run_dir


def assert_same_run(run_dir, reference):
    want, have = learned(reference), learned(run_dir)
    assert want.keys() == have.keys()
    for key in want:
        assert torch.equal(want[key], have[key]), key
    assert logged_frames(run_dir) == logged_frames(reference) == 1500


def test_a_moved_run_finds_its_log_and_resumes_bit_for_bit(tmp_path, uninterrupted):
    Trainer(logged(1000), tmp_path / "original").train()
    shutil.move(tmp_path / "original", tmp_path / "moved")
    Trainer(logged(1500, f"resume={tmp_path / 'moved'}"), tmp_path / "resumed").train()
    assert_same_run(tmp_path / "resumed", uninterrupted)


def test_batches_logged_after_the_checkpoint_are_dropped_on_resume(tmp_path, uninterrupted):
    run_dir = tmp_path / "killed"
    Trainer(logged(1000), run_dir).train()
    # as a SIGKILL after the log's write and before the checkpoint's leaves it: two batches past the checkpoint
    files = sorted((run_dir / "transitions").glob("batch_*.pt"))
    for index, source in ((4, files[-1]), (5, files[-2])):
        shutil.copyfile(source, run_dir / "transitions" / f"batch_{index:08d}.pt")
    Trainer(logged(1500, f"resume={run_dir}"), run_dir).train()
    assert_same_run(run_dir, uninterrupted)


def test_a_resume_in_its_own_directory_neither_doubles_the_log_nor_the_csv_rows(tmp_path, uninterrupted):
    Trainer(logged(1000), tmp_path).train()
    reward_csv = tmp_path / "logs" / "scalars" / "eval" / "reward.csv"
    # an evaluation logged after the last checkpoint, by a run killed before its next one
    reward_csv.write_text(reward_csv.read_text() + "1250,-1.0\n")
    Trainer(logged(1500, f"resume={tmp_path}"), tmp_path).train()
    assert_same_run(tmp_path, uninterrupted)
    assert [row.split(",")[0] for row in reward_csv.read_text().split()] == ["0", "500", "1000", "1500"]


def test_a_new_run_refuses_a_directory_whose_log_holds_batches(tmp_path):
    Trainer(logged(500), tmp_path).train()
    with pytest.raises(ConfigError, match=r"transitions already holds 2 batches of an earlier run, which a new run "
                                          r"would add to: resume it \(resume=.*\) or choose another hydra.run.dir$"):
        Trainer(logged(500), tmp_path)


def test_a_log_missing_from_a_copied_run_is_one_line(tmp_path):
    Trainer(logged(500), tmp_path / "original").train()
    shutil.rmtree(tmp_path / "original" / "transitions")
    with pytest.raises(CheckpointError, match=r"transitions holds 0 batches; the checkpoint needs its first 2 batches"):
        Trainer(logged(1000, f"resume={tmp_path / 'original'}"), tmp_path / "resumed")


def test_non_finite_observation_statistics_never_reach_a_checkpoint(tmp_path):
    # one step of statistics measured (not the reference preset's given bounds): the std of one sample is NaN
    cfg = compose_config(["preset=none", *short_run({"mbae.enabled": "false", "collector.num_envs": 1,
                                                   "env.obs_norm_init_steps": 1, "collector.init_random_frames": 1500, "collector.total_frames": 2000,
                                                   "eval.every_frames": 0})])
    with pytest.raises(DivergenceError, match=r"is non-finite at frame 500 \(update 0\) \(\d+ non-finite tensors: .*obs_stats\.1"):
        Trainer(cfg, tmp_path).train()
    assert not (tmp_path / "checkpoints" / "last.pt").exists()


def test_a_changed_checkpoint_fails_its_digest(tmp_path):
    Trainer(logged(500, "replay_buffer.transition_log=false"), tmp_path).train()
    path = tmp_path / "checkpoints" / "last.pt"
    state = torch.load(path, weights_only=True)
    weight = next(iter(state["modules"]["actor"].values()))
    weight.view(-1)[:8] = 1e3
    torch.save(state, path)
    with pytest.raises(CheckpointError, match=r"last.pt fails its SHA-256 check: it changed after it was written"):
        load_checkpoint(path)


def test_a_checkpoint_holds_the_rows_written_not_the_capacity_and_loads_as_plain_tensors(tmp_path):
    states = []
    for run in ("a", "b"):
        Trainer(logged(500, "replay_buffer.transition_log=false", "replay_buffer.size=1000000"), tmp_path / run).train()
        path = tmp_path / run / "checkpoints" / "last.pt"
        assert path.stat().st_size < 2_000_000
        # no allowlist: every entry is a tensor, a number, a string or a container of them
        states.append(torch.load(path, weights_only=True))
    storage = states[0]["replay_buffer"]["_storage"]
    assert {value.shape[0] for value in storage["_storage"].values()} == {storage["_len"]} == {500}
    # two identical runs write the same content
    assert states[0]["sha256"] == states[1]["sha256"]


def test_a_failed_write_is_one_line_and_keeps_the_previous_checkpoint(tmp_path, monkeypatch):
    path = save_checkpoint(tmp_path / "last.pt", {"frames": 1})

    def full_disk(state, file):
        open(file, "wb").write(b"partial")
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(checkpoint_module.torch, "save", full_disk)
    with pytest.raises(CheckpointError, match=r"^cannot write checkpoint .*last.pt: No space left on device; the "
                                              r"previous checkpoint, if any, is unchanged$"):
        save_checkpoint(path, {"frames": 2})
    assert not (tmp_path / "last.pt.tmp").exists()
    monkeypatch.undo()
    assert torch.load(path, weights_only=True)["frames"] == 1


def test_a_full_disk_while_logging_is_one_line_and_keeps_the_last_checkpoint(tmp_path):
    trainer = Trainer(logged(1000, "replay_buffer.transition_log=false"), tmp_path)
    log_scalar = trainer.loggers[0].log_scalar

    def disk_fills_at_frame_750(name, value, step=None):
        if step == 750:
            raise OSError(errno.ENOSPC, "No space left on device", str(tmp_path / "logs" / f"{name}.csv"))
        log_scalar(name, value, step=step)

    trainer.loggers[0].log_scalar = disk_fills_at_frame_750
    with pytest.raises(OutputError, match=(
            rf"^cannot write {tmp_path}/logs/train/collect_fps.csv: No space left on device; the last good checkpoint "
            rf"is {tmp_path}/checkpoints/last.pt \(frame 500\), and it was kept$")):
        trainer.train()
    assert load_checkpoint(tmp_path / "checkpoints" / "last.pt")["frames"] == 500


def test_a_disk_too_small_for_the_checkpoints_is_refused_before_any_work(tmp_path, monkeypatch):
    from torchrl_mbae.pipeline.config import preflight

    usage = preflight.shutil.disk_usage(tmp_path)
    monkeypatch.setattr(preflight.shutil, "disk_usage", lambda path: usage._replace(free=100_000))
    with pytest.raises(ConfigError, match=rf"^replay_buffer.size=600 is invalid: the run needs about [\d.]+ KiB on "
                                          rf"{tmp_path}, and 97.7 KiB are free \(at least \d+ bytes a row of particle\)$"):
        Trainer(logged(1000, "replay_buffer.transition_log=false"), tmp_path)
    with pytest.raises(ConfigError, match=r"^collector.total_frames=1000 is invalid: the run needs about"):
        Trainer(logged(1000), tmp_path)
    assert not (tmp_path / "checkpoints").exists()
    # room enough: the same run starts
    monkeypatch.setattr(preflight.shutil, "disk_usage", lambda path: usage._replace(free=10**9))
    Trainer(logged(1000, "replay_buffer.transition_log=false"), tmp_path)


def test_a_resume_with_no_frames_left_keeps_the_env_carrier(tmp_path):
    cfg = logged(500, "replay_buffer.transition_log=false")
    Trainer(cfg, tmp_path / "first").train()
    Trainer(logged(500, "replay_buffer.transition_log=false", f"resume={tmp_path / 'first'}"), tmp_path / "again").train()
    before = load_checkpoint(tmp_path / "first" / "checkpoints" / "last.pt")["carrier"]
    after = load_checkpoint(tmp_path / "again" / "checkpoints" / "last.pt")["carrier"]
    assert before is not None and after is not None
    assert torch.equal(before["tensordict"]["data"]["observation"], after["tensordict"]["data"]["observation"])


def test_a_checkpoint_of_another_env_is_one_line(tmp_path):
    membrane = compose_config(short_run({"mbae.enabled": "false", "collector.num_envs": 1, "collector.frames_per_batch": 256,
                                         "collector.total_frames": 512, "collector.init_random_frames": 256,
                                         "env.obs_norm_init_steps": 256, "eval.every_frames": 0, "eval.episodes": 1,
                                         "eval.num_envs": 1}) + ["env=membrane_target"])
    Trainer(membrane, tmp_path / "membrane").train()
    with pytest.raises(CheckpointError, match=r"^the checkpoint's observation statistics are for 16-D observations, and "
                                              r"env 'particle' has 10-D ones: resume and init_from need a run of the same env$"):
        Trainer(compose_config(short_run({"init_from": str(tmp_path / "membrane")})), tmp_path / "particle")


def test_a_sweep_job_with_a_damaged_checkpoint_is_one_line(tmp_path):
    import subprocess
    import sys

    from conftest import REPO

    job = tmp_path / "sweep" / "seed_0" / "checkpoints"
    job.mkdir(parents=True)
    (job / "last.pt").write_bytes(b"PK\x03\x04 truncated")
    result = subprocess.run([sys.executable, str(REPO / "train.py"), "-m", "+experiment=smoke", "seed=0",
                             f"hydra.sweep.dir={tmp_path / 'sweep'}", "hydra.sweep.subdir=seed_${seed}"],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 1
    last = result.stderr.strip().splitlines()[-1]
    assert last.startswith("checkpoint error: checkpoint ") and "is truncated or corrupt" in last
    assert "Traceback" not in result.stderr


def test_a_raw_pickle_is_named_as_a_python_object(tmp_path):
    import pickle

    path = tmp_path / "last.pt"
    path.write_bytes(pickle.dumps({"frames": 1}, protocol=4))
    with pytest.raises(CheckpointError, match=r"last.pt holds a Python object \(a raw pickle, not a torch file of plain "
                                              r"data\): it was not loaded, since loading it could run code$"):
        load_checkpoint(path)


def test_a_checkpoint_from_before_a_learner_key_existed_resumes_at_its_default(tmp_path):
    Trainer(logged(500, "replay_buffer.transition_log=false"), tmp_path / "first").train()
    path = tmp_path / "first" / "checkpoints" / "last.pt"
    state = load_checkpoint(path)
    # as written before CACLA had the key; its default is what that run did
    del state["config"]["algo"]["decoupled_scoring"]
    save_checkpoint(path, {key: value for key, value in state.items() if key != "sha256"})
    resumed = Trainer(logged(1000, "replay_buffer.transition_log=false", f"resume={tmp_path / 'first'}"),
                      tmp_path / "resumed")
    assert resumed.run.frames == 500
    # a key set away from its default is still a change
    state["config"]["algo"]["decoupled_scoring"] = True
    save_checkpoint(path, {key: value for key, value in state.items() if key != "sha256"})
    with pytest.raises(ConfigError, match=r"the config differs from the checkpoint's in algo.decoupled_scoring"):
        Trainer(logged(1000, "replay_buffer.transition_log=false", f"resume={tmp_path / 'first'}"), tmp_path / "again")
