"""Statistics of evaluation curves over seeds: confidence bands, IQM final scores, frames to a return.

A *run* is one seed's eval curve, ``(frames, returns)``; an *arm* is a config variant with several
runs. Curves come from either layout the sweeps write:

* a curves folder of ``<arm>_seed<s>.csv`` files (:func:`read_curves_dir`, what
  :mod:`torchrl_mbae.experiments.sweep` writes), or
* a Hydra multirun folder (:func:`read_multirun`): each job folder holds ``.hydra/overrides.yaml``
  and ``logs/scalars/eval/reward.csv``; a job's arm is its overrides without the ``seed=`` one
  (which override keys are left out, or kept, is an argument).

The statistics follow Agarwal et al. (2021), "Deep RL at the edge of the statistical precipice":

* **final score** of a run: the mean of its last ``last_k`` evals; an arm's final score is the
  interquartile mean (IQM) of its runs' final scores, with a 95 % stratified-bootstrap confidence
  interval from ``rliable`` (``get_interval_estimates`` with ``metrics.aggregate_iqm``; one task, so
  the strata are the arm's runs). IQM is the mean of the middle 50 % of the scores after
  ``scipy.stats.trim_mean`` cuts ``floor(n / 4)`` from each end: with 3 seeds it is the plain
  mean, with 5 it drops the best and the worst seed.
* **learning-curve band**: at each eval frame, the mean over seeds with a Student-t 95 % interval
  (mean ± t₀.₉₇₅,ₙ₋₁ · s / √n). A percentile bootstrap over 3-5 seeds covers too little (it never
  leaves the range of the observed seeds), so the band uses the t-interval.
* **probability of improvement** of an arm over the baseline: ``P(X > Y)`` for a run ``X`` of the
  arm and a run ``Y`` of the baseline, from their final scores (ties count half), with a 95 %
  stratified-bootstrap CI (``metrics.probability_of_improvement``): an interval that excludes 0.5 says
  which arm ends better more robustly than two overlapping IQM intervals can;
* **verdict** on "the arm is better than the baseline": one symmetric rule on that CI (:func:`verdict`):
  holds above 0.5, does not hold below it, inconclusive (with its direction) across it, and not tested
  against a baseline that ends at or below random actions;
* **frames to a return**: the first eval frame at which the arm's mean curve is at least the return;
  the speed-up of an arm is the frames the baseline arm needs to reach its own final return divided
  by the frames the arm needs to reach it.
* **early score** of a run (optional, ``early_up_to``): the mean of its evals up to a frame, the area
  under its curve there over the frames, a per-run measure of learning speed that the thresholds of
  one mean curve are not; its IQM and probability of improvement are computed as for the final score.
"""
from __future__ import annotations

import csv
import re
import warnings
from collections import defaultdict
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import scipy.stats
import yaml

Run = tuple[np.ndarray, np.ndarray]
"""One seed's eval curve: frames (int) and returns (float), frames increasing."""
Curves = dict[str, dict[int | str, Run]]
"""``{arm: {seed: run}}``."""

_CURVE_NAME = re.compile(r"(?P<arm>.+)_seed(?P<seed>\d+)\.csv")
MULTIRUN_CURVE = Path("logs") / "scalars" / "eval" / "reward.csv"


def read_curve_csv(path: Path) -> Run:
    """A ``step,value`` CSV (TorchRL's ``CSVLogger`` scalar file) as ``(frames, returns)``.

    A frame logged twice (a resumed run evaluates again from its checkpoint) keeps its last value.
    """
    by_frame: dict[int, float] = {}
    with open(path) as file:
        for row in csv.reader(file):
            by_frame[int(float(row[0]))] = float(row[1])
    if not by_frame:
        raise ValueError(f"{path}: no eval rows")
    frames = np.array(sorted(by_frame))
    return frames, np.array([by_frame[frame] for frame in frames])


def read_curves_dir(curves_dir: Path) -> Curves:
    """``{arm: {seed: run}}`` from a folder of ``<arm>_seed<s>.csv`` files."""
    curves: Curves = defaultdict(dict)
    for path in sorted(Path(curves_dir).glob("*.csv")):
        match = _CURVE_NAME.fullmatch(path.name)
        if match is not None:
            curves[match["arm"]][int(match["seed"])] = read_curve_csv(path)
    if not curves:
        raise ValueError(f"{curves_dir}: no <arm>_seed<s>.csv files")
    return dict(curves)


def read_multirun(
    multirun_dir: Path,
    *,
    ignore_keys: Sequence[str] = ("seed",),
    arm_keys: Sequence[str] | None = None,
    seed_key: str = "seed",
) -> Curves:
    """``{arm: {seed: run}}`` from a Hydra multirun folder, one job per run.

    A job's arm is its overrides (in the order Hydra wrote them, joined by ``,``) restricted to
    ``arm_keys`` when given, otherwise without those in ``ignore_keys``; its seed is the value of the
    ``seed_key`` override (the job folder's name when there is none). Jobs without an eval curve yet
    are skipped.

    Examples:
        >>> import tempfile
        >>> root = Path(tempfile.mkdtemp())
        >>> for job, overrides in enumerate([["mbae=off", "seed=0"], ["mbae=off", "seed=1"], ["mbae=on", "seed=0"]]):
        ...     job_dir = root / "multirun" / str(job)
        ...     (job_dir / ".hydra").mkdir(parents=True)
        ...     (job_dir / MULTIRUN_CURVE).parent.mkdir(parents=True)
        ...     _ = (job_dir / ".hydra" / "overrides.yaml").write_text(yaml.safe_dump(overrides))
        ...     _ = (job_dir / MULTIRUN_CURVE).write_text("0,-3.0\\n100,-1.0\\n")
        >>> {arm: sorted(runs) for arm, runs in read_multirun(root / "multirun").items()}
        {'mbae=off': [0, 1], 'mbae=on': [0]}
    """
    curves: Curves = defaultdict(dict)
    for overrides_file in sorted(Path(multirun_dir).glob("**/.hydra/overrides.yaml")):
        job_dir = overrides_file.parent.parent
        if not (job_dir / MULTIRUN_CURVE).is_file():
            continue
        overrides = [str(item) for item in yaml.safe_load(overrides_file.read_text()) or []]
        by_key = {item.partition("=")[0].lstrip("+~"): item for item in overrides}
        kept = [by_key[key] for key in arm_keys if key in by_key] if arm_keys is not None else [
            item for key, item in by_key.items() if key not in ignore_keys
        ]
        arm = ",".join(kept) or "default"
        seed: int | str = job_dir.name
        if seed_key in by_key:
            value = by_key[seed_key].partition("=")[2]
            seed = int(value) if value.lstrip("-").isdigit() else value
        if seed in curves[arm]:
            raise ValueError(f"{job_dir}: arm {arm!r} already has a run with {seed_key}={seed}")
        curves[arm][seed] = read_curve_csv(job_dir / MULTIRUN_CURVE)
    if not curves:
        raise ValueError(f"{multirun_dir}: no job folder with .hydra/overrides.yaml and {MULTIRUN_CURVE}")
    return dict(curves)


def stack_runs(runs: Mapping[int | str, Run]) -> tuple[np.ndarray, np.ndarray]:
    """The eval frames every run has, and the ``(runs, frames)`` matrix of returns at them.

    Examples:
        >>> runs = {0: (np.array([0, 10, 20]), np.array([1.0, 3.0, 4.0])), 1: (np.array([0, 10]), np.array([3.0, 5.0]))}
        >>> frames, returns = stack_runs(runs)
        >>> frames.tolist(), returns.tolist()
        ([0, 10], [[1.0, 3.0], [3.0, 5.0]])
    """
    common = sorted(set.intersection(*(set(frames.tolist()) for frames, _ in runs.values())))
    if not common:
        raise ValueError(f"runs {sorted(runs, key=str)} share no eval frame")
    rows = [returns[np.searchsorted(frames, common)] for frames, returns in runs.values()]
    return np.array(common), np.stack(rows)


def mean_curve_ci(returns: np.ndarray, *, confidence: float = 0.95) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean over runs (rows) at each eval and its Student-t ``confidence`` interval (NaN for one run).

    Examples:
        >>> mean, low, high = mean_curve_ci(np.array([[1.0], [2.0], [3.0]]))
        >>> mean.tolist(), round(float(high[0] - mean[0]), 4)  # t(0.975, 2) * 1 / sqrt(3)
        ([2.0], 2.4841)
    """
    mean = returns.mean(0)
    num_runs = returns.shape[0]
    if num_runs < 2:
        nan = np.full_like(mean, np.nan)
        return mean, nan, nan
    half_width = scipy.stats.t.ppf(0.5 + confidence / 2, num_runs - 1) * returns.std(0, ddof=1) / np.sqrt(num_runs)
    return mean, mean - half_width, mean + half_width


def final_scores(returns: np.ndarray, *, last_k: int) -> np.ndarray:
    """Each run's final score: the mean of its last ``last_k`` evals (``returns`` is runs × evals)."""
    if not 1 <= last_k <= returns.shape[1]:
        raise ValueError(f"last_k={last_k}: expected 1 ≤ last_k ≤ {returns.shape[1]} (the evals every run has)")
    return returns[:, -last_k:].mean(1)


def early_scores(frames: np.ndarray, returns: np.ndarray, *, up_to: int) -> np.ndarray:
    """Each run's early score: the mean of its evals at frames ``≤ up_to`` (``returns`` is runs × evals).

    Examples:
        >>> early_scores(np.array([0, 10, 20]), np.array([[-4.0, -2.0, 0.0], [-6.0, -6.0, 6.0]]), up_to=10)
        array([-3., -6.])
    """
    kept = frames <= up_to
    if kept.sum() < 2:
        raise ValueError(f"early_up_to={up_to}: expected at least two evals at or before it (the evals are at {frames.tolist()})")
    return returns[:, kept].mean(1)


def _stratified_bootstrap(score_dict: Mapping[str, object], metric, *, reps: int, confidence: float, seed: int):
    """rliable's ``get_interval_estimates``, repeatable for a seed."""
    from rliable import library

    # rliable's StratifiedBootstrap draws its resamples from NumPy's global generator (whatever
    # random_state says), so that generator is seeded for the call and restored afterwards
    global_state = np.random.get_state()
    np.random.seed(seed)
    try:
        with warnings.catch_warnings():
            # arch (under rliable) asks for a Generator instead of the RandomState rliable passes it
            warnings.filterwarnings("ignore", message="random_state is deprecated", category=FutureWarning)
            return library.get_interval_estimates(
                score_dict, metric, reps=reps, confidence_interval_size=confidence, random_state=np.random.RandomState(seed)
            )
    finally:
        np.random.set_state(global_state)


def iqm(scores: np.ndarray) -> float:
    """The interquartile mean of per-run scores, as rliable's ``aggregate_iqm``: the mean after
    ``floor(n / 4)`` runs are cut from each end (with 3 runs, the plain mean).

    Examples:
        >>> iqm(np.array([0.0, 1.0, 2.0, 3.0, 100.0])), iqm(np.array([1.0, 2.0, 6.0]))
        (2.0, 3.0)
    """
    return float(scipy.stats.trim_mean(np.asarray(scores, dtype=float), 0.25))


def iqm_with_ci(
    scores: Mapping[str, np.ndarray], *, reps: int = 10_000, confidence: float = 0.95, seed: int = 0
) -> dict[str, tuple[float, float, float]]:
    """``{arm: (IQM, CI low, CI high)}`` of each arm's per-run scores, by rliable's stratified bootstrap.

    Examples:
        >>> iqm, low, high = iqm_with_ci({"a": np.array([0.0, 1.0, 2.0, 3.0, 100.0])}, reps=500)["a"]
        >>> iqm  # the mean of 1, 2, 3: one seed cut from each end
        2.0
        >>> bool(low <= iqm <= high)
        True
    """
    from rliable import metrics

    score_matrices = {arm: np.asarray(values, dtype=float).reshape(-1, 1) for arm, values in scores.items()}
    points, intervals = _stratified_bootstrap(
        score_matrices, lambda matrix: np.array([metrics.aggregate_iqm(matrix)]), reps=reps, confidence=confidence, seed=seed
    )
    return {arm: (float(points[arm][0]), float(intervals[arm][0, 0]), float(intervals[arm][1, 0])) for arm in scores}


def probability_of_improvement_with_ci(
    scores: np.ndarray, baseline_scores: np.ndarray, *, reps: int = 10_000, confidence: float = 0.95, seed: int = 0
) -> tuple[float, float, float]:
    """``P(X > Y)`` (ties count half) of a run ``X`` of one arm over a run ``Y`` of the baseline, with its
    stratified-bootstrap CI: rliable's ``probability_of_improvement`` (Agarwal et al., 2021, §4.3).

    Examples:
        >>> p, low, high = probability_of_improvement_with_ci(np.array([3.0, 4.0]), np.array([1.0, 2.0]), reps=200)
        >>> p, bool(low <= p <= high)
        (1.0, True)
    """
    from rliable import metrics

    pair = (np.asarray(scores, dtype=float).reshape(-1, 1), np.asarray(baseline_scores, dtype=float).reshape(-1, 1))
    points, intervals = _stratified_bootstrap(
        {"pair": pair}, metrics.probability_of_improvement, reps=reps, confidence=confidence, seed=seed
    )
    low, high = np.asarray(intervals["pair"]).reshape(2)
    return float(points["pair"]), float(low), float(high)


#: The fewest runs a side for a verdict: with fewer, the bootstrap CI of P is degenerate.
MIN_RUNS_FOR_VERDICT = 3


def verdict(probability: Sequence[float], *, baseline_learns: bool = True, runs: tuple[int, int] | None = None) -> str:
    """The one verdict rule on the claim "the arm is better than the baseline", from ``P(X > Y)`` and its CI.

    Symmetric in the two arms: swapping them turns "holds" into "does not hold" and back.

    * ``"holds"``: the CI's lower bound is above 0.5;
    * ``"does not hold (the other way)"``: its upper bound is below 0.5;
    * ``"inconclusive, points for"`` / ``"… against"`` / ``"… neither way"``: otherwise, with the direction
      of the point estimate;
    * ``"not tested: the baseline does not learn"``: when ``baseline_learns`` is false (a baseline that
      ends at or below random actions), whatever ``P`` says;
    * ``"not tested: too few runs"``: when ``runs`` (the two arms' run counts) has fewer than
      ``MIN_RUNS_FOR_VERDICT`` on a side, where one run's bootstrap CI is its own point.

    Args:
        probability: ``(P, CI low, CI high)``, as :func:`probability_of_improvement_with_ci` returns.

    Keyword Args:
        baseline_learns (bool): whether the baseline ends above random actions. Defaults to ``True``.
        runs (tuple of int, optional): the arm's and the baseline's numbers of runs. Defaults to ``None``.

    Examples:
        >>> verdict((0.9, 0.6, 1.0)), verdict((0.1, 0.0, 0.4)), verdict((0.64, 0.24, 1.0))
        ('holds', 'does not hold (the other way)', 'inconclusive, points for')
        >>> verdict((0.24, 0.0, 0.64)), verdict((0.5, 0.2, 0.8)), verdict((1.0, 1.0, 1.0), baseline_learns=False)
        ('inconclusive, points against', 'inconclusive, points neither way', 'not tested: the baseline does not learn')
        >>> verdict((0.0, 0.0, 0.0), runs=(1, 1))
        'not tested: too few runs (1 and 1; a verdict needs 3 a side)'
    """
    point, low, high = (float(value) for value in probability)
    if not low <= point <= high:
        raise ValueError(f"probability={tuple(probability)}: expected (P, low, high) with low <= P <= high")
    if not baseline_learns:
        return "not tested: the baseline does not learn"
    if runs is not None and min(runs) < MIN_RUNS_FOR_VERDICT:
        return f"not tested: too few runs ({runs[0]} and {runs[1]}; a verdict needs {MIN_RUNS_FOR_VERDICT} a side)"
    if low > 0.5:
        return "holds"
    if high < 0.5:
        return "does not hold (the other way)"
    direction = "for" if point > 0.5 else "against" if point < 0.5 else "neither way"
    return f"inconclusive, points {direction}"


def frames_to_reach(frames: np.ndarray, returns: np.ndarray, threshold: float) -> int | None:
    """The first eval frame at which ``returns`` is at least ``threshold`` (``None``: never).

    Examples:
        >>> frames_to_reach(np.array([0, 10, 20]), np.array([-5.0, -1.0, 0.0]), -2.0)
        10
    """
    reached = np.nonzero(returns >= threshold)[0]
    return int(frames[reached[0]]) if reached.size else None


def summarize(
    curves: Curves,
    *,
    baseline: str,
    last_k: int = 3,
    thresholds: Sequence[float] = (),
    early_up_to: int | None = None,
    random_return: float | None = None,
    reps: int = 10_000,
    seed: int = 0,
) -> dict:
    """Per arm: runs, final-score IQM with its 95 % CI, the probability that a run of the arm ends
    better than a run of the baseline (with its 95 % CI) and its :func:`verdict`, frames to each threshold
    and to the baseline arm's final return (the mean over its runs of their final scores), and the speed-up
    over the baseline; with ``early_up_to``, the early scores' IQM, probability of improvement and verdict
    too. With ``random_return`` (random actions' return), a baseline whose final IQM is at or below it does
    not learn, and its comparisons are "not tested".
    """
    if baseline not in curves:
        raise ValueError(f"baseline {baseline!r} is not among the arms {sorted(curves)}")
    stacked = {arm: stack_runs(runs) for arm, runs in curves.items()}
    scores = {arm: final_scores(returns, last_k=last_k) for arm, (_, returns) in stacked.items()}
    iqms = iqm_with_ci(scores, reps=reps, seed=seed)
    early = None
    if early_up_to is not None:
        early = {arm: early_scores(frames, returns, up_to=early_up_to) for arm, (frames, returns) in stacked.items()}
        early_iqms = iqm_with_ci(early, reps=reps, seed=seed)
    baseline_final = float(scores[baseline].mean())
    baseline_learns = random_return is None or iqms[baseline][0] > random_return
    base_frames, base_returns = stacked[baseline]
    baseline_frames = frames_to_reach(base_frames, base_returns.mean(0), baseline_final)
    arms = {}
    for arm, (frames, returns) in stacked.items():
        mean = returns.mean(0)
        to_baseline = frames_to_reach(frames, mean, baseline_final)
        improvement = probability_of_improvement_with_ci(scores[arm], scores[baseline], reps=reps, seed=seed)
        arms[arm] = {
            "seeds": sorted(curves[arm], key=str),
            "last_frame": int(frames[-1]),
            "final_scores": scores[arm].tolist(),
            "final_iqm": iqms[arm][0],
            "final_iqm_ci": list(iqms[arm][1:]),
            "final_mean": float(scores[arm].mean()),
            "probability_of_improvement": list(improvement),
            "verdict": verdict(improvement, baseline_learns=baseline_learns, runs=(len(scores[arm]), len(scores[baseline]))),
            "frames_to_threshold": {f"{t:g}": frames_to_reach(frames, mean, t) for t in thresholds},
            "frames_to_baseline_final": to_baseline,
            "speedup": baseline_frames / to_baseline if baseline_frames is not None and to_baseline else None,
        }
        if early is not None:
            early_improvement = probability_of_improvement_with_ci(early[arm], early[baseline], reps=reps, seed=seed)
            arms[arm].update({
                "early_scores": early[arm].tolist(),
                "early_iqm": early_iqms[arm][0],
                "early_iqm_ci": list(early_iqms[arm][1:]),
                "early_probability_of_improvement": list(early_improvement),
                "early_verdict": verdict(early_improvement, baseline_learns=baseline_learns,
                                         runs=(len(early[arm]), len(early[baseline]))),
            })
    return {
        "baseline": baseline,
        "baseline_final_return": baseline_final,
        "baseline_frames_to_own_final": baseline_frames,
        "last_k": last_k,
        "early_up_to": early_up_to,
        "random_return": random_return,
        "baseline_learns": baseline_learns,
        "bootstrap": {"reps": reps, "seed": seed, "confidence": 0.95},
        "curve_band": "Student-t 95 % interval of the mean over seeds",
        "arms": arms,
    }


def markdown_table(summary: dict) -> str:
    """The summary as a markdown table, one row per arm.

    Examples:
        >>> runs = {0: (np.array([0, 10]), np.array([-2.0, 0.0])), 1: (np.array([0, 10]), np.array([-4.0, 2.0]))}
        >>> print(markdown_table(summarize({"a": runs}, baseline="a", last_k=1, thresholds=[-1], reps=100)))
        | arm | seeds | final IQM [95 % CI] (last 1 evals) | frames to -1 | frames to a's final (1.0) | speed-up | P(final > a's) [95 % CI] | verdict (final) |
        |---|---|---|---|---|---|---|---|
        | a | 2 | 1.0 [0.0, 2.0] | 10 | 10 | 1.00 | 0.50 [0.00, 1.00] | — |
    """

    def frames(value: int | None) -> str:
        return "not reached" if value is None else f"{value:,}"

    thresholds = next(iter(summary["arms"].values()))["frames_to_threshold"]
    header = [
        "arm",
        "seeds",
        f"final IQM [95 % CI] (last {summary['last_k']} evals)",
        *(f"frames to {t}" for t in thresholds),
        f"frames to {summary['baseline']}'s final ({summary['baseline_final_return']:.1f})",
        "speed-up",
        f"P(final > {summary['baseline']}'s) [95 % CI]",
        "verdict (final)",
    ]
    early_up_to = summary.get("early_up_to")
    if early_up_to is not None:
        header += [f"early IQM [95 % CI] (mean eval to {early_up_to:,})", f"P(early > {summary['baseline']}'s) [95 % CI]",
                   "verdict (early)"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for arm, row in sorted(summary["arms"].items()):
        low, high = row["final_iqm_ci"]
        cells = [
            arm,
            str(len(row["seeds"])),
            f"{row['final_iqm']:.1f} [{low:.1f}, {high:.1f}]",
            *(frames(value) for value in row["frames_to_threshold"].values()),
            frames(row["frames_to_baseline_final"]),
            "—" if row["speedup"] is None else f"{row['speedup']:.2f}",
            "{:.2f} [{:.2f}, {:.2f}]".format(*row["probability_of_improvement"]),
            "—" if arm == summary["baseline"] else row["verdict"],
        ]
        if early_up_to is not None:
            low, high = row["early_iqm_ci"]
            cells += [f"{row['early_iqm']:.1f} [{low:.1f}, {high:.1f}]",
                      "{:.2f} [{:.2f}, {:.2f}]".format(*row["early_probability_of_improvement"]),
                      "—" if arm == summary["baseline"] else row["early_verdict"]]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)
