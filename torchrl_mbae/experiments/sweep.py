"""Seed sweeps: the same training budget for several arms (config variants) and seeds.

Each run is ``python train.py <common overrides> <arm overrides> seed=<s>`` in its own Hydra run
directory, ``<runs>/<arm>/seed_<s>``. Runs that already finished (their checkpoint holds the full
frame budget) are skipped, so an interrupted sweep picks up where it stopped. Afterwards each run's
``eval/reward`` curve is copied to ``<out>/curves/<arm>_seed<s>.csv``, the small files that
:mod:`torchrl_mbae.experiments.plot_curves` reads.

Usage::

    python -m torchrl_mbae.experiments.sweep --out docs/results/particle10d \\
        --arm cacla=mbae=off --arm cacla_mbae=mbae=on --seeds 0 1 2 \\
        --override collector.total_frames=300000
"""
from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from torchrl_mbae.pipeline.checkpoint import load_checkpoint

REPO = Path(__file__).resolve().parents[2]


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


def finished(run_dir: Path, total_frames: int) -> bool:
    """Whether ``run_dir`` holds a checkpoint with at least ``total_frames`` frames."""
    checkpoint = run_dir / "checkpoints" / "last.pt"
    if not checkpoint.is_file():
        return False
    return load_checkpoint(checkpoint)["frames"] >= total_frames


def run_one(run_dir: Path, overrides: list[str], total_frames: int, log: Path) -> float:
    """Runs one training to completion (or skips it); returns its wall-clock seconds."""
    if finished(run_dir, total_frames):
        return 0.0
    # an unfinished run starts again from scratch: its CSV logs would otherwise be appended to
    shutil.rmtree(run_dir, ignore_errors=True)
    run_dir.mkdir(parents=True)
    start = time.perf_counter()
    command = [sys.executable, str(REPO / "train.py"), *overrides, "progress_bar=false", f"hydra.run.dir={run_dir}"]
    with open(log, "w") as output:
        subprocess.run(command, cwd=REPO, stdout=output, stderr=subprocess.STDOUT, check=True)
    return time.perf_counter() - start


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True, help="where the curves (and the runs, by default) go")
    parser.add_argument("--runs", type=Path, default=None, help="run directories (default: outputs/sweeps/<out name>)")
    parser.add_argument("--arm", type=parse_arm, action="append", required=True, help="NAME=OVERRIDE[,OVERRIDE...]")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--override", action="append", default=[], help="common override, repeatable")
    parser.add_argument("--jobs", type=int, default=1, help="runs at a time")
    args = parser.parse_args(argv)

    from torchrl_mbae.pipeline.compose import compose_config

    runs = args.runs or REPO / "outputs" / "sweeps" / args.out.name
    curves = args.out / "curves"
    curves.mkdir(parents=True, exist_ok=True)
    jobs = []
    for name, arm_overrides in args.arm:
        for seed in args.seeds:
            overrides = [*args.override, *arm_overrides, f"seed={seed}"]
            total_frames = compose_config(overrides).collector.total_frames
            run_dir = runs / name / f"seed_{seed}"
            run_dir.mkdir(parents=True, exist_ok=True)
            jobs.append((name, seed, run_dir, overrides, total_frames))

    def execute(job):
        name, seed, run_dir, overrides, total_frames = job
        seconds = run_one(run_dir, overrides, total_frames, run_dir.parent / f"{run_dir.name}.stdout.log")
        shutil.copy(run_dir / "logs" / "scalars" / "eval" / "reward.csv", curves / f"{name}_seed{seed}.csv")
        print(f"{name} seed {seed}: done in {seconds:.0f} s ({run_dir})", flush=True)

    with ThreadPoolExecutor(max_workers=args.jobs) as pool:
        list(pool.map(execute, jobs))
    command = " ".join(["python -m torchrl_mbae.experiments.sweep", *(argv if argv is not None else sys.argv[1:])])
    (args.out / "command.txt").write_text(command + "\n")


if __name__ == "__main__":
    main()
