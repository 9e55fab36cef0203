"""Learning curves from a sweep: mean ± std of ``eval/reward`` per arm, and frames-to-threshold.

Reads ``<results>/curves/<arm>_seed<s>.csv`` (written by :mod:`torchrl_mbae.experiments.sweep`),
plots every arm's mean and standard deviation over seeds against frames, and reports for each arm the
frames its mean curve first needs to reach the baseline arm's final mean return. Writes
``learning_curves.png``, ``summary.json`` and ``summary.md`` into ``<results>``.

Usage::

    python -m torchrl_mbae.experiments.plot_curves --results docs/results/particle10d --baseline cacla
"""
from __future__ import annotations

import argparse
import csv
import json
import re
from collections import defaultdict
from pathlib import Path

import numpy as np

_CURVE_NAME = re.compile(r"(?P<arm>.+)_seed(?P<seed>\d+)\.csv")


def read_curves(curves_dir: Path) -> dict[str, dict[int, tuple[np.ndarray, np.ndarray]]]:
    """``{arm: {seed: (frames, returns)}}`` from a sweep's curve files."""
    curves: dict[str, dict[int, tuple[np.ndarray, np.ndarray]]] = defaultdict(dict)
    for path in sorted(curves_dir.glob("*.csv")):
        match = _CURVE_NAME.fullmatch(path.name)
        if match is None:
            continue
        with open(path) as file:
            rows = [(int(step), float(value)) for step, value in csv.reader(file)]
        frames, returns = (np.array(column) for column in zip(*rows))
        curves[match["arm"]][int(match["seed"])] = (frames, returns)
    return dict(curves)


def mean_curve(runs: dict[int, tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Frames, mean and std over seeds, on the eval frames all seeds share.

    Examples:
        >>> runs = {0: (np.array([0, 10]), np.array([1.0, 3.0])), 1: (np.array([0, 10]), np.array([3.0, 5.0]))}
        >>> [values.tolist() for values in mean_curve(runs)]
        [[0, 10], [2.0, 4.0], [1.0, 1.0]]
    """
    common = sorted(set.intersection(*(set(frames.tolist()) for frames, _ in runs.values())))
    stacked = np.stack(
        [np.array([dict(zip(frames.tolist(), returns))[f] for f in common]) for frames, returns in runs.values()]
    )
    return np.array(common), stacked.mean(0), stacked.std(0)


def frames_to_reach(frames: np.ndarray, returns: np.ndarray, threshold: float) -> int | None:
    """The first eval frame count at which ``returns`` is at least ``threshold`` (``None``: never).

    Examples:
        >>> frames_to_reach(np.array([0, 10, 20]), np.array([-5.0, -1.0, 0.0]), -2.0)
        10
    """
    reached = np.nonzero(returns >= threshold)[0]
    return int(frames[reached[0]]) if reached.size else None


def summarize(curves, *, baseline: str, final_window: int, thresholds: tuple[float, ...] = ()) -> dict:
    """Per arm: seeds, final mean ± std (mean of the last ``final_window`` evals), frames to the baseline's
    final return and to each of ``thresholds``."""
    means = {arm: mean_curve(runs) for arm, runs in curves.items()}
    if baseline not in means:
        raise ValueError(f"baseline {baseline!r} is not among the arms {sorted(means)}")
    baseline_final = float(means[baseline][1][-final_window:].mean())
    summary = {"baseline": baseline, "baseline_final_return": baseline_final, "final_window": final_window, "arms": {}}
    for arm, (frames, mean, std) in means.items():
        finals = [returns[-final_window:].mean() for _, returns in curves[arm].values()]
        summary["arms"][arm] = {
            "seeds": sorted(curves[arm]),
            "final_return_mean": float(np.mean(finals)),
            "final_return_std": float(np.std(finals)),
            "first_return_mean": float(mean[0]),
            "frames": int(frames[-1]),
            "frames_to_baseline_final": frames_to_reach(frames, mean, baseline_final),
            "frames_to_threshold": {str(t): frames_to_reach(frames, mean, t) for t in thresholds},
        }
    return summary


def plot(curves, summary: dict, path: Path, *, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axis = plt.subplots(figsize=(7, 4.2))
    for arm, runs in sorted(curves.items()):
        frames, mean, std = mean_curve(runs)
        axis.plot(frames, mean, label=f"{arm} ({len(runs)} seeds)")
        axis.fill_between(frames, mean - std, mean + std, alpha=0.2)
    axis.axhline(summary["baseline_final_return"], color="grey", linestyle=":", linewidth=1,
                 label=f"{summary['baseline']} final")
    axis.set_xlabel("environment frames")
    axis.set_ylabel("eval return (deterministic policy)")
    axis.set_title(title)
    axis.legend()
    axis.grid(alpha=0.3)
    figure.tight_layout()
    figure.savefig(path, dpi=120)


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--results", type=Path, required=True)
    parser.add_argument("--baseline", required=True, help="the arm whose final return is the threshold")
    parser.add_argument("--final-window", type=int, default=3, help="evals averaged for a final return")
    parser.add_argument("--title", default=None)
    parser.add_argument("--thresholds", type=float, nargs="*", default=[], help="further returns to time")
    args = parser.parse_args(argv)
    curves = read_curves(args.results / "curves")
    summary = summarize(curves, baseline=args.baseline, final_window=args.final_window,
                        thresholds=tuple(args.thresholds))
    plot(curves, summary, args.results / "learning_curves.png", title=args.title or args.results.name)
    (args.results / "summary.json").write_text(json.dumps(summary, indent=2))
    def frames(value: int | None) -> str:
        return "not reached" if value is None else f"{value:,}"

    extra = "".join(f" frames to reach {t:g} |" for t in args.thresholds)
    lines = [
        f"| arm | seeds | final return (mean ± std over seeds, last {args.final_window} evals) "
        f"| frames to reach {args.baseline}'s final ({summary['baseline_final_return']:.1f}) |{extra}",
        "|---|---|---|---|" + "---|" * len(args.thresholds),
    ]
    for arm, row in sorted(summary["arms"].items()):
        reached = "".join(f" {frames(row['frames_to_threshold'][str(t)])} |" for t in args.thresholds)
        lines.append(
            f"| {arm} | {len(row['seeds'])} | {row['final_return_mean']:.1f} ± {row['final_return_std']:.1f} | "
            f"{frames(row['frames_to_baseline_final'])} |{reached}"
        )
    (args.results / "summary.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return summary


if __name__ == "__main__":
    main()
