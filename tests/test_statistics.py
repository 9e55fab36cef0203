"""Results statistics: IQM and its bootstrap CI, t-interval bands, frames to a return, both input layouts."""
import json
import re

import numpy as np
import pytest
import yaml

from torchrl_mbae.experiments import plot_curves
from torchrl_mbae.experiments.statistics import (
    MULTIRUN_CURVE,
    final_scores,
    iqm_with_ci,
    markdown_table,
    mean_curve_ci,
    probability_of_improvement_with_ci,
    read_curves_dir,
    read_multirun,
    stack_runs,
    summarize,
    verdict,
)

FRAMES = np.arange(0, 1001, 100)


def ramp_runs(slope: float, offsets=(-1.0, 0.0, 1.0)) -> dict:
    """Runs whose mean curve is exactly ``slope * frames - 10``; the seeds differ by a constant."""
    return {seed: (FRAMES, slope * FRAMES - 10.0 + offset) for seed, offset in enumerate(offsets)}


def write_csv(path, frames, returns):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("".join(f"{frame},{value}\n" for frame, value in zip(frames, returns)))


def test_iqm_matches_hand_computation():
    # 8 scores: the IQM is the mean of the middle four, (3 + 4 + 5 + 6) / 4
    iqm, low, high = iqm_with_ci({"a": np.array([8.0, 1.0, 7.0, 2.0, 6.0, 3.0, 5.0, 4.0])}, reps=2_000)["a"]
    assert iqm == pytest.approx(4.5)
    assert low < iqm < high
    # 5 scores: one cut from each end, so the outlier does not move it
    assert iqm_with_ci({"b": np.array([0.0, 1.0, 2.0, 3.0, 1e6])}, reps=2_000)["b"][0] == pytest.approx(2.0)


def test_iqm_ci_is_reproducible_and_narrows_with_agreement():
    rng = np.random.default_rng(0)
    spread, tight = rng.normal(0.0, 10.0, size=5), rng.normal(0.0, 0.1, size=5)
    np.random.seed(7)
    first = iqm_with_ci({"spread": spread, "tight": tight}, reps=2_000, seed=3)
    # the bootstrap's seed is its own: NumPy's global generator is left where it was
    assert np.random.rand() == np.random.RandomState(7).rand()
    assert first == iqm_with_ci({"spread": spread, "tight": tight}, reps=2_000, seed=3)
    for iqm, low, high in first.values():
        assert low <= iqm <= high
    width = {arm: high - low for arm, (_, low, high) in first.items()}
    assert width["tight"] < width["spread"] / 10


def test_probability_of_improvement_counts_pairs_and_its_ci_excludes_a_half_only_when_one_arm_wins():
    # of the 4 pairs (x, y), 3 > 1, 3 > 2, 1 = 1 (half), 1 < 2: 2.5 / 4
    assert probability_of_improvement_with_ci(np.array([3.0, 1.0]), np.array([1.0, 2.0]), reps=200)[0] == 0.625
    rng = np.random.default_rng(0)
    better, worse = rng.normal(10.0, 1.0, size=5), rng.normal(0.0, 1.0, size=5)
    p, low, high = probability_of_improvement_with_ci(better, worse, reps=2_000)
    assert p == 1.0 and low > 0.5
    p_reverse = probability_of_improvement_with_ci(worse, better, reps=2_000)[0]
    assert p_reverse == 0.0
    overlapping = rng.normal(0.5, 1.0, size=5)
    p, low, high = probability_of_improvement_with_ci(overlapping, worse, reps=2_000)
    assert low < 0.5 < high
    assert p + probability_of_improvement_with_ci(worse, overlapping, reps=2_000)[0] == pytest.approx(1.0)


def test_t_interval_band_matches_hand_computation():
    returns = np.array([[1.0, 0.0], [2.0, 0.0], [6.0, 0.0]])
    mean, low, high = mean_curve_ci(returns)
    # mean 3, sample std sqrt(7), t(0.975, df=2) = 4.302653
    assert mean.tolist() == [3.0, 0.0]
    assert high[0] - mean[0] == pytest.approx(4.302653 * np.sqrt(7.0) / np.sqrt(3.0), rel=1e-6)
    assert low[1] == high[1] == 0.0
    assert np.isnan(mean_curve_ci(returns[:1])[1]).all()


def test_summary_frames_to_thresholds_baseline_and_speedup():
    curves = {"base": ramp_runs(0.01), "fast": ramp_runs(0.02)}
    summary = summarize(curves, baseline="base", last_k=2, thresholds=[-5.0, 0.0, 5.0], reps=500)
    # base's final score: the mean of its last two evals, 0.01 * (900 + 1000) / 2 - 10 = -0.5; fast's: 9 ± 1
    assert summary["baseline_final_return"] == pytest.approx(-0.5)
    base, fast = summary["arms"]["base"], summary["arms"]["fast"]
    assert base["frames_to_threshold"] == {"-5": 500, "0": 1000, "5": None}
    assert fast["frames_to_threshold"] == {"-5": 300, "0": 500, "5": 800}
    # -0.5 first reached at 1000 frames by base, at 500 by fast
    assert base["frames_to_baseline_final"] == 1000 and fast["frames_to_baseline_final"] == 500
    assert fast["speedup"] == pytest.approx(2.0) and base["speedup"] == pytest.approx(1.0)
    assert fast["final_scores"] == pytest.approx([8.0, 9.0, 10.0])
    assert fast["final_iqm"] == pytest.approx(9.0)
    low, high = fast["final_iqm_ci"]
    assert 8.0 <= low <= 9.0 <= high <= 10.0


def test_early_scores_are_each_runs_mean_eval_up_to_a_frame_and_rank_the_faster_arm():
    curves = {"base": ramp_runs(0.01), "fast": ramp_runs(0.02)}
    summary = summarize(curves, baseline="base", last_k=2, early_up_to=500, reps=500)
    base, fast = summary["arms"]["base"], summary["arms"]["fast"]
    # the evals at 0, 100, ..., 500: base's mean curve -10 ... -5 (mean -7.5), fast's -10 ... 0 (mean -5)
    assert base["early_scores"] == pytest.approx([-8.5, -7.5, -6.5])
    assert fast["early_scores"] == pytest.approx([-6.0, -5.0, -4.0])
    assert fast["early_iqm"] == pytest.approx(-5.0)
    # every fast run's early score is above every base run's
    assert fast["early_probability_of_improvement"][0] == 1.0
    assert base["early_probability_of_improvement"][0] == 0.5
    table = markdown_table(summary)
    assert "early IQM [95 % CI] (mean eval to 500)" in table and "| -5.0 [" in table
    assert "early" not in markdown_table(summarize(curves, baseline="base", last_k=2, reps=100))
    with pytest.raises(ValueError, match=re.escape("early_up_to=50: expected at least two evals at or before it")):
        summarize(curves, baseline="base", early_up_to=50)


def test_summary_rejects_unknown_baseline_and_window():
    curves = {"base": ramp_runs(0.01)}
    with pytest.raises(ValueError, match=re.escape("baseline 'cacla' is not among the arms ['base']")):
        summarize(curves, baseline="cacla")
    with pytest.raises(ValueError, match=re.escape("last_k=12: expected 1 ≤ last_k ≤ 11")):
        final_scores(stack_runs(curves["base"])[1], last_k=12)


def test_runs_are_compared_on_the_frames_they_share(tmp_path):
    write_csv(tmp_path / "a_seed0.csv", [0, 10, 20], [1.0, 2.0, 3.0])
    # a resumed run logs frame 10 twice: the later value counts
    write_csv(tmp_path / "a_seed1.csv", [0, 10, 10], [1.0, 9.0, 4.0])
    write_csv(tmp_path / "not_a_curve.csv", [0], [0.0])
    curves = read_curves_dir(tmp_path)
    assert list(curves) == ["a"] and sorted(curves["a"]) == [0, 1]
    frames, returns = stack_runs(curves["a"])
    assert frames.tolist() == [0, 10] and returns.tolist() == [[1.0, 2.0], [1.0, 4.0]]


def make_multirun(root, jobs):
    for job, overrides in enumerate(jobs):
        job_dir = root / str(job)
        (job_dir / ".hydra").mkdir(parents=True)
        (job_dir / ".hydra" / "overrides.yaml").write_text(yaml.safe_dump(overrides))
        write_csv(job_dir / MULTIRUN_CURVE, [0, 100], [-3.0 + job, -1.0 + job])


def test_multirun_arms_are_the_overrides_without_the_seed(tmp_path):
    make_multirun(tmp_path, [
        ["algo=td3", "mbae.enabled=false", "seed=0"],
        ["algo=td3", "mbae.enabled=false", "seed=1"],
        ["algo=td3", "mbae.enabled=true", "seed=0"],
    ])
    # a job that has not evaluated yet is skipped
    (tmp_path / "3" / ".hydra").mkdir(parents=True)
    (tmp_path / "3" / ".hydra" / "overrides.yaml").write_text(yaml.safe_dump(["algo=td3", "seed=2"]))
    curves = read_multirun(tmp_path)
    assert {arm: sorted(runs) for arm, runs in curves.items()} == {
        "algo=td3,mbae.enabled=false": [0, 1],
        "algo=td3,mbae.enabled=true": [0],
    }
    assert curves["algo=td3,mbae.enabled=true"][0][1].tolist() == [-1.0, 1.0]
    by_mbae = read_multirun(tmp_path, arm_keys=["mbae.enabled"])
    assert sorted(by_mbae) == ["mbae.enabled=false", "mbae.enabled=true"]
    # leaving the MBAE switch out of the key puts two seed-0 runs in one arm
    with pytest.raises(ValueError, match=re.escape("arm 'algo=td3' already has a run with seed=0")):
        read_multirun(tmp_path, ignore_keys=["seed", "mbae.enabled"])


def test_cli_writes_every_output_where_asked(tmp_path, capsys):
    curves = tmp_path / "curves"
    for arm, slope in (("base", 0.01), ("fast", 0.02)):
        for seed, (frames, returns) in ramp_runs(slope).items():
            write_csv(curves / f"{arm}_seed{seed}.csv", frames, returns)
    out = tmp_path / "out"
    summary = plot_curves.main([
        "--curves", str(curves), "--baseline", "base", "--last-k", "2", "--thresholds", "0", "--reps", "500",
        "--reference", "-3.7", "--plot", str(out / "curves.png"),
        "--summary-json", str(out / "summary.json"), "--summary-md", str(out / "summary.md"),
    ])
    assert json.loads((out / "summary.json").read_text()) == summary
    table = (out / "summary.md").read_text()
    assert table.strip() == capsys.readouterr().out.strip()
    assert "| fast | 3 | 9.0 [8.0, 10.0] | 500 | 500 | 2.00 |" in table
    assert (out / "curves.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_cli_plots_a_positive_scalar_on_a_log_axis(tmp_path, monkeypatch):
    import matplotlib.axes

    curves = tmp_path / "curves"
    for seed in range(3):
        write_csv(curves / f"model_seed{seed}.csv", [1000, 2000, 3000], [1e-2, 1e-4 * (seed + 1), 1e-5])
    labels, scales = [], []
    monkeypatch.setattr(matplotlib.axes.Axes, "set_ylabel", lambda self, label, **kw: labels.append(label))
    monkeypatch.setattr(matplotlib.axes.Axes, "set_yscale", lambda self, scale, **kw: scales.append(scale))
    plot_curves.main(["--curves", str(curves), "--baseline", "model", "--reps", "100", "--ylabel", "held-out MSE",
                      "--log-y", "--plot", str(tmp_path / "mse.png")])
    assert labels == ["held-out MSE (mean, 95 % t-interval over seeds)"] and scales == ["log"]
    assert (tmp_path / "mse.png").is_file()


def _curves(finals: dict[str, list[float]]) -> dict:
    """Flat curves at each run's final score, two evals each."""
    return {arm: {seed: (np.array([0, 10]), np.array([score, score])) for seed, score in enumerate(scores)}
            for arm, scores in finals.items()}


@pytest.mark.parametrize("shift, expected", [
    # every run of x above every run of y
    (20.0, ("holds", "does not hold (the other way)")),
    # P(x > y) = 0.68 on 10 runs each: the CI spans 0.5
    (2.0, ("inconclusive, points for", "inconclusive, points against")),
])
def test_the_verdict_rule_is_symmetric(shift, expected):
    base = np.arange(10.0)
    other = base + shift
    forward = summarize(_curves({"x": list(other), "y": list(base)}), baseline="y", last_k=1, reps=2000)
    backward = summarize(_curves({"x": list(other), "y": list(base)}), baseline="x", last_k=1, reps=2000)
    assert (forward["arms"]["x"]["verdict"], backward["arms"]["y"]["verdict"]) == expected
    # the same evidence read from the other side: P and its CI mirror about 0.5
    p, low, high = forward["arms"]["x"]["probability_of_improvement"]
    q, q_low, q_high = backward["arms"]["y"]["probability_of_improvement"]
    assert p + q == pytest.approx(1.0)
    assert low + q_high == pytest.approx(1.0, abs=0.02) and high + q_low == pytest.approx(1.0, abs=0.02)


def test_a_baseline_at_random_actions_level_is_not_tested():
    finals = {"x": [5.0, 6.0, 7.0, 8.0], "y": [-3.0, -2.5, -2.0, -1.5]}
    learning = summarize(_curves(finals), baseline="y", last_k=1, random_return=-10.0, reps=500)
    assert learning["baseline_learns"] and learning["arms"]["x"]["verdict"] == "holds"
    not_learning = summarize(_curves(finals), baseline="y", last_k=1, random_return=-1.0, reps=500)
    assert not not_learning["baseline_learns"]
    assert not_learning["arms"]["x"]["verdict"] == "not tested: the baseline does not learn"


def test_verdict_rejects_a_point_outside_its_interval():
    with pytest.raises(ValueError, match=r"probability=\(0.9, 0.1, 0.4\): expected \(P, low, high\)"):
        verdict((0.9, 0.1, 0.4))


def test_too_few_runs_get_no_verdict_either_way():
    one_each = summarize(_curves({"x": [5.0], "y": [1.0]}), baseline="y", last_k=1, reps=200)
    assert one_each["arms"]["x"]["verdict"] == "not tested: too few runs (1 and 1; a verdict needs 3 a side)"
    three_each = summarize(_curves({"x": [5.0, 6.0, 7.0], "y": [1.0, 2.0, 3.0]}), baseline="y", last_k=1, reps=200)
    assert three_each["arms"]["x"]["verdict"] == "holds"
