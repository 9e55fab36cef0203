"""How often CACLA's filter accepted each kind of action during training, from the runs' own logs.

CACLA moves the policy mean towards an action when its TD error ``δ`` is positive. A training run
with MBAE logs, per update, the share of positive ``δ`` among the batch's rows of each kind
(``cacla/positive_td_fraction_{mbae,gaussian,greedy}``) and their mean ``δ``
(``cacla/td_error_mean_*``). This averages them over the updates after ``--from-frames`` in
every run given, and prints a table of the mean over runs with its range. It is the cheap
counterpart, on any env, of :mod:`~research.delta_bias` (which needs an env that
can be placed at a state, to tell whether an accepted action was really better): MBAE's actions
are chosen to raise ``V(f(s, a))``, so they should pass the filter more often than Gaussian ones.
Whether that is justified, this cannot tell.

Usage::

    python -m research.filter_rates <run dir> [<run dir> ...] --json out.json
"""
from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

import numpy as np

__all__ = ["ROW_KINDS", "STATISTICS", "filter_rates", "run_filter_rates"]

#: The row kinds a batch has (exploring by MBAE, exploring by the Gaussian, the policy mean).
ROW_KINDS = ("mbae", "gaussian", "greedy")
#: The logged statistics, as ``cacla/<name>_<kind>``.
STATISTICS = ("positive_td_fraction", "td_error_mean")


def _mean_after(path: Path, from_frames: int) -> float:
    with open(path) as file:
        values = [float(value) for step, value in csv.reader(file) if int(step) >= from_frames]
    values = [value for value in values if np.isfinite(value)]
    if not values:
        raise ValueError(f"{path} has no finite value at or after frame {from_frames}")
    return float(np.mean(values))


def run_filter_rates(run_dir: str | Path, *, from_frames: int = 0) -> dict[str, dict[str, float]]:
    """``{statistic: {kind: mean over the run's updates after from_frames}}`` for one run.

    Raises ``FileNotFoundError`` naming the missing log when the run did not log a statistic
    (CACLA without MBAE has no ``mbae`` rows; use the kinds it has).

    Examples:
        >>> import tempfile
        >>> run = Path(tempfile.mkdtemp())
        >>> (run / "logs" / "scalars" / "cacla").mkdir(parents=True)
        >>> for name in ("positive_td_fraction", "td_error_mean"):
        ...     for kind, value in zip(ROW_KINDS, (0.6, 0.5, 0.4)):
        ...         _ = (run / "logs" / "scalars" / "cacla" / f"{name}_{kind}.csv").write_text(f"0,9\\n1000,{value}\\n")
        >>> run_filter_rates(run, from_frames=1000)["positive_td_fraction"]
        {'mbae': 0.6, 'gaussian': 0.5, 'greedy': 0.4}
    """
    scalars = Path(run_dir) / "logs" / "scalars" / "cacla"
    result: dict[str, dict[str, float]] = {}
    for name in STATISTICS:
        result[name] = {}
        for kind in ROW_KINDS:
            path = scalars / f"{name}_{kind}.csv"
            if not path.is_file():
                raise FileNotFoundError(f"{path} does not exist: was {run_dir} a CACLA + MBAE run with "
                                        f"exploration.gate=temperature?")
            result[name][kind] = _mean_after(path, from_frames)
    return result


def filter_rates(run_dirs: list[Path], *, from_frames: int = 0) -> dict:
    """Every run's :func:`run_filter_rates`, and their mean, min and max per statistic and kind."""
    runs = {str(run): run_filter_rates(run, from_frames=from_frames) for run in run_dirs}
    summary = {
        name: {
            kind: {
                "mean": float(np.mean([run[name][kind] for run in runs.values()])),
                "min": min(run[name][kind] for run in runs.values()),
                "max": max(run[name][kind] for run in runs.values()),
            }
            for kind in ROW_KINDS
        }
        for name in STATISTICS
    }
    return {"from_frames": from_frames, "runs": runs, "summary": summary}


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", type=Path, nargs="+", help="train.py run directories (CACLA + MBAE)")
    parser.add_argument("--from-frames", type=int, default=0, help="average the updates from this frame on")
    parser.add_argument("--json", type=Path, help="where the numbers go")
    args = parser.parse_args(argv)
    result = filter_rates(args.runs, from_frames=args.from_frames)
    print(f"| statistic | {' | '.join(ROW_KINDS)} |")
    print(f"|---|{'---|' * len(ROW_KINDS)}")
    for name, kinds in result["summary"].items():
        cells = [f"{kinds[kind]['mean']:.3g} [{kinds[kind]['min']:.3g}, {kinds[kind]['max']:.3g}]" for kind in ROW_KINDS]
        print(f"| {name} | {' | '.join(cells)} |")
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=2))
    return result


if __name__ == "__main__":
    main()
