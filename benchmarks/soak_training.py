"""Fault-injection soak for training: stop short runs at random with SIGINT, SIGTERM or SIGKILL, move their
directories, flip bits in their checkpoints, resume each, and count the runs whose final state is the promised one.

Each run is ``train.py`` with the same short config; every other run keeps a transition log
(``replay_buffer.transition_log=true``, the robot's setting). A signal lands at a random moment of
training (after the first logged batch); the run is then resumed from the newest checkpoint any of
its attempts wrote (from scratch if none did), and again after each further fault, until it
finishes. Before a resume the soak may also, at random, move the run directory it resumes from
(a run copied to another machine), or flip a float in its checkpoint, which the resume must refuse
in one line before the soak restores the file. The promised state is the one of an uninterrupted
reference run: its frame count, its update count and its replay-buffer size, and with the log on,
exactly the reference's number of logged frames (none lost, none twice). The soak also counts the
runs that match the reference bit for bit (every parameter and optimiser tensor), which
docs/guide.md ("Reliability") promises for the particle env.

    nice -n 10 python benchmarks/soak_training.py --train-py train.py --work-dir /tmp/soak \\
        --results soak.json --runs 10 --faults 2

It prints one line per attempt and writes a JSON summary to ``--results``.
"""
from __future__ import annotations

import argparse
import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import torch

from torchrl_mbae.pipeline.checkpoint import load_checkpoint, load_plain_file, tensordict_from_state

TOTAL_FRAMES = 2000
# a short particle run with MBAE: 8 batches, a checkpoint every 2, updates from the 3rd batch on
RUN = [
    f"collector.total_frames={TOTAL_FRAMES}",
    "collector.frames_per_batch=250",
    "collector.num_envs=10",
    "collector.init_random_frames=500",
    "replay_buffer.batch_size=64",
    "eval.every_frames=1000",
    "eval.episodes=4",
    "eval.num_envs=4",
    "checkpoint.every_frames=500",
    "env.obs_norm_init_steps=200",
    "progress_bar=false",
]
FAULTS = (signal.SIGINT, signal.SIGTERM, signal.SIGKILL)
LOGGED = ["replay_buffer.transition_log=true"]


def logged_frames(run_dir: Path) -> int | None:
    """The frames a run's transition log holds, or ``None`` without a log."""
    directory = run_dir / "transitions"
    if not directory.is_dir():
        return None
    return sum(tensordict_from_state(load_plain_file(path, what="transition-log file")).numel()
               for path in sorted(directory.glob("batch_*.pt")))


def flip_and_check(train_py: Path, run_dir: Path, overrides: list[str]) -> bool:
    """Flips a float of ``run_dir``'s checkpoint, checks that a resume from it is refused in one line naming the
    digest, and puts the file back; whether the refusal came as promised."""
    path = run_dir / "checkpoints" / "last.pt"
    original = path.read_bytes()
    state = torch.load(path, weights_only=True)
    first = next(value for value in _flat(state["modules"]).values() if value.is_floating_point())
    first.view(-1)[0] += 1.0
    torch.save(state, path)
    probe = run_dir.parent / f"{run_dir.name}_flipped"
    result = subprocess.run([sys.executable, str(train_py), *RUN, *overrides, f"resume={run_dir}",
                             f"hydra.run.dir={probe}"], cwd=train_py.parent, capture_output=True, text=True,
                            timeout=300)
    path.write_bytes(original)
    lines = result.stderr.strip().splitlines()
    return result.returncode == 1 and bool(lines) and "fails its SHA-256 check" in lines[-1]


def final_state(run_dir: Path) -> dict:
    """Frames, updates and replay size of a run directory's checkpoint, and its learned tensors."""
    state = load_checkpoint(run_dir / "checkpoints" / "last.pt")
    tensors = {
        f"{part}/{name}/{key}": value
        for part in ("modules", "optimizers")
        for name, entries in state[part].items()
        for key, value in _flat(entries).items()
    }
    return {
        "frames": state["frames"],
        "updates": state["updates"],
        "replay_size": state["replay_buffer"]["_storage"]["_len"],
        "tensors": tensors,
    }


def _flat(state, prefix=""):
    if isinstance(state, torch.Tensor):
        return {prefix: state}
    items = state.items() if isinstance(state, dict) else enumerate(state) if isinstance(state, (list, tuple)) else ()
    out = {}
    for key, value in items:
        out.update(_flat(value, f"{prefix}.{key}" if prefix else str(key)))
    return out


def start(train_py: Path, run_dir: Path, overrides: list[str]) -> subprocess.Popen:
    command = [sys.executable, str(train_py), *RUN, *overrides, f"hydra.run.dir={run_dir}"]
    log = open(run_dir.with_suffix(".log"), "w")
    return subprocess.Popen(command, cwd=train_py.parent, stdout=log, stderr=subprocess.STDOUT,
                            env={**os.environ, "RL_WARNINGS": "0"})


def wait_for_training(process: subprocess.Popen, run_dir: Path, timeout: float) -> bool:
    """Waits until the run logged its first batch; False if it ended first."""
    deadline = time.monotonic() + timeout
    while not (run_dir / "logs" / "scalars" / "train" / "fps.csv").exists():
        if process.poll() is not None or time.monotonic() > deadline:
            return False
        time.sleep(0.1)
    return True


def newest_checkpoint(attempts: list[Path]) -> Path | None:
    with_checkpoint = [run for run in attempts if (run / "checkpoints" / "last.pt").is_file()]
    return max(with_checkpoint, key=lambda run: (run / "checkpoints" / "last.pt").stat().st_mtime, default=None)


def training_finished(run_dir: Path) -> bool:
    """Whether the attempt got as far as its final summary (a fault after that hits no training)."""
    log = run_dir.with_suffix(".log").read_text()
    return '"interrupted": false' in log


def soak_run(index: int, args: argparse.Namespace, rng: random.Random, train_seconds: float,
             overrides: list[str]) -> dict:
    attempts: list[dict] = []
    while True:
        run_dir = args.work_dir / f"run_{index:02d}" / f"attempt_{len(attempts)}"
        run_dir.parent.mkdir(parents=True, exist_ok=True)
        source = newest_checkpoint([Path(attempt["run_dir"]) for attempt in attempts])
        moved = flipped = None
        if source is not None and rng.random() < 0.5:
            # a run directory copied to another machine
            moved = source.with_name(source.name + "_moved")
            source.rename(moved)
            next(attempt for attempt in attempts if attempt["run_dir"] == str(source))["run_dir"] = str(moved)
            source = moved
        if source is not None and rng.random() < 0.3:
            flipped = flip_and_check(args.train_py, source, overrides)
        process = start(args.train_py, run_dir, [*overrides, *([f"resume={source}"] if source is not None else [])])
        fault = None
        if sum(attempt["fault_hit_training"] for attempt in attempts) < args.faults and wait_for_training(
            process, run_dir, timeout=300
        ):
            # within the first 70% of the training left, so that most faults land
            done = load_checkpoint(source / "checkpoints" / "last.pt")["frames"] / TOTAL_FRAMES if source else 0.0
            time.sleep(rng.uniform(0.0, 0.7 * train_seconds * (1.0 - done)))
            if process.poll() is None:
                fault = rng.choice(FAULTS)
                process.send_signal(fault)
        returncode = process.wait(timeout=600)
        attempt = {
            "run_dir": str(run_dir),
            "resumed_from": str(source) if source is not None else None,
            "moved_before": moved is not None,
            # None: no flip; True: the damaged checkpoint was refused in one line
            "flip_refused": flipped,
            "fault": fault.name if fault is not None else None,
            # a fault that came after the final summary stopped no training
            "fault_hit_training": fault is not None and not training_finished(run_dir),
            "exit": returncode,
        }
        attempts.append(attempt)
        print(f"run {index} attempt {len(attempts) - 1}: {attempt}", flush=True)
        if returncode == 0 or (fault is not None and not attempt["fault_hit_training"]):
            return {"attempts": attempts, "final": run_dir if training_finished(run_dir) else None}
        if len(attempts) > args.faults + 3:
            return {"attempts": attempts, "final": None}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--train-py", type=Path, required=True, help="the project's train.py")
    parser.add_argument("--work-dir", type=Path, required=True, help="where the run directories go")
    parser.add_argument("--results", type=Path, required=True, help="the JSON summary to write")
    parser.add_argument("--runs", type=int, default=10)
    parser.add_argument("--faults", type=int, default=2, help="faults injected into each run")
    parser.add_argument("--seed", type=int, default=0, help="seeds the faults' kinds and moments")
    args = parser.parse_args()
    args.train_py = args.train_py.resolve()
    args.work_dir = args.work_dir.resolve()
    rng = random.Random(args.seed)

    reference_dir = args.work_dir / "reference"
    reference_dir.parent.mkdir(parents=True, exist_ok=True)
    began = time.monotonic()
    process = start(args.train_py, reference_dir, [])
    wait_for_training(process, reference_dir, timeout=300)
    trained = time.monotonic()
    if process.wait(timeout=600) != 0:
        sys.exit(f"the reference run failed: see {reference_dir.with_suffix('.log')}")
    train_seconds = time.monotonic() - trained
    reference = final_state(reference_dir)
    print(f"reference: frames {reference['frames']} updates {reference['updates']} replay {reference['replay_size']}"
          f" ({time.monotonic() - began:.0f} s, {train_seconds:.0f} s training)", flush=True)

    results = []
    for index in range(args.runs):
        logged = index % 2 == 1
        outcome = soak_run(index, args, rng, train_seconds, LOGGED if logged else [])
        final = final_state(outcome["final"]) if outcome["final"] is not None else None
        keys = ("frames", "updates", "replay_size")
        outcome["state"] = {key: final[key] for key in keys} if final else None
        outcome["transition_log"] = logged
        outcome["logged_frames"] = logged_frames(Path(outcome["final"])) if logged and final else None
        outcome["promised_state"] = final is not None and all(final[key] == reference[key] for key in keys) and (
            not logged or outcome["logged_frames"] == reference["frames"])
        outcome["bit_identical"] = final is not None and final["tensors"].keys() == reference["tensors"].keys() and all(
            torch.equal(value, reference["tensors"][key]) for key, value in final["tensors"].items()
        )
        outcome["final"] = str(outcome["final"])
        results.append(outcome)
        print(f"run {index}: {outcome['state']} promised={outcome['promised_state']} "
              f"bit_identical={outcome['bit_identical']}", flush=True)

    attempts = [attempt for outcome in results for attempt in outcome["attempts"]]
    summary = {
        "command": " ".join(sys.argv),
        "config": RUN,
        "reference": {key: reference[key] for key in ("frames", "updates", "replay_size")},
        "runs": len(results),
        "attempts": len(attempts),
        "faults_hitting_training": sorted(a["fault"] for a in attempts if a["fault_hit_training"]),
        "faults_after_training": sorted(a["fault"] for a in attempts if a["fault"] and not a["fault_hit_training"]),
        "moves": sum(a["moved_before"] for a in attempts),
        "bit_flips": sum(a["flip_refused"] is not None for a in attempts),
        "bit_flips_refused": sum(bool(a["flip_refused"]) for a in attempts),
        "logged_runs": sum(outcome["transition_log"] for outcome in results),
        "logged_frames_off": sum(outcome["logged_frames"] != reference["frames"] for outcome in results
                                 if outcome["transition_log"]),
        "promised_state": sum(outcome["promised_state"] for outcome in results),
        "bit_identical": sum(outcome["bit_identical"] for outcome in results),
        "details": results,
    }
    args.results.parent.mkdir(parents=True, exist_ok=True)
    args.results.write_text(json.dumps(summary, indent=2))
    hits = summary["faults_hitting_training"]
    counts = {name: hits.count(name) for name in sorted(set(hits))}
    print(f"{summary['promised_state']}/{len(results)} runs reached the promised state, "
          f"{summary['bit_identical']}/{len(results)} bit for bit; faults during training {counts}, "
          f"{len(summary['faults_after_training'])} more after it; {summary['moves']} moved directories; "
          f"{summary['bit_flips_refused']}/{summary['bit_flips']} flipped checkpoints refused; "
          f"{summary['logged_runs']} runs with the transition log, {summary['logged_frames_off']} of them with "
          f"frames lost or doubled; {args.results}")
    if args.faults and not hits:
        # a soak that hit nothing tests nothing: the faults' moments come from the reference run's duration
        sys.exit(f"no fault landed during training: the reference run took {train_seconds:.0f} s, longer than the "
                 "runs that followed (a paused or loaded machine); run the soak again")


if __name__ == "__main__":
    main()
