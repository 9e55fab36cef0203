"""The check of a seed batch against separate runs reads the batch's seed folders and compares like with like."""
import json

import pytest
import yaml

from torchrl_mbae.experiments.batch_vs_separate import main

SEEDS = [10, 11, 12, 13]


def _write_curve(path, returns):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("".join(f"{frame},{value}\n" for frame, value in zip((0, 100, 200, 300), returns)))


def _runs(tmp_path, offset: float):
    batch, separate = tmp_path / "batch", tmp_path / "curves"
    for k, seed in enumerate(SEEDS):
        seed_dir = batch / f"seed_{k}"
        (seed_dir / ".hydra").mkdir(parents=True)
        (seed_dir / ".hydra" / "overrides.yaml").write_text(yaml.safe_dump(["mbae.enabled=false", f"seed={seed}"]))
        (seed_dir / "provenance.json").write_text("{}")
        returns = [-100.0 + 10 * seed + step for step in (0, 20, 40, 60)]
        _write_curve(seed_dir / "logs" / "scalars" / "eval" / "reward.csv", [value + offset for value in returns])
        _write_curve(separate / f"cacla_seed{seed}.csv", returns)
    return batch, separate


def test_a_batch_equal_to_its_separate_runs_shows_no_difference(tmp_path):
    batch, separate = _runs(tmp_path, offset=0.0)
    result = main([str(batch), str(separate), "--arm", "cacla", "--reps", "500", "--out", str(tmp_path / "check.json"),
                   "--copy-curves", str(tmp_path / "copied")])
    assert result["seeds"] == SEEDS
    assert result["mean_abs_curve_difference"]["same_seed_batch_vs_separate"] == 0.0
    assert result["mean_abs_curve_difference"]["separate_runs_of_two_seeds"] > 0
    assert result["p_batch_above_separate"]["p"] == pytest.approx(0.5)
    assert result["mann_whitney_u"]["p_value"] == pytest.approx(1.0)
    assert json.loads((tmp_path / "check.json").read_text())["seeds"] == SEEDS
    assert sorted(path.name for path in (tmp_path / "copied").iterdir())[:2] == [
        "cacla_seed10.csv", "cacla_seed10.provenance.json"]


def test_a_batch_above_its_separate_runs_is_seen(tmp_path):
    batch, separate = _runs(tmp_path, offset=50.0)
    result = main([str(batch), str(separate), "--arm", "cacla", "--reps", "500"])
    assert result["p_batch_above_separate"]["p"] == 1.0
    assert result["final_iqm"]["batch"]["iqm"] == pytest.approx(result["final_iqm"]["separate"]["iqm"] + 50.0)
    assert result["mean_abs_curve_difference"]["same_seed_batch_vs_separate"] == pytest.approx(50.0)
