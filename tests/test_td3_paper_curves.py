"""The TD3 paper's published curves, written as curve CSVs that the results tools read as one more arm."""
import numpy as np
import pytest

from torchrl_mbae.experiments.statistics import read_curves_dir
from research.td3_paper_curves import EVAL_EVERY, main

pytestmark = pytest.mark.research


def test_the_paper_curves_round_trip_into_an_arm_cut_at_the_budget(tmp_path):
    rng = np.random.default_rng(0)
    published = {seed: rng.normal(size=201) for seed in (0, 1, 7)}
    for seed, curve in published.items():
        np.save(tmp_path / f"TD3_HalfCheetah-v1_{seed}.npy", curve)
    (tmp_path / "notes.npy").write_bytes(b"")  # not a curve file: ignored
    main([str(tmp_path), "--out", str(tmp_path / "curves"), "--up-to", "100000"])
    arm = read_curves_dir(tmp_path / "curves")["td3_paper"]
    assert sorted(arm) == [0, 1, 7]
    for seed, (frames, returns) in arm.items():
        np.testing.assert_array_equal(frames, np.arange(0, 100_001, EVAL_EVERY))
        np.testing.assert_array_equal(returns, published[seed][:21])


def test_bad_input_names_the_value(tmp_path):
    with pytest.raises(ValueError, match="no TD3_<env>_<seed>.npy files"):
        main([str(tmp_path), "--out", str(tmp_path / "curves"), "--up-to", "1000"])
    with pytest.raises(ValueError, match="up_to=-5: must be at least 0"):
        main([str(tmp_path), "--out", str(tmp_path / "curves"), "--up-to", "-5"])
