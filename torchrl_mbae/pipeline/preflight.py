"""Checks of the machine a config names (its device, its serial port), run before any work is done.

Each check returns ``None`` when the value can work, or the reason it cannot, in the form the
config validator puts after ``key=value is invalid:``.
"""
from __future__ import annotations

import os
import re
import stat
from pathlib import Path

__all__ = ["EMULATOR_PORT", "device_problem", "serial_port_problem"]

_DEVICE = re.compile(r"(cpu|cuda|mps)(:(\d+))?")
# the serial-port value that starts the device emulator instead (torchrl_mbae_envs.membrane.hardware)
EMULATOR_PORT = "emulator"


def device_problem(device: object) -> str | None:
    """Why ``device`` is no torch device of this machine, or ``None``.

    Examples:
        >>> device_problem("cpu") is None
        True
        >>> device_problem("banana")
        'must be cpu, cuda, cuda:N or mps'
    """
    match = _DEVICE.fullmatch(device) if isinstance(device, str) else None
    if match is None:
        return "must be cpu, cuda, cuda:N or mps"
    kind, index = match.group(1), match.group(3)
    if kind == "cpu":
        return None
    # only a device other than the CPU needs torch to be asked
    import torch

    if kind == "mps":
        return None if torch.backends.mps.is_available() else "this machine has no MPS device"
    count = torch.cuda.device_count() if torch.cuda.is_available() else 0
    if count == 0:
        return f"this machine has no CUDA device (torch {torch.__version__} sees none)"
    if index is not None and int(index) >= count:
        return f"this machine has {count} CUDA device(s): cuda:0 to cuda:{count - 1}"
    return None


def _available_ports() -> str:
    from serial.tools import list_ports

    ports = sorted(port.device for port in list_ports.comports())
    return ", ".join(ports) if ports else "none found"


def serial_port_problem(port: object) -> str | None:
    """Why the robot's serial ``port`` cannot be opened, or ``None``; it opens nothing.

    A device path must exist, be a character device (a serial port or a pseudo-terminal) and be
    readable and writable; a pyserial URL (``socket://``, ``loop://``) must have a scheme pyserial
    knows; ``"emulator"`` always works.

    Examples:
        >>> serial_port_problem("emulator") is None
        True
        >>> serial_port_problem("/dev/ttyNOPE")  # doctest: +ELLIPSIS
        'no such device (serial ports here: ...; or emulator)'
    """
    if not isinstance(port, str) or not port:
        return "must be a serial device path, a pyserial URL or emulator"
    if port == EMULATOR_PORT:
        return None
    if "://" in port:
        import serial

        try:
            serial.serial_for_url(port, do_not_open=True)
        except (ValueError, serial.SerialException) as error:
            return f"pyserial cannot use this URL ({error})"
        return None
    path = Path(port)
    if not path.exists():
        return f"no such device (serial ports here: {_available_ports()}; or {EMULATOR_PORT})"
    if not stat.S_ISCHR(path.stat().st_mode):
        return "is not a character device (a serial port or a pseudo-terminal)"
    if not os.access(path, os.R_OK | os.W_OK):
        return "is not readable and writable by this user (on Linux, join the dialout group)"
    return None
