"""``python -m torchrl_mbae_envs.membrane.emulator``: the device emulator standalone, for a host in another process.

It starts a :class:`~torchrl_mbae_envs.membrane.emulator_device.MembraneEmulator` that writes its camera
frames to a file, saves its calibration next to them, prints the port, the frame file and the
calibration file to give the hardware env, optionally injects random faults, and stops on SIGTERM,
Ctrl-C or after ``--duration`` seconds (``--help`` lists the options).
"""
from __future__ import annotations

import argparse
import logging
import math
import signal
import threading
import time
from pathlib import Path

import numpy as np

from torchrl_mbae_envs.membrane.emulated_firmware import FIRMWARE_RESET_SPEED
from torchrl_mbae_envs.membrane.emulator_device import FAULTS, MembraneEmulator

__all__ = ["main"]


def _parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog="python -m torchrl_mbae_envs.membrane.emulator",
        description="Emulate the Membrane robot on a pseudo-terminal: its serial protocol, MuJoCo physics "
                    "and a camera that writes frames to a file.",
    )
    parser.add_argument("--directory", type=Path, default=None,
                        help="where the port link (tty), frame.bmp and calibration.json go "
                             "(default: a new temporary directory, removed on exit)")
    parser.add_argument("--seed", type=int, default=None)
    parser.add_argument("--camera-size", type=int, nargs=2, default=(640, 480), metavar=("WIDTH", "HEIGHT"))
    parser.add_argument("--camera-noise", type=int, default=3, help="sensor noise, in grey levels")
    parser.add_argument("--reset-speed", type=float, default=FIRMWARE_RESET_SPEED, help="RESET move speed, u/s")
    parser.add_argument("--faults", nargs="*", default=(), choices=FAULTS,
                        help="inject these faults, one at a time, at random")
    parser.add_argument("--fault-every", type=float, default=10.0, help="mean seconds between faults")
    parser.add_argument("--fault-duration", type=float, default=0.5, help="seconds each fault lasts")
    parser.add_argument("--duration", type=float, default=None, help="stop after this many seconds")
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> None:
    """The ``python -m torchrl_mbae_envs.membrane.emulator`` command.

    Examples:
        >>> main(["--duration", "0.2", "--camera-size", "64", "48"])  # doctest: +ELLIPSIS
        port: .../tty
        camera: .../frame.bmp
        calibration: .../calibration.json
        faults injected: {}
    """
    args = _parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    emulator = MembraneEmulator(seed=args.seed, camera_size=tuple(args.camera_size), camera_noise=args.camera_noise,
                                reset_speed=args.reset_speed, directory=args.directory, write_frames=True)
    calibration_path = emulator.directory / "calibration.json"
    emulator.calibration.save(calibration_path)
    stopped = threading.Event()
    previous_handler = signal.signal(signal.SIGTERM, lambda signum, frame: stopped.set())
    emulator.start()
    print(f"port: {emulator.port}\ncamera: {emulator.frames_path}\ncalibration: {calibration_path}", flush=True)
    rng = np.random.default_rng(args.seed)
    end = math.inf if args.duration is None else time.monotonic() + args.duration
    try:
        while not stopped.is_set() and time.monotonic() < end:
            # faults come after exponential waits (a Poisson process); without faults, just wait
            wait = rng.exponential(args.fault_every) if args.faults else 1.0
            if not stopped.wait(min(wait, max(end - time.monotonic(), 0.0))) and args.faults and time.monotonic() < end:
                emulator.inject(str(rng.choice(args.faults)), duration_s=args.fault_duration)
    except KeyboardInterrupt:
        pass
    finally:
        emulator.stop()
        signal.signal(signal.SIGTERM, previous_handler)
        print(f"faults injected: {dict(emulator.injected)}", flush=True)


if __name__ == "__main__":
    main()
