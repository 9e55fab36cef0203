"""Seed sweeps over named arms: a thin wrapper around Hydra's multirun, one ``-m`` run per arm.

Hydra's basic sweeper takes the product of its sweeps, so arms that differ in several keys at once
(``mbae=on,world_model=gan`` against ``mbae=off``) are one multirun each::

    python -m torchrl_mbae.cli -m <common overrides> <arm overrides> seed=<s0>,<s1>,... \\
        hydra.sweep.dir=<runs>/<arm> hydra.sweep.subdir=seed_${seed}

Each run therefore lives in ``<runs>/<arm>/seed_<s>`` and, like any multirun job, is skipped when it
has finished and resumed from its checkpoint when it has not, so an interrupted sweep picks up where
it stopped. Afterwards each run's ``eval/reward`` curve is copied to ``<out>/curves/<arm>_seed<s>.csv``,
the folder :mod:`torchrl_mbae.experiments.plot_curves` reads (``--curves``).

Usage::

    python -m torchrl_mbae.experiments.sweep --out docs/results/particle10d \\
        --arm cacla=mbae=off --arm cacla_mbae=mbae=on --seeds 0 1 2 \\
        --override collector.total_frames=300000 --jobs 2
"""
from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
from pathlib import Path

__all__ = ["parse_arm", "multirun_command", "main"]


def parse_arm(text: str) -> tuple[str, list[str]]:
    """``"name=override1,override2"`` → ``("name", ["override1", "override2"])``.

    Examples:
        >>> parse_arm("mbae=mbae=on,mbae.p=0.5")
        ('mbae', ['mbae=on', 'mbae.p=0.5'])
    """
    name, sep, overrides = text.partition("=")
    if not sep or not name:
        raise argparse.ArgumentTypeError(f"arm {text!r}: expected NAME=OVERRIDE[,OVERRIDE...]")
    return name, [override for override in overrides.split(",") if override]


def multirun_command(arm_dir: Path, overrides: list[str], seeds: list[int], *, jobs: int = 1) -> list[str]:
    """The ``python -m torchrl_mbae.cli -m`` command of one arm.

    Examples:
        >>> multirun_command(Path("runs/cacla"), ["mbae=off"], [0, 1], jobs=2)[2:]
        ['torchrl_mbae.cli', '-m', 'mbae=off', 'seed=0,1', 'progress_bar=false', 'hydra.sweep.dir=runs/cacla', 'hydra.sweep.subdir=seed_${seed}', 'hydra/launcher=joblib', 'hydra.launcher.n_jobs=2']
    """
    command = [sys.executable, "-m", "torchrl_mbae.cli", "-m", *overrides, f"seed={','.join(map(str, seeds))}",
               "progress_bar=false", f"hydra.sweep.dir={arm_dir}", "hydra.sweep.subdir=seed_${seed}"]
    if jobs > 1:
        command += ["hydra/launcher=joblib", f"hydra.launcher.n_jobs={jobs}"]
    return command


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True, help="where curves/ and command.txt go")
    parser.add_argument("--runs", type=Path, default=None, help="the run directories (default: outputs/sweeps/<out name>)")
    parser.add_argument("--arm", type=parse_arm, action="append", required=True, help="NAME=OVERRIDE[,OVERRIDE...]")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--override", action="append", default=[], help="common override, repeatable")
    parser.add_argument("--jobs", type=int, default=1, help="runs at a time (hydra/launcher=joblib)")
    args = parser.parse_args(argv)

    runs = args.runs or Path("outputs") / "sweeps" / args.out.name
    curves = args.out / "curves"
    curves.mkdir(parents=True, exist_ok=True)
    for name, arm_overrides in args.arm:
        command = multirun_command(runs / name, [*args.override, *arm_overrides], args.seeds, jobs=args.jobs)
        subprocess.run(command, check=True)
        for seed in args.seeds:
            curve = runs / name / f"seed_{seed}" / "logs" / "scalars" / "eval" / "reward.csv"
            shutil.copy(curve, curves / f"{name}_seed{seed}.csv")
    command = " ".join(["python -m torchrl_mbae.experiments.sweep", *(argv if argv is not None else sys.argv[1:])])
    (args.out / "command.txt").write_text(command + "\n")


if __name__ == "__main__":
    main()
