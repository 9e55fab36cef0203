"""Handing a process's hold on the Membrane robot to a collector's worker process, and taking it back."""
from __future__ import annotations

from collections.abc import Iterable

from torchrl.envs import EnvBase

from torchrl_mbae_envs.membrane.robot_registry import is_open

__all__ = ["RobotLease"]


class RobotLease:
    """The robot on ``port``, lent to a collector's worker for the collection, then back to the trainer.

    A serial port is opened for exclusive use, so while a worker steps the robot no env of the
    trainer's process may hold it: the trainer's envs measure the observation statistics and evaluate
    first, :meth:`hand_over` closes them, and :meth:`take_back` (once the worker has stopped) lets the
    trainer open an evaluation env again. :meth:`check_held` refuses work on the robot while it is lent.

    Args:
        port (str): the robot's serial port (a device, a pty or a URL; not ``"emulator"``, with which each
            process starts its own emulated robot and nothing is shared).

    Examples:
        >>> lease = RobotLease("/dev/ttyACM0")
        >>> lease.hand_over([])
        >>> lease.check_held("evaluate")
        Traceback (most recent call last):
        ...
        RuntimeError: the collector's worker holds the robot on /dev/ttyACM0: the trainer cannot evaluate until it has stopped
        >>> lease.take_back()
        >>> lease.check_held("evaluate")
    """

    def __init__(self, port: str) -> None:
        self.port = port
        self.lent = False

    def hand_over(self, envs: Iterable[EnvBase]) -> None:
        """Closes ``envs`` (the trainer's), and with them this process's hold on the port."""
        for env in envs:
            env.close()
        if is_open(self.port):
            raise RuntimeError(f"another env of this process still holds the robot on {self.port}, which the "
                               f"collector's worker is to open: close it first")
        self.lent = True

    def take_back(self) -> None:
        """Marks the robot free for this process again; call it once the worker has stopped."""
        self.lent = False

    def check_held(self, action: str) -> None:
        """Raises if the robot is lent, naming the ``action`` that needs it."""
        if self.lent:
            raise RuntimeError(f"the collector's worker holds the robot on {self.port}: the trainer cannot {action} "
                               "until it has stopped")
