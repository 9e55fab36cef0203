"""Benchmark and soak of the Membrane hardware env's control loop, against the device emulator.

Two measurements, both through ``MembraneHardwareEnv(port="emulator")``, which starts the
emulator in the same process (its device thread runs beside the control loop, as the
microcontroller would beside the host):

- ``timing``: the achieved control period and its jitter at each requested rate. Per rate, it
  runs ``--steps`` steps of uniformly random actions (resetting when an episode truncates; the
  periods across a reset are left out) and reports the mean, standard deviation, median,
  1st/99th percentiles and extremes of the period between consecutive observations, the
  overruns and the truncations; and the same statistics of the period between consecutive
  commands as the emulator read them off the pseudo-terminal. For scale, it also times a
  bare ``time.sleep`` loop at the highest rate: the jitter the machine allows before the loop
  does any work.
- ``soak``: fault injection. Per episode it resets, takes a few steps, injects one fault (kind,
  start, duration and latency at random) and steps until the episode truncates, then resets
  at once, while the fault may still be on. It counts the faults injected, the episodes that
  ended in a truncation with a reason (and with the reason the fault should give), the STOP
  frames the emulator received after each fault, the faults ridden out without a truncation
  (shorter than their limit, such as a freeze of under 5 frames), the transitions returned
  against the steps taken, the reconnections, truncations that came before the fault (an
  episode with one gets no fault), and any exception (the soak's claim: none, and no step without its
  transition).
- ``learning``: the control period at 50 Hz while the robot is stepped by a TorchRL collector
  (:func:`~torchrl_mbae.pipeline.collector.make_collector`) running the ``membrane_hw_target``
  agent's policy (MBAE on), with and without the agent's updates (every loss step,
  ``optim.utd_ratio`` updates per collected frame, on a replay buffer of what was collected)
  between batches: ``single`` steps the robot in this process, so the updates pause it;
  ``multi_async`` steps it in a worker process, so they run while it moves. Per case it reports
  the period statistics (the first step of each episode left out: it follows the reset), the
  truncated episodes and the periods longer than ``max_step_gap_s``, and the update time per batch.

Usage::

    python -m benchmarks.bench_hardware_loop timing --rates 30 40 50 --steps 500
    python -m benchmarks.bench_hardware_loop timing --port /tmp/membrane/tty \
        --camera /tmp/membrane/frame.bmp --calibration /tmp/membrane/calibration.json   # any robot
    python -m benchmarks.bench_hardware_loop soak --episodes 120
    python -m benchmarks.bench_hardware_loop learning --steps 1000 --frames-per-batch 64

Both print a summary and write JSON (``--out``). The numbers are wall-clock on whatever machine
runs this; on a shared machine the jitter is that machine's load as much as the loop's.
"""
from __future__ import annotations

import argparse
import collections
import functools
import json
import os
import platform
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
from omegaconf import OmegaConf
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer, Unbounded
from torchrl.envs import Compose, DoubleToFloat, GymEnv, RewardSum, StepCounter, TransformedEnv
from torchrl.envs.gym_like import default_info_dict_reader

from torchrl_mbae.pipeline.builders import make_agent
from torchrl_mbae.pipeline.collector import make_collector
from torchrl_mbae.pipeline.config import compose_config
from torchrl_mbae_envs.membrane import protocol
from torchrl_mbae_envs.membrane.emulator_device import FAULTS
from torchrl_mbae_envs.membrane.hardware import MembraneHardwareEnv

#: Where each fault's truncation reason is expected to start.
EXPECTED_CATEGORY = {
    "drop_bytes": "serial",
    "corrupt_frames": "serial",
    "disconnect": "serial",
    "latency": "serial",
    "frozen_camera": "camera",
    "lost_ball": "tracking",
}


def period_statistics(periods: np.ndarray, *, nominal: float) -> dict[str, float]:
    """Summary of achieved periods (s) against the ``nominal`` one, in milliseconds.

    Examples:
        >>> stats = period_statistics(np.array([0.019, 0.020, 0.021]), nominal=0.02)
        >>> stats["mean_ms"], stats["max_abs_error_ms"]
        (20.0, 1.0)
    """
    milliseconds = periods * 1e3
    return {
        "nominal_ms": nominal * 1e3,
        "mean_ms": round(float(milliseconds.mean()), 4),
        "std_ms": round(float(milliseconds.std()), 4),
        "median_ms": round(float(np.median(milliseconds)), 4),
        "p01_ms": round(float(np.percentile(milliseconds, 1)), 4),
        "p99_ms": round(float(np.percentile(milliseconds, 99)), 4),
        "min_ms": round(float(milliseconds.min()), 4),
        "max_ms": round(float(milliseconds.max()), 4),
        "max_abs_error_ms": round(float(np.abs(milliseconds - nominal * 1e3).max()), 4),
    }


def sleep_baseline(*, rate_hz: float, steps: int) -> dict[str, float]:
    """Period statistics of a bare ``time.sleep`` loop at ``rate_hz``: what the machine itself allows.

    Examples:
        >>> sleep_baseline(rate_hz=100.0, steps=5)["nominal_ms"]
        10.0
    """
    period = 1.0 / rate_hz
    deadline = time.monotonic()
    woke = [deadline]
    for _ in range(steps):
        deadline += period
        remaining = deadline - time.monotonic()
        if remaining > 0:
            time.sleep(remaining)
        woke.append(time.monotonic())
    return {"rate_hz": rate_hz, "steps": steps, **period_statistics(np.diff(woke), nominal=period)}


def command_periods(received: list[tuple[float, protocol.Message]]) -> np.ndarray:
    """Seconds between consecutive VELOCITY frames as the device read them, none spanning
    another frame (a reset's, a STOP).

    Examples:
        >>> v = protocol.VelocityCommand(velocities=[0] * 5, sequence=0)
        >>> command_periods([(0.0, v), (0.02, v), (0.03, protocol.StopCommand(sequence=1)), (0.5, v), (0.52, v)]).round(3).tolist()
        [0.02, 0.02]
    """
    periods, previous = [], None
    for at, message in received:
        if isinstance(message, protocol.VelocityCommand):
            if previous is not None:
                periods.append(at - previous)
            previous = at
        else:
            previous = None
    return np.asarray(periods)


def measure_timing(*, rate_hz: float, steps: int, seed: int, robot: dict[str, Any]) -> dict[str, Any]:
    """Achieved period statistics of ``steps`` random-action steps at ``rate_hz``.

    ``robot`` holds the env's ``port``, ``camera``, ``calibration`` and ``emulator`` options.
    With ``port="emulator"`` the commands' periods as the device read them are reported too.

    Examples:
        >>> fast = {"port": "emulator", "emulator": {"camera_size": (320, 240), "reset_speed": 25.0}}
        >>> measure_timing(rate_hz=50.0, steps=5, seed=0, robot=fast)["nominal_ms"]
        20.0
    """
    # no toss: a reset then sends no VELOCITY frames, so the wire holds the steps' commands only
    env = MembraneHardwareEnv(control_rate_hz=rate_hz, toss=False, **robot)
    rng = np.random.default_rng(seed)
    periods, resets = [], 0
    try:
        env.reset(seed=seed)
        for _ in range(steps):
            *_, truncated, info = env.step(rng.uniform(-1, 1, 5).astype(np.float32))
            periods.append(info["period"])
            if truncated:
                periods.pop()  # the truncating step's period may include what truncated it
                env.reset()
                resets += 1
        result = {
            "rate_hz": rate_hz,
            "steps": steps,
            **period_statistics(np.asarray(periods), nominal=env.period),
            "resets": resets,
            "overruns": env.overruns,
            "truncations": dict(env.truncations),
        }
        if env.emulator is not None:
            wire = command_periods(env.emulator.received_messages())
            result["command_period_on_the_wire"] = period_statistics(wire, nominal=env.period)
            result["emulator_late_ticks"] = env.emulator.late_ticks
            result["emulator_skipped_ticks"] = env.emulator.skipped_ticks
    finally:
        env.close()
    return result


def soak(*, episodes: int, seed: int, emulator: dict[str, Any]) -> dict[str, Any]:
    """Inject one random fault per episode; count what was injected, survived and sent.

    Examples:
        >>> result = soak(episodes=1, seed=0, emulator={"camera_size": (320, 240), "reset_speed": 25.0})
        >>> result["faults_injected"], result["transitions_lost"], result["exceptions"]
        (1, 0, [])
    """
    rng = np.random.default_rng(seed)
    # reconnection as in conf/env/membrane_hw_target.yaml, with shorter waits (0.1 to 0.8 s)
    env = MembraneHardwareEnv(port="emulator", connect_attempts=5, retry_delay_s=0.1,
                              emulator={"seed": seed, **emulator})
    device, link = env.emulator, env.link
    counts = collections.Counter()
    by_fault: dict[str, collections.Counter] = {fault: collections.Counter() for fault in FAULTS}
    exceptions: list[str] = []
    unprovoked: list[str] = []  # truncations before the episode's fault was injected
    try:
        for _ in range(episodes):
            fault = str(rng.choice(FAULTS))
            tally = by_fault[fault]
            try:
                env.reset()
                counts["resets"] += 1
                truncated = False
                for _ in range(int(rng.integers(3, 15))):
                    counts["steps"] += 1
                    *_, truncated, info = env.step(rng.uniform(-1, 1, 5).astype(np.float32))
                    counts["transitions"] += 1
                    if truncated:  # before any fault: the machine stalled the loop, say
                        unprovoked.append(info["reason"])
                        break
                if truncated:
                    continue
                duration = float(rng.uniform(0.1, 0.5))
                injected = time.monotonic()
                device.inject(fault, duration_s=duration, latency_s=float(rng.uniform(0.05, 0.15)))
                tally["injected"] += 1
                truncated, info = False, {}
                for _ in range(100):
                    counts["steps"] += 1
                    *_, truncated, info = env.step(rng.uniform(-1, 1, 5).astype(np.float32))
                    counts["transitions"] += 1
                    if truncated:
                        break
                if not truncated:  # a fault shorter than its limit (a brief freeze, say) is ridden out
                    tally["tolerated"] += 1
                elif info["reason"]:
                    tally["truncated_with_reason"] += 1
                    if info["reason"].startswith(EXPECTED_CATEGORY[fault] + ":"):
                        tally["expected_reason"] += 1
                # as a training loop does: reset at once, while the fault may still be on (a
                # disconnect then exercises the bounded reconnection, whose first frame is a STOP)
                env.reset()
                counts["resets"] += 1
                stops = [m for at, m in device.received_messages()
                         if at >= injected and isinstance(m, protocol.StopCommand)]
                tally["stop_received"] += bool(stops)
                while device.active_faults():
                    time.sleep(0.01)
            except Exception as error:  # the soak's claim is that this never happens
                exceptions.append(f"{fault}: {type(error).__name__}: {error}")
    finally:
        env.close()
    return {
        "episodes": episodes,
        "faults_injected": sum(t["injected"] for t in by_fault.values()),
        "faults_truncated_with_reason": sum(t["truncated_with_reason"] for t in by_fault.values()),
        "faults_tolerated": sum(t["tolerated"] for t in by_fault.values()),
        "by_fault": {fault: dict(tally) for fault, tally in by_fault.items()},
        "steps": counts["steps"],
        "transitions": counts["transitions"],
        "transitions_lost": counts["steps"] - counts["transitions"],
        "resets": counts["resets"],
        "exceptions": exceptions,
        "truncations_before_the_fault": unprovoked,
        "truncations": dict(env.truncations),
        "overruns": env.overruns,
        "reconnections": link.connections - 1,
        "failed_connection_attempts": link.failed_attempts,
        "host_decode_errors": link.decode_errors,
    }


def _hardware_env(env_kwargs: dict[str, Any], max_steps: int) -> TransformedEnv:
    """The pipeline's transforms on the hardware env, whose steps also carry their ``period``."""
    import torchrl_mbae_envs  # noqa: F401  (registers the gymnasium ids; in a worker process too)

    env = GymEnv("MembraneHardware-v0", **env_kwargs)
    env.set_info_dict_reader(default_info_dict_reader(["period"], spec=[Unbounded(shape=(), dtype=torch.float64)]))
    return TransformedEnv(env, Compose(DoubleToFloat(), StepCounter(max_steps=max_steps), RewardSum()))


def measure_learning(*, kind: str, updates: bool, steps: int, frames_per_batch: int, seed: int,
                     emulator: dict[str, Any]) -> dict[str, Any]:
    """The control period while ``kind`` collects ``steps`` frames, with or without the agent's updates.

    Examples:
        >>> row = measure_learning(kind="single", updates=True, steps=20, frames_per_batch=10, seed=0,
        ...                        emulator={"camera_size": (320, 240), "reset_speed": 25.0})
        >>> row["frames"], row["nominal_ms"]
        (20, 20.0)
    """
    # as the trainer runs (num_threads: 1); TorchRL's shutdown of the previous case's workers raised it
    torch.set_num_threads(1)
    cfg = compose_config(["env=membrane_hw_target", "env.obs_norm=false", "replay_buffer.batch_size=64"])
    env_kwargs = {**OmegaConf.to_container(cfg.env.kwargs, resolve=True), "emulator": {"seed": seed, **emulator}}
    make_env = functools.partial(_hardware_env, env_kwargs, cfg.env.max_episode_steps)
    torch.manual_seed(seed)
    env = make_env()
    agent = make_agent(cfg, env)
    if kind != "single":
        env.close()  # the worker opens its own robot
    buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(steps), batch_size=cfg.replay_buffer.batch_size)
    collector = make_collector(env if kind == "single" else make_env, agent.policy, kind=kind,
                               frames_per_batch=frames_per_batch, total_frames=steps)
    batches, update_seconds, credit, update_threads = [], [], 0.0, set()
    try:
        for batch in collector:
            batch = batch.reshape(-1)
            batches.append(batch.clone())
            buffer.extend(batch)
            agent.mbae.step(batch.numel())
            if updates and len(buffer) >= cfg.replay_buffer.batch_size:
                update_threads.add(torch.get_num_threads())
                start = time.perf_counter()
                credit += batch.numel() * cfg.optim.utd_ratio
                for _ in range(int(credit)):
                    sample = buffer.sample()
                    for step in agent.loss_steps.values():
                        step(sample)
                credit -= int(credit)
                update_seconds.append(time.perf_counter() - start)
            collector.update_policy_weights_()
    finally:
        collector.shutdown()
        if kind == "single":
            env.close()
    data = torch.cat(batches)
    first_of_episode = data["next", "step_count"].squeeze(-1) == 1
    periods = data["next", "period"][~first_of_episode].double().numpy()
    gap = cfg.env.kwargs.safety.max_step_gap_s
    return {
        "kind": kind,
        "updates": updates,
        "frames": data.numel(),
        "frames_per_batch": frames_per_batch,
        **period_statistics(periods, nominal=1.0 / cfg.env.kwargs.control_rate_hz),
        "periods_over_max_step_gap": int((periods > gap).sum()),
        "max_step_gap_s": gap,
        "truncated_episodes": int(data["next", "truncated"].sum()),
        "update_s_per_batch": round(float(np.mean(update_seconds)), 4) if update_seconds else 0.0,
        "update_torch_threads": sorted(update_threads),
    }


def main(argv: list[str] | None = None) -> None:
    """The command line (see the module docstring).

    Examples:
        >>> import tempfile
        >>> main(["timing", "--rates", "50", "--steps", "5", "--camera-size", "320", "240",
        ...       "--out", tempfile.mkdtemp() + "/timing.json"])  # doctest: +ELLIPSIS
        bare sleep loop at 50.0 Hz: ...
         50.0 Hz: period ...
        wrote .../timing.json
    """
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("mode", choices=("timing", "soak", "learning"))
    parser.add_argument("--rates", type=float, nargs="+", default=[30.0, 40.0, 50.0], help="timing: control rates, Hz")
    parser.add_argument("--steps", type=int, default=500, help="timing: steps per rate")
    parser.add_argument("--episodes", type=int, default=120, help="soak: episodes, one fault each")
    parser.add_argument("--frames-per-batch", type=int, default=64, help="learning: frames per collected batch")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--camera-size", type=int, nargs=2, default=(640, 480), metavar=("WIDTH", "HEIGHT"))
    parser.add_argument("--reset-speed", type=float, default=25.0, help="the emulator's RESET speed, u/s")
    parser.add_argument("--port", default="emulator",
                        help="timing: the robot's port; the default starts the emulator in this process")
    parser.add_argument("--camera", default="emulator", help="timing: the camera, with --port")
    parser.add_argument("--calibration", default=None, help="timing: the calibration file, with --port")
    parser.add_argument("--out", type=Path, default=None, help="JSON output (default: outputs/bench_hardware_<mode>.json)")
    args = parser.parse_args(argv)
    emulator = {"camera_size": tuple(args.camera_size), "reset_speed": args.reset_speed}
    machine = {"platform": platform.platform(), "processor": platform.processor(), "python": platform.python_version()}
    if args.mode == "timing":
        robot = {"port": args.port, "camera": args.camera, "calibration": args.calibration,
                 "emulator": {"seed": args.seed, **emulator}}
        result = {"machine": machine, "robot": {key: value for key, value in robot.items() if key != "emulator"},
                  "emulator": emulator if args.port == "emulator" else None,
                  "rates": [measure_timing(rate_hz=rate, steps=args.steps, seed=args.seed, robot=robot)
                            for rate in args.rates],
                  "sleep_baseline": sleep_baseline(rate_hz=max(args.rates), steps=args.steps)}
        baseline = result["sleep_baseline"]
        print(f"bare sleep loop at {baseline['rate_hz']:.1f} Hz: std {baseline['std_ms']:.3f} ms, "
              f"p01..p99 {baseline['p01_ms']:.3f}..{baseline['p99_ms']:.3f} ms, "
              f"max |error| {baseline['max_abs_error_ms']:.3f} ms")
        for row in result["rates"]:
            wire = row.get("command_period_on_the_wire")
            print(f"{row['rate_hz']:5.1f} Hz: period {row['mean_ms']:.3f} ms (nominal {row['nominal_ms']:.3f}), "
                  f"std {row['std_ms']:.3f} ms, p01..p99 {row['p01_ms']:.3f}..{row['p99_ms']:.3f} ms, "
                  f"max |error| {row['max_abs_error_ms']:.3f} ms, overruns {row['overruns']}, "
                  f"truncations {row['truncations']}"
                  + (f"; commands on the wire: std {wire['std_ms']:.3f} ms, "
                     f"max |error| {wire['max_abs_error_ms']:.3f} ms" if wire else ""))
    elif args.mode == "learning":
        load_before = os.getloadavg()
        cases = [measure_learning(kind=kind, updates=updates, steps=args.steps, frames_per_batch=args.frames_per_batch,
                                  seed=args.seed, emulator=emulator)
                 for kind in ("single", "multi_async") for updates in (False, True)]
        result = {"machine": machine, "emulator": emulator, "load_average_before": load_before,
                  "load_average_after": os.getloadavg(), "cases": cases}
        for row in cases:
            print(f"{row['kind']:12s} updates={'on ' if row['updates'] else 'off'}: period {row['mean_ms']:.3f} ms, "
                  f"std {row['std_ms']:.3f} ms, max |error| {row['max_abs_error_ms']:.3f} ms, "
                  f"periods > {row['max_step_gap_s']} s: {row['periods_over_max_step_gap']}, "
                  f"truncated episodes {row['truncated_episodes']}, updates {row['update_s_per_batch']:.3f} s/batch")
        print(f"load average before {load_before}, after {result['load_average_after']}")
    else:
        result = {"machine": machine, "emulator": emulator,
                  **soak(episodes=args.episodes, seed=args.seed, emulator=emulator)}
        print(f"faults injected {result['faults_injected']}: truncated with a reason "
              f"{result['faults_truncated_with_reason']}, ridden out {result['faults_tolerated']}; "
              f"transitions lost {result['transitions_lost']} of {result['steps']} steps, "
              f"exceptions {len(result['exceptions'])}, reconnections {result['reconnections']}, "
              f"truncations before the fault {len(result['truncations_before_the_fault'])}")
        for fault, tally in result["by_fault"].items():
            print(f"  {fault:15s} {tally}")
    out = args.out or Path("outputs") / f"bench_hardware_{args.mode}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
