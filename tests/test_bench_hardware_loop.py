"""The hardware loop benchmark measures the loop as the trainer runs it."""

import pytest
import torch

from benchmarks.bench_hardware_loop import measure_learning


@pytest.fixture
def two_torch_threads():
    """The thread count that TorchRL's shutdown of a previous case's workers leaves behind."""
    threads = torch.get_num_threads()
    torch.set_num_threads(2)
    yield
    torch.set_num_threads(threads)


def test_each_learning_case_updates_with_the_trainer_s_one_thread(two_torch_threads):
    row = measure_learning(kind="single", updates=True, steps=128, frames_per_batch=64, seed=0,
                           emulator={"camera_size": (320, 240), "reset_speed": 25.0})
    assert row["frames"] == 128
    assert row["update_s_per_batch"] > 0
    assert row["update_torch_threads"] == [1]
