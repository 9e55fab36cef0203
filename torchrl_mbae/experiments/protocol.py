"""Equal tuning, then held-out seeds: every arm gets the same written-down search, and the report sees fresh seeds.

A protocol file (YAML) names the arms (what is compared), the settings (the search each arm gets), the
tuning seeds and the held-out seeds::

    name: particle10d
    common: [collector.total_frames=300000]       # every run
    arms:                                          # what differs between the arms, and only that
      cacla: [mbae.enabled=false]
      cacla_models: [mbae.enabled=true, mbae.p=0]
      cacla_mbae: [mbae.enabled=true]
    settings:                                      # the search: the same for every arm
      defaults: [preset=none]
      reference_mbae: [preset=particle10d_reference]
    tuning_seeds: [0, 1, 2]
    heldout_seeds: [100, 101, 102]
    last_k: 3                                      # evals averaged into a run's final score
    early_up_to: 100000                            # the report's learning-speed score: mean eval up to here
    seeds_per_run: 1                               # seeds trained as one batch (num_seeds) in one process
    scalar: reward                                 # the evaluation scalar a run's curve is (eval/<scalar>.csv)

The overrides are those of the checkout that runs the protocol: a report's runs all ran the commit its
section names (:mod:`torchrl_mbae.experiments.report`), so a protocol file keeps that commit's syntax.

Each arm runs every setting on the tuning seeds. Its setting is then the one with the highest IQM of
the tuning runs' final scores (with 3 seeds, their mean), and the arm runs it once more on the held-out
seeds, which no selection has seen. Before the first run, every arm at every setting still to run is
composed and validated, so a bad override is one ``config error:`` line naming its arm and setting. Runs
live in ``<runs>/<setting>/<arm>/seed_<s>``, each a one-job Hydra multirun, so running the protocol again
skips the finished runs and resumes the others from their checkpoints. With ``seeds_per_run: S > 1`` an
arm's consecutive seeds of a setting train as seed batches of at most S (``num_seeds``, docs/guide.md "Many
seeds in one process"), each in
``<runs>/<setting>/<arm>/seeds_<first>-<last>`` with its seeds in ``seed_<k>`` below; each seed lands as a run
of its own would. Every finished run's eval curve and ``provenance.json`` are copied to
``<out>/tuning/<setting>/curves/`` or ``<out>/heldout/curves/`` (``<arm>_seed<s>.csv`` and
``<arm>_seed<s>.provenance.json``), and with ``--commit`` committed at once, so that a wiped machine
loses no finished run. ``<out>/selection.json`` records each arm's tuning scores and its pick.

Usage (from the checkout that is to run, with its venv)::

    python -m torchrl_mbae.experiments.protocol docs/results/particle10d_protocol/protocol.yaml \\
        --runs /work/sweeps/particle10d_protocol --jobs 2 --commit
"""
from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, replace
from pathlib import Path

import yaml

from torchrl_mbae.experiments.statistics import final_scores, iqm, read_curve_csv, stack_runs
from torchrl_mbae.pipeline.config.checks import ConfigError
from torchrl_mbae.pipeline.config.compose import check_overrides
from torchrl_mbae.pipeline.provenance import PROVENANCE_NAME

__all__ = [
    "EVAL_SCALARS", "Protocol", "Job", "consecutive_runs", "load_protocol", "select_settings", "pending_jobs",
    "job_overrides", "check_jobs", "provenance_beside", "main",
]

#: The evaluation scalars a protocol can score runs by (the trainer's ``eval/*`` logs): ``terminated`` is the share
#: of episodes that ended by termination (on the Membrane stack: stacked at rest).
EVAL_SCALARS = ("reward", "reward_std", "episode_length", "terminated")


def provenance_beside(curve: Path) -> Path:
    """Where a landed curve's run record lies: ``<arm>_seed<s>.provenance.json`` beside ``<arm>_seed<s>.csv``.

    Examples:
        >>> provenance_beside(Path("curves/cacla_seed3.csv")).as_posix()
        'curves/cacla_seed3.provenance.json'
    """
    return curve.with_name(curve.name.removesuffix(".csv") + ".provenance.json")


@dataclass(frozen=True)
class Protocol:
    """A protocol file's content (see the module docstring)."""

    name: str
    common: tuple[str, ...]
    arms: dict[str, tuple[str, ...]]
    settings: dict[str, tuple[str, ...]]
    tuning_seeds: tuple[int, ...]
    heldout_seeds: tuple[int, ...]
    last_k: int = 3
    early_up_to: int | None = None
    seeds_per_run: int = 1
    scalar: str = "reward"

    @property
    def run_curve(self) -> Path:
        """Where a run directory (or a seed's folder of a batch) logs the curve this protocol scores."""
        return Path("logs") / "scalars" / "eval" / f"{self.scalar}.csv"


@dataclass(frozen=True)
class Job:
    """One run: an arm at a setting on consecutive seeds (one, or a seed batch's), for tuning or held out."""

    arm: str
    setting: str
    seeds: tuple[int, ...]
    heldout: bool

    def run_dir(self, runs: Path) -> Path:
        first, last = self.seeds[0], self.seeds[-1]
        return runs / self.setting / self.arm / (f"seed_{first}" if first == last else f"seeds_{first}-{last}")

    def seed_dir(self, runs: Path, seed: int) -> Path:
        """Where ``seed``'s own logs are: the run directory, or its ``seed_<k>`` folder in a seed batch."""
        run_dir = self.run_dir(runs)
        return run_dir if len(self.seeds) == 1 else run_dir / f"seed_{self.seeds.index(seed)}"

    def curves_dir(self, out: Path) -> Path:
        return out / "heldout" / "curves" if self.heldout else out / "tuning" / self.setting / "curves"

    def curve(self, out: Path, seed: int) -> Path:
        return self.curves_dir(out) / f"{self.arm}_seed{seed}.csv"


def consecutive_runs(seeds: list[int], *, at_most: int) -> list[tuple[int, ...]]:
    """``seeds`` cut into runs of consecutive seeds of at most ``at_most`` each (a seed batch trains
    ``seed … seed+S−1``).

    Examples:
        >>> consecutive_runs([0, 1, 2, 100, 101, 102, 103, 104, 106], at_most=3)
        [(0, 1, 2), (100, 101, 102), (103, 104), (106,)]
    """
    runs: list[list[int]] = []
    for seed in seeds:
        if runs and seed == runs[-1][-1] + 1 and len(runs[-1]) < at_most:
            runs[-1].append(seed)
        else:
            runs.append([seed])
    return [tuple(run) for run in runs]


def load_protocol(path: str | Path) -> Protocol:
    """Reads and checks a protocol file; a bad one raises ``ValueError`` naming the key.

    Examples:
        >>> import tempfile
        >>> path = Path(tempfile.mkdtemp()) / "protocol.yaml"
        >>> _ = path.write_text("name: t\\narms: {a: [mbae.enabled=false]}\\nsettings: {s: []}\\n"
        ...                     "tuning_seeds: [0]\\nheldout_seeds: [0]\\n")
        >>> load_protocol(path)
        Traceback (most recent call last):
        ...
        ValueError: ...: heldout_seeds and tuning_seeds share [0]: held-out seeds must be fresh
    """
    data = yaml.safe_load(Path(path).read_text())
    for key in ("name", "arms", "settings", "tuning_seeds", "heldout_seeds"):
        if key not in data:
            raise ValueError(f"{path}: no {key!r}: a protocol names {key}")
    overlap = sorted(set(data["tuning_seeds"]) & set(data["heldout_seeds"]))
    if overlap:
        raise ValueError(f"{path}: heldout_seeds and tuning_seeds share {overlap}: held-out seeds must be fresh")
    for group in ("arms", "settings"):
        for name in data[group]:
            if "/" in name or not name:
                raise ValueError(f"{path}: {group} name {name!r}: must be a non-empty name without '/'")
    seeds_per_run = data.get("seeds_per_run", 1)
    if not isinstance(seeds_per_run, int) or seeds_per_run < 1:
        raise ValueError(f"{path}: seeds_per_run={seeds_per_run!r}: must be a positive integer")
    scalar = data.get("scalar", "reward")
    if scalar not in EVAL_SCALARS:
        raise ValueError(f"{path}: scalar={scalar!r}: must be one of {list(EVAL_SCALARS)}")
    return Protocol(
        name=data["name"],
        common=tuple(data.get("common", [])),
        arms={arm: tuple(overrides) for arm, overrides in data["arms"].items()},
        settings={setting: tuple(overrides or []) for setting, overrides in data["settings"].items()},
        tuning_seeds=tuple(data["tuning_seeds"]),
        heldout_seeds=tuple(data["heldout_seeds"]),
        last_k=int(data.get("last_k", 3)),
        early_up_to=data.get("early_up_to"),
        seeds_per_run=seeds_per_run,
        scalar=scalar,
    )


def select_settings(protocol: Protocol, out: Path) -> dict[str, dict]:
    """Each arm whose tuning runs have all landed in ``out``: its settings' tuning IQMs and the best one.

    The score of a setting is the IQM of its tuning runs' final scores (the mean of each run's last
    ``last_k`` evals); the highest wins, ties going to the setting listed first.
    """
    selection = {}
    for arm in protocol.arms:
        scores = {}
        for setting in protocol.settings:
            tuning = Job(arm, setting, protocol.tuning_seeds, heldout=False)
            paths = [tuning.curve(out, seed) for seed in protocol.tuning_seeds]
            if not all(path.is_file() for path in paths):
                break
            _, returns = stack_runs({seed: read_curve_csv(path) for seed, path in zip(protocol.tuning_seeds, paths)})
            scores[setting] = iqm(final_scores(returns, last_k=protocol.last_k))
        else:
            best = max(scores, key=scores.get)
            selection[arm] = {"setting": best, "tuning_iqm": scores, "tuning_seeds": list(protocol.tuning_seeds)}
    return selection


def pending_jobs(protocol: Protocol, out: Path, selection: dict[str, dict]) -> list[Job]:
    """The runs whose curves have not landed, in order: each arm's tuning runs, then its held-out runs once
    its setting is selected; the seeds not landed of each, in seed batches of at most ``seeds_per_run``."""
    # every seed of each arm's tuning runs of a setting, and of its held-out runs
    groups = []
    for arm in protocol.arms:
        groups += [Job(arm, setting, protocol.tuning_seeds, heldout=False) for setting in protocol.settings]
        if arm in selection:
            groups.append(Job(arm, selection[arm]["setting"], protocol.heldout_seeds, heldout=True))
    jobs = []
    for group in groups:
        missing = [seed for seed in group.seeds if not group.curve(out, seed).is_file()]
        jobs += [replace(group, seeds=run) for run in consecutive_runs(missing, at_most=protocol.seeds_per_run)]
    return jobs


def job_overrides(protocol: Protocol, job: Job) -> list[str]:
    """The training overrides of ``job``: the protocol's common ones, its setting's, its arm's and its seeds."""
    batch = [f"num_seeds={len(job.seeds)}"] if len(job.seeds) > 1 else []
    return [*protocol.common, *protocol.settings[job.setting], *protocol.arms[job.arm], f"seed={job.seeds[0]}",
            *batch, "progress_bar=false"]


def check_jobs(protocol: Protocol, jobs: list[Job]) -> None:
    """Composes and validates every arm and setting among ``jobs`` in this checkout's config, so that a bad
    override fails in one line naming its arm and setting before the first run starts, not hours into the queue.

    Raises:
        ConfigError: ``arm <arm> at setting <setting>: <the config's message>``.
    """
    seen = set()
    for job in jobs:
        if (job.arm, job.setting) in seen:
            continue
        seen.add((job.arm, job.setting))
        try:
            check_overrides(job_overrides(protocol, job))
        except ConfigError as error:
            raise ConfigError(f"arm {job.arm} at setting {job.setting}: {error}") from None


def _command(protocol: Protocol, job: Job, runs: Path) -> list[str]:
    run_dir = job.run_dir(runs)
    return [sys.executable, "-m", "torchrl_mbae.cli", "-m", *job_overrides(protocol, job),
            f"hydra.sweep.dir={run_dir.parent}", f"hydra.sweep.subdir={run_dir.name}"]


def _commit(paths: list[Path], message: str) -> None:
    """Commits ``paths`` alone (other staged changes stay staged), retrying while git's index is locked."""
    repo = paths[0].parent
    for attempt in range(20):
        added = subprocess.run(["git", "-C", str(repo), "add", "--", *map(str, paths)], capture_output=True, text=True)
        committed = added.returncode == 0 and subprocess.run(
            ["git", "-C", str(repo), "commit", "-q", "-m", message, "--", *map(str, paths)], capture_output=True,
            text=True).returncode == 0
        if committed:
            return
        time.sleep(3)
    print(f"could not commit {', '.join(map(str, paths))}: commit them by hand", file=sys.stderr)


class _Runner:
    """Runs the pending jobs on ``jobs`` workers, taking each time the first job that is ready."""

    def __init__(self, protocol: Protocol, out: Path, runs: Path, *, jobs: int, commit: bool) -> None:
        self.protocol, self.out, self.runs, self.commit = protocol, out, runs, commit
        self.workers = jobs
        self.lock = threading.Lock()
        self.taken: set[Job] = set()
        self.running = 0
        self.failed: list[Job] = []

    def _next_job(self) -> Job | None:
        """The first pending job no worker has taken; waits while a running job may make more ready (its
        arm's held-out runs), and returns ``None`` once none is left."""
        while True:
            with self.lock:
                selection = self._update_selection()
                for job in pending_jobs(self.protocol, self.out, selection):
                    if job not in self.taken:
                        self.taken.add(job)
                        self.running += 1
                        return job
                if self.running == 0:
                    return None
            time.sleep(10)

    def _update_selection(self) -> dict[str, dict]:
        selection = select_settings(self.protocol, self.out)
        path = self.out / "selection.json"
        text = json.dumps(selection, indent=2, sort_keys=True) + "\n"
        if selection and (not path.is_file() or path.read_text() != text):
            path.write_text(text)
            if self.commit:
                _commit([path], f"{self.protocol.name}: the tuning selection of {', '.join(sorted(selection))}")
        return selection

    def _land(self, job: Job) -> None:
        job.curves_dir(self.out).mkdir(parents=True, exist_ok=True)
        landed = []
        for seed in job.seeds:
            seed_dir, curve = job.seed_dir(self.runs, seed), job.curve(self.out, seed)
            shutil.copy(seed_dir / PROVENANCE_NAME, provenance_beside(curve))
            # the curve last: a curve file marks the seed as landed
            shutil.copy(seed_dir / self.protocol.run_curve, curve)
            landed += [provenance_beside(curve), curve]
        if self.commit:
            kind = "held-out" if job.heldout else "tuning"
            plural = "s" if len(job.seeds) > 1 else ""
            seeds = ", ".join(map(str, job.seeds))
            with self.lock:
                _commit(landed, f"{self.protocol.name}: {job.arm} at {job.setting}, {kind} seed{plural} {seeds} (curve{plural})")

    def _work(self) -> None:
        while (job := self._next_job()) is not None:
            print(f"[protocol] start {job}", flush=True)
            result = subprocess.run(_command(self.protocol, job, self.runs))
            if result.returncode == 0 and all((job.seed_dir(self.runs, seed) / self.protocol.run_curve).is_file()
                                              for seed in job.seeds):
                self._land(job)
                print(f"[protocol] landed {job}", flush=True)
            else:
                print(f"[protocol] failed {job} (exit {result.returncode})", flush=True)
                with self.lock:
                    self.failed.append(job)
            with self.lock:
                self.running -= 1

    def run(self) -> list[Job]:
        threads = [threading.Thread(target=self._work) for _ in range(self.workers)]
        for thread in threads:
            thread.start()
            # staggered, so that the workers' first jobs do not compete for the same moment of setup
            time.sleep(5)
        for thread in threads:
            thread.join()
        self._update_selection()
        return self.failed


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("protocol", type=Path, help="the protocol file; its folder receives the curves")
    parser.add_argument("--runs", type=Path, required=True, help="where the run directories go")
    parser.add_argument("--jobs", type=int, default=1, help="runs at a time")
    parser.add_argument("--commit", action="store_true", help="git-commit each landed curve at once")
    parser.add_argument("--dry-run", action="store_true", help="print the pending runs and start none")
    args = parser.parse_args(argv)
    protocol = load_protocol(args.protocol)
    out = args.protocol.resolve().parent
    jobs = pending_jobs(protocol, out, select_settings(protocol, out))
    try:
        check_jobs(protocol, jobs)
    except ConfigError as error:
        print(f"config error: {error}", file=sys.stderr)
        return 2
    if args.dry_run:
        for job in jobs:
            print(" ".join(_command(protocol, job, args.runs)))
        return 0
    failed = _Runner(protocol, out, args.runs, jobs=args.jobs, commit=args.commit).run()
    for job in failed:
        print(f"failed: {job}", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
