"""Any logged training scalar of a sweep's runs as curves that plot_curves reads, averaged in frame windows.

The sweeps copy each run's ``eval/reward`` into ``<out>/curves/``; this does the same for any other
scalar a run logs per collected batch (``world_model/heldout_generator_mse``, ``train/fps``, ...),
from a sweep's run folders ``<runs>/<arm>/seed_<s>/``. A per-batch scalar is noisy, so each curve
point is the mean over a window of ``--window`` frames, at the window's end frame; the last window
may be shorter. :mod:`~torchrl_mbae.experiments.plot_curves` then gives the band over seeds and the
IQM of the last windows (``--last-k``). Mind the direction: plot_curves reads higher as better.

Usage::

    python -m torchrl_mbae.experiments.scalar_curves <runs>/particle_wm_batches \\
        --scalar world_model/heldout_generator_mse --window 20000 --out <dir>/heldout_curves
    python -m torchrl_mbae.experiments.plot_curves --curves <dir>/heldout_curves --baseline cacla_mbae_gan
"""
from __future__ import annotations

import argparse
import re
from pathlib import Path

import numpy as np

from torchrl_mbae.experiments.statistics import Run, read_curve_csv

__all__ = ["window_means", "write_scalar_curves", "main"]

_SEED_DIR = re.compile(r"seed_(?P<seed>\d+)")


def window_means(frames: np.ndarray, values: np.ndarray, *, window: int) -> Run:
    """The mean of ``values`` over each window of ``window`` frames that has any, at its end frame.

    Window ``k`` holds the frames in ``(k·window, (k+1)·window]``; the last one ends at the last frame.

    Examples:
        >>> window_means(np.array([1000, 2000, 3000, 4000, 5000]), np.array([1.0, 3.0, 5.0, 7.0, 9.0]), window=2000)
        (array([2000, 4000, 5000]), array([2., 6., 9.]))
    """
    if window < 1:
        raise ValueError(f"window={window!r}: must be a positive number of frames")
    if frames.size == 0:
        raise ValueError("no logged values to average")
    index = (frames - 1) // window
    ends, means = [], []
    for k in np.unique(index):
        inside = index == k
        ends.append(min(int(k + 1) * window, int(frames[inside].max())))
        means.append(values[inside].mean())
    return np.asarray(ends), np.asarray(means)


def write_scalar_curves(runs: Path, scalar: str, out: Path, *, window: int) -> list[Path]:
    """Writes ``<out>/<arm>_seed<s>.csv`` for every ``<runs>/<arm>/seed_<s>`` that logged ``scalar``.

    Raises ``FileNotFoundError`` naming the scalar and the folder when no run logged it.
    """
    written = []
    runs = Path(runs)
    for log in sorted(runs.glob(f"*/seed_*/logs/scalars/{scalar}.csv")):
        arm, seed_dir = log.relative_to(runs).parts[:2]
        match = _SEED_DIR.fullmatch(seed_dir)
        if match is None:
            continue
        frames, values = read_curve_csv(log)
        finite = np.isfinite(values)
        ends, means = window_means(frames[finite], values[finite], window=window)
        out.mkdir(parents=True, exist_ok=True)
        path = out / f"{arm}_seed{match['seed']}.csv"
        path.write_text("".join(f"{end},{float(mean)!r}\n" for end, mean in zip(ends, means)))
        written.append(path)
    if not written:
        raise FileNotFoundError(f"no run under {runs} logged {scalar!r} (looked for <arm>/seed_<s>/logs/scalars/{scalar}.csv)")
    return written


def main(argv: list[str] | None = None) -> list[Path]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", type=Path, help="a sweep's run folder: <runs>/<arm>/seed_<s>/")
    parser.add_argument("--scalar", required=True, help="the logged scalar, e.g. world_model/heldout_generator_mse")
    parser.add_argument("--window", type=int, default=20_000, help="frames averaged into one curve point")
    parser.add_argument("--out", type=Path, required=True, help="the curves folder to write")
    args = parser.parse_args(argv)
    written = write_scalar_curves(args.runs, args.scalar, args.out, window=args.window)
    for path in written:
        print(path)
    return written


if __name__ == "__main__":
    main()
