"""Learning curves with 95 % CIs per arm, and the final-score IQM table, from a sweep's eval curves.

The input is either a curves folder of ``<arm>_seed<s>.csv`` files (``--curves``) or a Hydra
multirun folder (``--multirun``; a job's arm is its overrides without ``seed=``, see
``--ignore-key`` / ``--arm-key``). The statistics are those of
:mod:`torchrl_mbae.experiments.statistics`: a Student-t band over seeds on the curves; the IQM of the
per-seed final scores (mean of the last ``--last-k`` evals) with a 95 % stratified-bootstrap CI
(rliable); frames to ``--thresholds`` and to the baseline arm's final return, and the speed-up; with
``--early-up-to FRAMES``, each run's mean eval up to that frame (its learning speed), as an IQM and a
probability of improvement. Each output is written only where its path is given; the table is always printed.

Usage::

    python -m torchrl_mbae.experiments.plot_curves --curves docs/results/particle10d/curves \\
        --baseline cacla --last-k 3 --thresholds -120 -100 -80 --reference -3.7 \\
        --plot learning_curves.png --summary-json summary.json --summary-md summary.md
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from torchrl_mbae.experiments.statistics import (
    Curves,
    markdown_table,
    mean_curve_ci,
    read_curves_dir,
    read_multirun,
    stack_runs,
    summarize,
)


def plot(
    curves: Curves,
    path: Path,
    *,
    title: str,
    reference: float | None = None,
    reference_label: str = "reference",
    ylabel: str = "eval return",
    log_y: bool = False,
) -> None:
    """Each arm's mean eval return (or other curve) over seeds against frames, with its 95 % t-interval band."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axis = plt.subplots(figsize=(7, 4.2))
    for arm, runs in sorted(curves.items()):
        frames, returns = stack_runs(runs)
        mean, low, high = mean_curve_ci(returns)
        axis.plot(frames, mean, label=f"{arm} ({len(runs)} seeds)")
        axis.fill_between(frames, low, high, alpha=0.2)
    if reference is not None:
        axis.axhline(reference, color="grey", linestyle=":", linewidth=1, label=reference_label)
    axis.set_xlabel("environment frames")
    axis.set_ylabel(f"{ylabel} (mean, 95 % t-interval over seeds)")
    if log_y:
        axis.set_yscale("log")
    axis.set_title(title)
    axis.legend(fontsize="small")
    axis.grid(alpha=0.3)
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=120)
    plt.close(figure)


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--curves", type=Path, help="folder of <arm>_seed<s>.csv files")
    source.add_argument("--multirun", type=Path, help="Hydra multirun folder (one job folder per run)")
    parser.add_argument("--ignore-key", action="append", default=None,
                        help="multirun: override key left out of the arm name (repeatable; default: seed)")
    parser.add_argument("--arm-key", action="append", default=None,
                        help="multirun: override key that makes the arm name (repeatable; default: all but --ignore-key)")
    parser.add_argument("--seed-key", default="seed", help="multirun: the override that names the seed")
    parser.add_argument("--baseline", required=True, help="the arm whose final return the others are timed to")
    parser.add_argument("--last-k", type=int, default=3, help="evals averaged into a run's final score")
    parser.add_argument("--thresholds", type=float, nargs="*", default=[], help="returns to time the mean curves to")
    parser.add_argument("--early-up-to", type=int, default=None,
                        help="also score each run by its mean eval up to this frame (learning speed, per run)")
    parser.add_argument("--random-return", type=float, default=None,
                        help="random actions' return: a baseline that ends at or below it makes its comparisons 'not tested'")
    parser.add_argument("--reps", type=int, default=10_000, help="bootstrap replications")
    parser.add_argument("--bootstrap-seed", type=int, default=0)
    parser.add_argument("--reference", type=float, default=None, help="a horizontal reference return on the plot")
    parser.add_argument("--reference-label", default="reference")
    parser.add_argument("--title", default=None)
    parser.add_argument("--ylabel", default="eval return", help="what the curves are, e.g. a scalar_curves scalar")
    parser.add_argument("--log-y", action="store_true", help="a log-scale y axis (an error that falls by decades)")
    parser.add_argument("--plot", type=Path, default=None, help="where the learning-curve figure goes")
    parser.add_argument("--summary-json", type=Path, default=None)
    parser.add_argument("--summary-md", type=Path, default=None)
    args = parser.parse_args(argv)

    if args.curves is not None:
        curves = read_curves_dir(args.curves)
    else:
        curves = read_multirun(args.multirun, ignore_keys=tuple(args.ignore_key or ["seed"]),
                               arm_keys=args.arm_key, seed_key=args.seed_key)
    summary = summarize(curves, baseline=args.baseline, last_k=args.last_k, thresholds=args.thresholds,
                        early_up_to=args.early_up_to, random_return=args.random_return, reps=args.reps, seed=args.bootstrap_seed)
    table = markdown_table(summary)
    if args.plot is not None:
        plot(curves, args.plot, title=args.title or (args.curves or args.multirun).name,
             reference=args.reference, reference_label=args.reference_label, ylabel=args.ylabel, log_y=args.log_y)
    for path, text in ((args.summary_json, json.dumps(summary, indent=2)), (args.summary_md, table + "\n")):
        if path is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(text)
    print(table)
    return summary


if __name__ == "__main__":
    main()
