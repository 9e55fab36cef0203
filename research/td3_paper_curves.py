"""The TD3 paper's published learning curves as curve CSVs, to plot and summarise beside this project's TD3 runs.

Fujimoto et al. (2018) published their TD3 evaluation curves with their code (sfujim/TD3,
``learning_curves/<Env>/TD3_<Env>-v1_<seed>.npy``): per seed, 201 evaluations every 5000 steps of
the deterministic policy's mean return over 10 episodes, the first one before any training. This
writes them as ``<arm>_seed<s>.csv`` files (``frames,return``, as the sweep's curves folders hold),
up to a frame budget, so that :mod:`~torchrl_mbae.experiments.plot_curves` treats them as one more arm.

Usage::

    git clone https://github.com/sfujim/TD3 /tmp/TD3   # or any copy of its learning_curves/ folder
    python -m research.td3_paper_curves /tmp/TD3/learning_curves/HalfCheetah \\
        --up-to 100000 --out docs/results/td3_halfcheetah/curves
"""
from __future__ import annotations

import argparse
import re
from pathlib import Path

import numpy as np

__all__ = ["EVAL_EVERY", "write_paper_curves"]

#: Steps between two of the paper's evaluations.
EVAL_EVERY = 5_000
_CURVE_FILE = re.compile(r"TD3_(?P<env>.+)_(?P<seed>\d+)\.npy")


def write_paper_curves(curves_dir: Path, out: Path, *, up_to: int, arm: str = "td3_paper") -> list[Path]:
    """Write each ``TD3_<env>_<seed>.npy`` in ``curves_dir`` as ``out/<arm>_seed<seed>.csv``, up to ``up_to`` frames.

    Returns the files written, by seed.

    Examples:
        >>> import tempfile
        >>> folder = Path(tempfile.mkdtemp())
        >>> np.save(folder / "TD3_HalfCheetah-v1_0.npy", np.array([-1.5, 300.0, 900.0]))
        >>> [path.name for path in write_paper_curves(folder, folder / "curves", up_to=5000)]
        ['td3_paper_seed0.csv']
        >>> (folder / "curves" / "td3_paper_seed0.csv").read_text()
        '0,-1.5\\n5000,300.0\\n'
    """
    if up_to < 0:
        raise ValueError(f"up_to={up_to}: must be at least 0 frames")
    sources = sorted((int(match["seed"]), path) for path in Path(curves_dir).glob("*.npy")
                     if (match := _CURVE_FILE.fullmatch(path.name)))
    if not sources:
        raise ValueError(f"{curves_dir}: no TD3_<env>_<seed>.npy files")
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for seed, source in sources:
        returns = np.load(source)
        path = out / f"{arm}_seed{seed}.csv"
        path.write_text("".join(f"{EVAL_EVERY * i},{float(value)!r}\n"
                                for i, value in enumerate(returns) if EVAL_EVERY * i <= up_to))
        written.append(path)
    return written


def main(argv: list[str] | None = None) -> list[Path]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("curves_dir", type=Path, help="sfujim/TD3's learning_curves/<Env> folder")
    parser.add_argument("--out", type=Path, required=True, help="the curves folder to write into")
    parser.add_argument("--up-to", type=int, required=True, help="the last frame to keep (the runs' budget)")
    parser.add_argument("--arm", default="td3_paper", help="the arm name the files get")
    args = parser.parse_args(argv)
    written = write_paper_curves(args.curves_dir, args.out, up_to=args.up_to, arm=args.arm)
    print(f"wrote {len(written)} curves to {args.out}")
    return written


if __name__ == "__main__":
    main()
