"""Your runs against each other and against a committed baseline: ``python -m torchrl_mbae.compare <runs>``.

Give it run directories or sweep directories (any folder is searched for runs: a ``logs/scalars/eval/reward.csv``
beside a ``.hydra/overrides.yaml``). Runs are grouped into arms by the overrides that differ between them
(a multirun's ``seed=`` makes the seeds, and the keys that change no learning, such as ``eval.*`` or
``collector.total_frames``, are left out), so ``python train.py -m seed=0,1,2 mbae.enabled=true,false``
gives the arms ``mbae.enabled=False`` and ``mbae.enabled=True``. ``--against`` adds a baseline's curves: a
folder of ``<arm>_seed<s>.csv`` files, or the name of a section of the results report (``particle10d``:
its held-out curves, from ``docs/results/report.yaml`` under the working directory). It prints each arm's
final IQM, and the probability of improvement over the baseline arm with its verdict, and can draw the curves::

    python -m torchrl_mbae.compare multirun/particle --against particle10d --baseline particle10d/cacla_mbae \\
        --plot compare.png
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import yaml

from torchrl_mbae.experiments.plot_curves import plot
from torchrl_mbae.experiments.statistics import MULTIRUN_CURVE, Curves, markdown_table, read_curve_csv, read_curves_dir, \
    summarize

__all__ = ["find_runs", "group_runs", "against_curves", "main"]

# override keys that change no learning: left out of the arm names
_NOT_LEARNING = ("seed", "collector.total_frames", "eval", "checkpoint", "logger", "progress_bar", "num_threads",
                 "device", "resume", "resume_force", "hydra")
DEFAULT_REPORT = Path("docs") / "results" / "report.yaml"


def find_runs(paths: list[Path]) -> list[Path]:
    """Every run directory at or under ``paths``: one with an eval curve beside its Hydra overrides."""
    runs = []
    for path in paths:
        candidates = [path] if (path / MULTIRUN_CURVE).is_file() else sorted(
            curve.parents[3] for curve in path.glob(f"**/{MULTIRUN_CURVE.as_posix()}"))
        runs += [run for run in candidates if (run / ".hydra" / "overrides.yaml").is_file()]
    return runs


def _overrides(run: Path) -> dict[str, str]:
    pairs = (item.split("=", 1) for item in yaml.safe_load((run / ".hydra" / "overrides.yaml").read_text()) or [])
    return {key.lstrip("+~"): value for key, value in (pair if len(pair) == 2 else (pair[0], "") for pair in pairs)}


def _seed(run: Path, overrides: dict[str, str]) -> int:
    if "seed" in overrides:
        return int(overrides["seed"])
    config = run / ".hydra" / "config.yaml"
    return int(yaml.safe_load(config.read_text()).get("seed", 0)) if config.is_file() else 0


def group_runs(runs: list[Path]) -> Curves:
    """``{arm: {seed: curve}}``: the arm is the overrides, among those that change learning, whose values
    differ between the runs (``runs`` when none do); two runs of one arm and seed are an error.

    Examples:
        >>> import tempfile
        >>> root = Path(tempfile.mkdtemp())
        >>> for arm in ("true", "false"):
        ...     for seed in (0, 1):
        ...         run = root / f"{arm}{seed}"
        ...         (run / ".hydra").mkdir(parents=True)
        ...         _ = (run / ".hydra" / "overrides.yaml").write_text(
        ...             f"- +experiment=smoke\\n- mbae.enabled={arm}\\n- seed={seed}\\n- eval.episodes=4\\n")
        ...         (run / MULTIRUN_CURVE).parent.mkdir(parents=True)
        ...         _ = (run / MULTIRUN_CURVE).write_text("0,-3.0\\n200,-1.0\\n")
        >>> {arm: sorted(seeds) for arm, seeds in group_runs(find_runs([root])).items()}
        {'mbae.enabled=false': [0, 1], 'mbae.enabled=true': [0, 1]}
    """
    overrides = {run: _overrides(run) for run in runs}
    keys = sorted({key for values in overrides.values() for key in values
                   if not any(key == skip or key.startswith(skip + ".") for skip in _NOT_LEARNING)})
    varying = [key for key in keys if len({values.get(key) for values in overrides.values()}) > 1]
    curves: Curves = {}
    for run, values in overrides.items():
        arm = ",".join(f"{key}={values.get(key, '<default>')}" for key in varying) or "runs"
        seed = _seed(run, values)
        if seed in curves.setdefault(arm, {}):
            raise ValueError(f"{run}: a second run of arm {arm!r} with seed {seed}; give the runs of one sweep")
        curves[arm][seed] = read_curve_csv(run / MULTIRUN_CURVE)
    return curves


def against_curves(name: str, *, report: Path = DEFAULT_REPORT) -> Curves:
    """A baseline's curves, its arms prefixed with its name: a folder of ``<arm>_seed<s>.csv`` files, or a
    section of the results report (its held-out curves)."""
    folder = Path(name)
    if not folder.is_dir():
        sections = yaml.safe_load(report.read_text())["sections"] if report.is_file() else {}
        if name not in sections:
            known = ", ".join(sorted(sections)) or f"none: no {report} here"
            raise ValueError(f"--against {name!r}: not a curves folder, nor a section of the results report ({known})")
        folder = report.parent / Path(sections[name]["protocol"]).parent / "heldout" / "curves"
    label = folder.name if Path(name).is_dir() else name
    return {f"{label}/{arm}": runs for arm, runs in read_curves_dir(folder).items()}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", type=Path, nargs="+", help="run directories or sweep directories")
    parser.add_argument("--against", default=None, help="a curves folder or a results-report section (particle10d)")
    parser.add_argument("--baseline", default=None, help="the arm the others are compared with (default: the first)")
    parser.add_argument("--last-k", type=int, default=3, help="evaluations averaged into a run's final score (at most)")
    parser.add_argument("--random-return", type=float, default=None, help="random actions' return, for 'not tested'")
    parser.add_argument("--reps", type=int, default=10_000, help="bootstrap replications")
    parser.add_argument("--plot", type=Path, default=None, help="where the learning-curve figure goes")
    args = parser.parse_args(argv)
    try:
        runs = find_runs(args.runs)
        if not runs:
            raise ValueError(f"no run under {', '.join(map(str, args.runs))}: a run has logs/scalars/eval/reward.csv "
                             "and .hydra/overrides.yaml")
        curves = group_runs(runs)
        if args.against is not None:
            curves |= against_curves(args.against)
        baseline = args.baseline or next(iter(curves))
        if baseline not in curves:
            raise ValueError(f"--baseline {baseline!r} is not among the arms: {', '.join(curves)}")
        # a short run has fewer evaluations than the default final window
        evaluations = min(len(frames) for runs_of_arm in curves.values() for frames, _ in runs_of_arm.values())
        summary = summarize(curves, baseline=baseline, last_k=min(args.last_k, evaluations),
                            random_return=args.random_return, reps=args.reps)
    except (ValueError, OSError) as error:
        print(f"compare: {error}", file=sys.stderr)
        return 1
    print(markdown_table(summary))
    if args.plot is not None:
        plot(curves, args.plot, title="runs compared", reference=None)
        print(f"wrote {args.plot}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
