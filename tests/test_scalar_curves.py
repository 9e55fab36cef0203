"""scalar_curves: a logged scalar of a sweep's runs as window-averaged curves that plot_curves reads."""
from __future__ import annotations

import numpy as np
import pytest

from torchrl_mbae.experiments.scalar_curves import main, window_means
from torchrl_mbae.experiments.statistics import read_curves_dir


def log_scalar(runs, arm, seed, scalar, rows):
    path = runs / arm / f"seed_{seed}" / "logs" / "scalars" / f"{scalar}.csv"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("".join(f"{frame},{value}\n" for frame, value in rows))


def test_curves_are_window_means_per_arm_and_seed(tmp_path):
    runs = tmp_path / "runs"
    scalar = "world_model/heldout_generator_mse"
    # a resumed run logs frame 2000 twice (the last value counts) and a NaN that is left out
    log_scalar(runs, "default", 0, scalar, [(1000, 4.0), (2000, 9.0), (2000, 2.0), (3000, float("nan")), (4000, 6.0)])
    log_scalar(runs, "default", 1, scalar, [(1000, 1.0), (2000, 1.0), (3000, 1.0), (4000, 1.0)])
    log_scalar(runs, "every2", 0, scalar, [(1000, 0.5), (3000, 1.5)])
    log_scalar(runs, "every2", 0, "train/fps", [(1000, 100.0)])
    main([str(runs), "--scalar", scalar, "--window", "2000", "--out", str(tmp_path / "curves")])
    curves = read_curves_dir(tmp_path / "curves")
    assert sorted(curves) == ["default", "every2"] and sorted(curves["default"]) == [0, 1]
    frames, values = curves["default"][0]
    np.testing.assert_array_equal(frames, [2000, 4000])
    np.testing.assert_allclose(values, [3.0, 6.0])
    np.testing.assert_allclose(curves["every2"][0][1], [0.5, 1.5])


def test_a_short_last_window_ends_at_the_last_frame():
    frames, means = window_means(np.array([500, 1000, 1500]), np.array([1.0, 2.0, 6.0]), window=1000)
    np.testing.assert_array_equal(frames, [1000, 1500])
    np.testing.assert_allclose(means, [1.5, 6.0])


def test_bad_window_and_missing_scalar_are_named(tmp_path):
    with pytest.raises(ValueError, match="window=0: must be a positive number of frames"):
        window_means(np.array([1]), np.array([1.0]), window=0)
    log_scalar(tmp_path, "default", 0, "train/fps", [(1000, 1.0)])
    with pytest.raises(FileNotFoundError, match=r"logged 'world_model/heldout_generator_mse'"):
        main([str(tmp_path), "--scalar", "world_model/heldout_generator_mse", "--out", str(tmp_path / "out")])
