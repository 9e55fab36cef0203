"""Checks of the machine a config names (its device, its serial port), run before any work is done.

Each check returns ``None`` when the value can work, or the reason it cannot, in the form the
config validator puts after ``key=value is invalid:``.
"""
from __future__ import annotations

import importlib.util
import os
import re
import shutil
import stat
from collections.abc import Callable
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

__all__ = ["EMULATOR_PORT", "device_problem", "serial_port_problem", "available_memory", "disk_space_problem",
           "env_kwargs_problem", "gym_entry_point", "ray_available"]

_DEVICE = re.compile(r"(cpu|cuda|mps)(:(\d+))?")
# the serial-port value that starts the device emulator instead (torchrl_mbae_envs.membrane.hardware)
EMULATOR_PORT = "emulator"
# pyserial's URL schemes that name a host and a port
_NETWORK_SCHEMES = ("socket", "rfc2217")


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
        >>> serial_port_problem("/dev/null"), serial_port_problem("socket://")
        ('is a mem device, not a serial port or a pseudo-terminal', 'a socket:// URL needs a host and a port, as socket://<host>:<port>')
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
        scheme, _, _ = port.partition("://")
        address = urlsplit(port)
        if scheme in _NETWORK_SCHEMES and not (address.hostname and address.port):
            return f"a {scheme}:// URL needs a host and a port, as {scheme}://<host>:<port>"
        return None
    path = Path(port)
    if not path.exists():
        return f"no such device (serial ports here: {_available_ports()}; or {EMULATOR_PORT})"
    if not stat.S_ISCHR(path.stat().st_mode):
        return "is not a character device (a serial port or a pseudo-terminal)"
    # Linux names each character device's kind in sysfs: a serial port is a tty, /dev/null a mem device
    # (pseudo-terminals have no entry); the device itself is not opened, which would reset some boards
    rdev = path.stat().st_rdev
    subsystem = Path(f"/sys/dev/char/{os.major(rdev)}:{os.minor(rdev)}/subsystem")
    if subsystem.exists() and subsystem.resolve().name != "tty":
        return f"is a {subsystem.resolve().name} device, not a serial port or a pseudo-terminal"
    if not os.access(path, os.R_OK | os.W_OK):
        return "is not readable and writable by this user (on Linux, join the dialout group)"
    return None


def ray_available() -> bool:
    """Whether Ray is installed (the ``[ray]`` extra), found without importing it."""
    return importlib.util.find_spec("ray") is not None


def available_memory() -> int | None:
    """The bytes of memory this machine can still give (Linux's ``MemAvailable``), or ``None`` if unknown."""
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_AVPHYS_PAGES")
    except (ValueError, OSError):
        return None


def disk_space_problem(run_dir: str | Path, *, bytes_needed: int) -> str | None:
    """Why the disk of ``run_dir`` (or of its nearest existing parent) cannot take ``bytes_needed`` more bytes, or
    ``None`` (also when the free space is unknown).

    Examples:
        >>> disk_space_problem("/tmp/a/run", bytes_needed=1) is None
        True
        >>> disk_space_problem("/tmp", bytes_needed=2**50)  # doctest: +ELLIPSIS
        'needs about 1024.0 TiB on /tmp, and ... GiB are free'
    """
    path = Path(run_dir).resolve()
    while not path.exists():
        path = path.parent
    try:
        free = shutil.disk_usage(path).free
    except OSError:
        return None
    if bytes_needed <= free:
        return None
    return f"needs about {_size(bytes_needed)} on {path}, and {_size(free)} are free"


def _size(num_bytes: int) -> str:
    for unit, scale in (("TiB", 2**40), ("GiB", 2**30), ("MiB", 2**20)):
        if num_bytes >= scale:
            return f"{num_bytes / scale:.1f} {unit}"
    return f"{num_bytes / 2**10:.1f} KiB"


def gym_entry_point(env_id: str) -> tuple[Any, Callable[..., Any]] | None:
    """The gymnasium spec of ``env_id`` and the class (or function) that makes it, without making one; ``None``
    for an unknown id.

    Examples:
        >>> spec, entry_point = gym_entry_point("MembraneTarget-v0")
        >>> spec.id, "state_drawn" in entry_point.metadata["render_modes"]
        ('MembraneTarget-v0', True)
    """
    import gymnasium
    import torchrl_mbae_envs  # noqa: F401  (registers the project's ids)

    try:
        spec = gymnasium.spec(env_id)
    except gymnasium.error.Error:
        return None
    entry_point = spec.entry_point
    if isinstance(entry_point, str):
        module, _, name = entry_point.partition(":")
        entry_point = getattr(importlib.import_module(module), name)
    return spec, entry_point


def env_kwargs_problem(env_id: str, kwargs: dict) -> str | None:
    """Why gymnasium env ``env_id`` takes none of some ``kwargs``, or ``None`` (also for an unknown id, or a
    constructor that takes any keyword).

    Examples:
        >>> env_kwargs_problem("MembraneTarget-v0", {"obs_noise_std": 0.0}) is None
        True
        >>> env_kwargs_problem("MembraneTarget-v0", {"bogus": 1})  # doctest: +ELLIPSIS
        "has no argument 'bogus': MembraneTarget-v0 takes ..."
    """
    found = gym_entry_point(env_id)
    if found is None:
        return None
    spec, entry_point = found
    parameters = _keyword_names(entry_point)
    if parameters is None:
        return None
    unknown = sorted(set(kwargs) - set(parameters) - set(spec.kwargs))
    if not unknown:
        return None
    takes = ", ".join(parameters) or "no arguments"
    return f"has no argument {unknown[0]!r}: {env_id} takes {takes}"


def _keyword_names(entry_point) -> list[str] | None:
    """The argument names a constructor takes, following a class's ``**kwargs`` into its bases' ``__init__``
    (an env subclass that adds options and passes the rest on); ``None`` where any keyword goes."""
    import inspect

    signatures = ([inspect.signature(cls.__dict__["__init__"]) for cls in entry_point.__mro__ if "__init__" in cls.__dict__]
                  if inspect.isclass(entry_point) else [inspect.signature(entry_point)])
    names: list[str] = []
    for signature in signatures:
        kinds = {parameter.kind for parameter in signature.parameters.values()}
        names += [name for name, parameter in signature.parameters.items() if name != "self" and parameter.kind not in
                  (inspect.Parameter.VAR_POSITIONAL, inspect.Parameter.VAR_KEYWORD) and name not in names]
        if inspect.Parameter.VAR_KEYWORD not in kinds:
            return names
    return None
