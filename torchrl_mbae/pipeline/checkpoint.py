"""Checkpoint files: one torch file per run, replaced atomically."""
from __future__ import annotations

import os
import random
from pathlib import Path
from typing import Any

import numpy as np
import torch

__all__ = ["save_checkpoint", "load_checkpoint", "load_modules", "rng_state", "set_rng_state"]


def save_checkpoint(path: str | Path, state: dict[str, Any]) -> Path:
    """Writes ``state`` to ``path`` through a temporary file, so a crash never leaves half a checkpoint.

    Examples:
        >>> import tempfile, torch
        >>> path = save_checkpoint(tempfile.mkdtemp() + "/last.pt", {"frames": 10, "w": torch.ones(2)})
        >>> load_checkpoint(path)["frames"]
        10
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    torch.save(state, tmp)
    os.replace(tmp, path)
    return path


def load_checkpoint(path: str | Path) -> dict[str, Any]:
    """Reads a checkpoint written by :func:`save_checkpoint` (on the CPU)."""
    # checkpoints hold numpy and python RNG states besides tensors
    return torch.load(Path(path), map_location="cpu", weights_only=False)


def load_modules(modules: dict[str, torch.nn.Module], state: dict[str, Any], names) -> None:
    """Loads ``state["modules"][name]`` into ``modules[name]`` for each name; a missing one is an error."""
    for name in names:
        if name not in state["modules"]:
            raise KeyError(f"the checkpoint has no module {name!r}; it has {sorted(state['modules'])}")
        modules[name].load_state_dict(state["modules"][name])


def rng_state() -> dict[str, Any]:
    """The global torch, numpy and python RNG states."""
    return {"torch": torch.get_rng_state(), "numpy": np.random.get_state(), "python": random.getstate()}


def set_rng_state(state: dict[str, Any]) -> None:
    """Restores what :func:`rng_state` returned."""
    torch.set_rng_state(state["torch"])
    np.random.set_state(state["numpy"])
    random.setstate(state["python"])
