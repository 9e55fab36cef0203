"""The optional loggers for real: a short run with each, its file read back with the backend's own format."""
import json
import math
import struct
from pathlib import Path

import pytest

from torchrl_mbae.pipeline.config import compose_config
from torchrl_mbae.pipeline.trainer import Trainer

SMOKE = ["+experiment=smoke", "mbae.enabled=false"]
EVAL_STEPS = [0, 200, 400]


def test_tensorboard_logger_writes_an_event_file_with_the_eval_curve(tmp_path):
    pytest.importorskip("tensorboard", reason="the tensorboard extra is not installed: pip install -e '.[tensorboard]'")
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    trainer = Trainer(compose_config([*SMOKE, "logger=tensorboard"]), tmp_path)
    trainer.train()
    trainer.loggers[0].experiment.flush()
    (event_file,) = (tmp_path / "logs").glob("events.out.tfevents.*")
    events = EventAccumulator(str(event_file))
    events.Reload()
    rewards = events.Scalars("eval/reward")
    assert [event.step for event in rewards] == EVAL_STEPS
    assert rewards[-1].value == pytest.approx(trainer.run.last_eval)
    assert {"train/fps", "cacla/loss_value"} <= set(events.Tags()["scalars"])


def wandb_records(path: Path, *, block_size: int = 32 * 1024):
    """The records of a W&B transaction log (``run-<id>.wandb``): a 7-byte header, then LevelDB-style
    blocks of chunks, each ``crc32 (4 bytes), length (2), type (1: full, 2: first, 3: middle, 4: last)``."""
    data = path.read_bytes()
    assert data[:4] == b":W&B"
    offset, pending = 7, b""
    while offset + 7 <= len(data):
        if block_size - offset % block_size < 7:
            # a block's tail too short for a chunk header is padding
            offset += block_size - offset % block_size
            continue
        _, length, kind = struct.unpack("<IHB", data[offset:offset + 7])
        pending += data[offset + 7:offset + 7 + length]
        offset += 7 + length
        if kind in (1, 4):
            yield pending
            pending = b""


def test_wandb_logger_writes_an_offline_run_with_the_eval_curve(tmp_path, monkeypatch):
    wandb = pytest.importorskip("wandb", reason="the wandb extra is not installed: pip install -e '.[wandb]'")
    from wandb.proto import wandb_internal_pb2

    monkeypatch.setenv("WANDB_SILENT", "true")
    monkeypatch.setenv("WANDB_DIR", str(tmp_path))
    trainer = Trainer(compose_config([*SMOKE, "logger=wandb", "seed=3"]), tmp_path)
    trainer.train()
    trainer.loggers[0].experiment.finish()
    # the W&B service writes the run file; tearing it down waits for the last records
    wandb.teardown()
    (run_file,) = tmp_path.glob("wandb/offline-run-*/run-*.wandb")
    history, config = [], None
    for raw in wandb_records(run_file):
        record = wandb_internal_pb2.Record()
        record.ParseFromString(raw)
        kind = record.WhichOneof("record_type")
        if kind == "history":
            items = {item.key or "/".join(item.nested_key): json.loads(item.value_json) for item in record.history.item}
            if "eval/reward" in items:
                history.append(items)
        elif kind == "run":
            config = {item.key: json.loads(item.value_json) for item in record.run.config.update}
    assert [entry["eval/step"] for entry in history] == EVAL_STEPS
    assert all(math.isfinite(entry["eval/reward"]) for entry in history)
    assert history[-1]["eval/reward"] == pytest.approx(trainer.run.last_eval)
    # the run carries the resolved config
    assert config["seed"] == 3 and config["logger"]["backend"] == "wandb"
