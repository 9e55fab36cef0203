"""Does a seed batch (``num_seeds=S``) learn as S separate runs do? Its seeds' curves against separate runs' curves.

``python -m torchrl_mbae.experiments.batch_vs_separate <batch run dir> <curves dir> --arm cacla`` reads each seed
``k`` of the batch (``<batch run dir>/seed_<k>/logs/scalars/eval/reward.csv``, seed ``seed + k`` from its
``.hydra/overrides.yaml``) and the separate runs ``<curves dir>/<arm>_seed<s>.csv`` of the same seeds, and prints:

- each side's final score (the mean of the last ``--last-k`` evaluations) as an IQM with its 95 %
  stratified-bootstrap CI, and P(batch > separate) with its CI and the report's verdict;
- the two-sided Mann–Whitney U test of the two sides' final scores (scipy's ``mannwhitneyu``);
- how far a seed's batched curve lies from its separate curve: the mean over seeds and evaluations of the
  absolute difference, beside the same for two different seeds of the separate runs (the seed noise).

``--out`` writes it all to a JSON file; ``--copy-curves DIR`` copies the batch's curves there as
``<arm>_seed<s>.csv`` (with their ``provenance.json``), the layout the report reads.
"""
from __future__ import annotations

import argparse
import json
import shutil
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import scipy.stats
import yaml

from torchrl_mbae.experiments.statistics import (
    MULTIRUN_CURVE,
    final_scores,
    iqm_with_ci,
    probability_of_improvement_with_ci,
    read_curve_csv,
    stack_runs,
    verdict,
)

__all__ = ["batch_curves", "compare_batch", "main"]


def batch_curves(batch_dir: Path) -> dict[int, Path]:
    """``{seed: eval curve}`` of each seed folder of a seed batch's run directory."""
    curves = {}
    for seed_dir in sorted(batch_dir.glob("seed_*")):
        overrides = yaml.safe_load((seed_dir / ".hydra" / "overrides.yaml").read_text())
        seed = int(next(item.split("=", 1)[1] for item in overrides if item.split("=", 1)[0] == "seed"))
        curves[seed] = seed_dir / MULTIRUN_CURVE
    if not curves:
        raise FileNotFoundError(f"{batch_dir} holds no seed_<k> folder of a seed batch")
    return curves


def compare_batch(batch: dict[int, Path], separate: dict[int, Path], *, last_k: int = 3, reps: int = 10_000) -> dict:
    """The statistics listed in the module's docs, for the seeds both sides have."""
    seeds = sorted(set(batch) & set(separate))
    if len(seeds) < 2:
        raise ValueError(f"the batch's seeds {sorted(batch)} and the separate runs' {sorted(separate)} share fewer than 2")
    frames, returns = stack_runs({("batch", s): read_curve_csv(batch[s]) for s in seeds}
                                 | {("separate", s): read_curve_csv(separate[s]) for s in seeds})
    batched, alone = returns[: len(seeds)], returns[len(seeds):]
    finals = {"batch": final_scores(batched, last_k=last_k), "separate": final_scores(alone, last_k=last_k)}
    intervals = iqm_with_ci(finals, reps=reps)
    probability = probability_of_improvement_with_ci(finals["batch"], finals["separate"], reps=reps)
    test = scipy.stats.mannwhitneyu(finals["batch"], finals["separate"], alternative="two-sided")
    # seed noise: each separate run against the next seed's separate run
    between_seeds = np.abs(alone - np.roll(alone, 1, axis=0)).mean()
    return {
        "seeds": seeds,
        "last_k": last_k,
        "eval_frames": [int(frames[0]), int(frames[-1]), len(frames)],
        "final_scores": {side: values.tolist() for side, values in finals.items()},
        "final_iqm": {side: {"iqm": point, "ci": [low, high]} for side, (point, low, high) in intervals.items()},
        "p_batch_above_separate": {"p": probability[0], "ci": [probability[1], probability[2]],
                                   "verdict": verdict(probability, runs=(len(seeds), len(seeds)))},
        "mann_whitney_u": {"statistic": float(test.statistic), "p_value": float(test.pvalue)},
        "mean_abs_curve_difference": {"same_seed_batch_vs_separate": float(np.abs(batched - alone).mean()),
                                      "separate_runs_of_two_seeds": float(between_seeds)},
    }


def _print(result: dict) -> None:
    for side, numbers in result["final_iqm"].items():
        low, high = numbers["ci"]
        print(f"{side:9} final IQM {numbers['iqm']:.1f} [{low:.1f}, {high:.1f}] over seeds {result['seeds']}")
    p = result["p_batch_above_separate"]
    print(f"P(batch > separate) {p['p']:.2f} [{p['ci'][0]:.2f}, {p['ci'][1]:.2f}]: {p['verdict']}")
    test = result["mann_whitney_u"]
    print(f"Mann-Whitney U {test['statistic']:.1f}, two-sided p = {test['p_value']:.3f}")
    difference = result["mean_abs_curve_difference"]
    print(f"mean |curve difference|: a seed batched vs alone {difference['same_seed_batch_vs_separate']:.1f}; "
          f"two seeds alone {difference['separate_runs_of_two_seeds']:.1f}")


def main(argv: Sequence[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("batch_dir", type=Path, help="the seed batch's run directory")
    parser.add_argument("curves_dir", type=Path, help="the separate runs' curves, <arm>_seed<s>.csv")
    parser.add_argument("--arm", required=True, help="the separate runs' arm name in curves_dir")
    parser.add_argument("--last-k", type=int, default=3, help="evaluations in a final score")
    parser.add_argument("--reps", type=int, default=10_000, help="bootstrap resamples")
    parser.add_argument("--out", type=Path, help="write the result to this JSON file")
    parser.add_argument("--copy-curves", type=Path, help="copy the batch's curves here as <arm>_seed<s>.csv")
    args = parser.parse_args(argv)
    batch = batch_curves(args.batch_dir)
    separate = {seed: args.curves_dir / f"{args.arm}_seed{seed}.csv" for seed in batch
                if (args.curves_dir / f"{args.arm}_seed{seed}.csv").is_file()}
    result = {"batch_dir": str(args.batch_dir), "curves_dir": str(args.curves_dir), "arm": args.arm,
              **compare_batch(batch, separate, last_k=args.last_k, reps=args.reps)}
    _print(result)
    if args.out is not None:
        args.out.write_text(json.dumps(result, indent=2) + "\n")
    if args.copy_curves is not None:
        args.copy_curves.mkdir(parents=True, exist_ok=True)
        for seed, curve in batch.items():
            shutil.copyfile(curve, args.copy_curves / f"{args.arm}_seed{seed}.csv")
            shutil.copyfile(curve.parents[3] / "provenance.json", args.copy_curves / f"{args.arm}_seed{seed}.provenance.json")
    return result


if __name__ == "__main__":
    main()
