"""Checkpoint files: one torch file per run, replaced atomically, read back without running code."""
from __future__ import annotations

import errno
import hashlib
import os
import pickle
import random
import re
import warnings
import zipfile
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase

__all__ = [
    "CheckpointError",
    "save_checkpoint",
    "load_checkpoint",
    "load_plain_file",
    "load_modules",
    "rng_state",
    "set_rng_state",
    "tensordict_state",
    "tensordict_from_state",
    "non_finite_entries",
    "config_changes",
    "state_digest",
]

# checkpoints written before the numpy RNG state became a tensor hold a numpy array; rebuilding one runs
# no code, so these are allowed on load
_NUMPY_ARRAY_GLOBALS = (np._core.multiarray._reconstruct, np.ndarray, np.dtype, np.dtypes.UInt32DType)
# what every checkpoint written by the trainer holds; a file without them is not one
_REQUIRED_KEYS = ("frames", "updates", "update_credit", "modules", "optimizers", "config")


class CheckpointError(ValueError):
    """A checkpoint (or transition-log) file that cannot be used. The message is one line naming the file."""


def state_digest(state: Any) -> str:
    """The SHA-256 of a checkpoint's content: every tensor's bytes, dtype and shape and every other value, by
    its place in the nested state; the same content gives the same digest, however it was serialised.

    Examples:
        >>> import torch
        >>> state_digest({"w": torch.zeros(2)}) == state_digest({"w": torch.zeros(2)}) != state_digest({"w": torch.ones(2)})
        True
    """
    digest = hashlib.sha256()

    def visit(value: Any, place: str) -> None:
        digest.update(place.encode())
        if isinstance(value, torch.Tensor):
            tensor = value.detach().cpu().contiguous()
            digest.update(f"tensor {tensor.dtype} {tuple(tensor.shape)}".encode())
            digest.update(tensor.reshape(-1).view(torch.uint8).numpy().tobytes())
        elif isinstance(value, np.ndarray):
            digest.update(f"array {value.dtype} {value.shape}".encode() + np.ascontiguousarray(value).tobytes())
        elif isinstance(value, Mapping):
            for key, item in value.items():
                visit(item, f"{place}.{key}")
        elif isinstance(value, (list, tuple)):
            for index, item in enumerate(value):
                visit(item, f"{place}[{index}]")
        else:
            digest.update(repr(value).encode())

    visit(state, "")
    return digest.hexdigest()


def _write_problem(error: BaseException, directory: Path) -> str:
    """What stopped a write, in a few words: a full disk, a read-only or missing folder, or the error itself."""
    code = getattr(error, "errno", None)
    if code == errno.ENOSPC or (code is None and directory.exists() and os.statvfs(directory).f_bavail == 0):
        return os.strerror(errno.ENOSPC)
    if isinstance(error, OSError) and error.strerror:
        return error.strerror
    return _first_line(str(error))


def save_checkpoint(path: str | Path, state: dict[str, Any]) -> Path:
    """Writes ``state`` with its :func:`state_digest` to ``path`` through a temporary file, so a crash never
    leaves half a checkpoint.

    ``state`` holds only what :func:`load_plain_file` reads back: tensors, numbers, strings, lists,
    tuples and dicts of them; :func:`tensordict_state` turns a tensordict into such data. A failed write
    (a full disk, a read-only folder) removes the temporary file, leaves the previous checkpoint as it was
    and raises a :class:`CheckpointError` of one line.

    Examples:
        >>> import tempfile, torch
        >>> path = save_checkpoint(tempfile.mkdtemp() + "/last.pt", {"frames": 10, "w": torch.ones(2)})
        >>> load_plain_file(path)["frames"]
        10
    """
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        torch.save({**state, "sha256": state_digest(state)}, tmp)
        # the data reaches the disk before the rename makes it the checkpoint (a power cut keeps the old one)
        with open(tmp, "rb") as file:
            os.fsync(file.fileno())
        os.replace(tmp, path)
    except (OSError, RuntimeError) as error:
        tmp.unlink(missing_ok=True)
        raise CheckpointError(
            f"cannot write checkpoint {path}: {_write_problem(error, path.parent)}; the previous checkpoint, if any, "
            "is unchanged"
        ) from None
    return path


def load_plain_file(path: str | Path, *, what: str = "checkpoint", mmap: bool = False) -> Any:
    """Reads a torch file with ``weights_only=True``: plain data loads, a pickled object never runs.

    ``what`` names the file in errors; ``mmap`` maps the tensors rather than reading them (to read a
    counter out of a large checkpoint).

    Every failure is a :class:`CheckpointError` whose one line names the file and what is wrong with it.

    Examples:
        >>> import pickle, tempfile
        >>> path = tempfile.mkdtemp() + "/last.pt"
        >>> with open(path, "wb") as file:
        ...     pickle.dump(print, file, protocol=2)
        >>> load_plain_file(path)  # doctest: +ELLIPSIS
        Traceback (most recent call last):
        ...
        torchrl_mbae.pipeline.checkpoint.CheckpointError: checkpoint .../last.pt holds a Python object (print), not plain data: it was not loaded, since loading it could run code
    """
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{what} {path} does not exist")
    if path.stat().st_size == 0:
        raise CheckpointError(f"{what} {path} is empty (0 bytes): its write never completed")
    try:
        with warnings.catch_warnings():
            # a foreign pickle makes torch warn about its protocol before refusing it
            warnings.simplefilter("ignore", UserWarning)
            with torch.serialization.safe_globals(list(_NUMPY_ARRAY_GLOBALS)):
                return torch.load(path, map_location="cpu", weights_only=True, mmap=mmap)
    except pickle.UnpicklingError as error:
        # the weights-only unpickler names what it refused: "Unsupported global: GLOBAL posix.system ..."
        refused_global = re.search(r"GLOBAL (\S+)", str(error))
        if refused_global:
            name = refused_global.group(1)
            raise CheckpointError(
                f"{what} {path} holds a Python object ({name}), not plain data: it was not loaded, since "
                "loading it could run code"
            ) from None
        with open(path, "rb") as file:
            if file.read(1) == b"\x80":
                # a pickle's first opcode (PROTO): a raw pickle, not a torch file, which the safe loader stops at
                raise CheckpointError(
                    f"{what} {path} holds a Python object (a raw pickle, not a torch file of plain data): it was not "
                    "loaded, since loading it could run code"
                ) from None
        operand = re.search(r"Unsupported [^\n]*", str(error))
        reason = operand.group(0).strip() if operand else _first_line(str(error))
        raise CheckpointError(f"{what} {path} is not a torch file of plain data ({reason}): it was not loaded") from None
    except (EOFError, RuntimeError, zipfile.BadZipFile, OSError, ValueError) as error:
        size = path.stat().st_size
        raise CheckpointError(
            f"{what} {path} is truncated or corrupt ({size} bytes; {type(error).__name__}: {_first_sentence(error)})"
        ) from None


def _first_line(message: str) -> str:
    return message.strip().splitlines()[0] if message.strip() else "no detail"


def _first_sentence(error: BaseException) -> str:
    return _first_line(str(error)).split(". ")[0]


def load_checkpoint(path: str | Path) -> dict[str, Any]:
    """Reads a checkpoint written by the trainer (on the CPU), checking that it is one.

    Examples:
        >>> import tempfile
        >>> path = save_checkpoint(tempfile.mkdtemp() + "/last.pt", {"frames": 10})
        >>> load_checkpoint(path)  # doctest: +ELLIPSIS
        Traceback (most recent call last):
        ...
        torchrl_mbae.pipeline.checkpoint.CheckpointError: checkpoint .../last.pt is not a training checkpoint: it lacks updates, update_credit, modules, optimizers, config
    """
    state = load_plain_file(path)
    if not isinstance(state, Mapping):
        raise CheckpointError(f"checkpoint {path} is not a training checkpoint: it holds a {type(state).__name__}")
    missing = [key for key in _REQUIRED_KEYS if key not in state]
    if missing:
        raise CheckpointError(f"checkpoint {path} is not a training checkpoint: it lacks {', '.join(missing)}")
    state = dict(state)
    # checkpoints written before the digest have none to check
    stored = state.pop("sha256", None)
    if stored is not None and stored != state_digest(state):
        raise CheckpointError(f"checkpoint {path} fails its SHA-256 check: it changed after it was written (a damaged "
                              "disk or copy, or an edit); it was not loaded")
    return state


def load_modules(modules: Mapping[str, torch.nn.Module], state: dict[str, Any], names: Iterable[str]) -> None:
    """Loads ``state["modules"][name]`` into ``modules[name]`` for each name.

    A missing module, or one whose tensors do not fit (another network size), is a
    :class:`CheckpointError` naming the module and the first mismatching entries.
    """
    for name in names:
        if name not in state["modules"]:
            raise CheckpointError(
                f"the checkpoint has no module {name!r} (this config needs it); it has {sorted(state['modules'])}"
            )
        try:
            modules[name].load_state_dict(state["modules"][name])
        except RuntimeError as error:
            # torch lists every mismatch on its own line; the first ones say enough
            details = [line.strip().rstrip(".") for line in str(error).splitlines()[1:] if line.strip()]
            shown = "; ".join(details[:2]) + ("; ..." if len(details) > 2 else "")
            raise CheckpointError(f"module {name!r} of the checkpoint does not fit this config: {shown}") from None


def rng_state() -> dict[str, Any]:
    """The global torch, numpy and python RNG states.

    Examples:
        >>> import numpy as np
        >>> state = rng_state()
        >>> first = np.random.rand()
        >>> set_rng_state(state)
        >>> np.random.rand() == first
        True
    """
    name, keys, position, has_gauss, cached_gaussian = np.random.get_state()
    # the numpy state's key array as a tensor, so that a checkpoint is plain tensors and numbers
    numpy_state = [name, torch.from_numpy(keys.astype(np.int64)), position, has_gauss, cached_gaussian]
    return {"torch": torch.get_rng_state(), "numpy": numpy_state, "python": random.getstate()}


def set_rng_state(state: dict[str, Any]) -> None:
    """Restores what :func:`rng_state` returned."""
    torch.set_rng_state(state["torch"])
    name, keys, *rest = state["numpy"]
    np.random.set_state((name, np.asarray(keys, dtype=np.int64).astype(np.uint32), *rest))
    version, internal, gauss_next = state["python"]
    # a weights-only load gives lists where python wrote tuples
    random.setstate((version, tuple(internal), gauss_next))


def tensordict_state(tensordict: TensorDictBase) -> dict[str, Any]:
    """A tensordict as plain data (its batch size and nested dict of tensors), for a safe file.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> td = TensorDict({"a": torch.ones(3, 2), ("next", "b"): torch.zeros(3, 1)}, batch_size=[3])
        >>> (tensordict_from_state(tensordict_state(td)) == td).all()
        True
    """
    return {"batch_size": list(tensordict.batch_size), "data": tensordict.detach().cpu().to_dict()}


def tensordict_from_state(state: Mapping[str, Any]) -> TensorDict:
    """Inverts :func:`tensordict_state`."""
    return TensorDict(state["data"], batch_size=state["batch_size"])


def non_finite_entries(state: Any, prefix: str = "") -> list[str]:
    """The dotted names of the floating-point tensors in a nested state that hold a NaN or an inf.

    Examples:
        >>> import torch
        >>> non_finite_entries({"actor": {"w": torch.tensor([1.0, float("nan")]), "n": torch.tensor([3])}})
        ['actor.w']
    """
    if isinstance(state, torch.Tensor):
        return [prefix] if state.is_floating_point() and not torch.isfinite(state).all() else []
    if isinstance(state, Mapping):
        items = state.items()
    elif isinstance(state, (list, tuple)):
        items = enumerate(state)
    else:
        return []
    found = []
    for key, value in items:
        found += non_finite_entries(value, f"{prefix}.{key}" if prefix else str(key))
    return found


def _flatten(config: Any, prefix: str = "") -> dict[str, Any]:
    if isinstance(config, Mapping):
        flat: dict[str, Any] = {}
        for key, value in config.items():
            flat.update(_flatten(value, f"{prefix}.{key}" if prefix else str(key)))
        return flat or {prefix: {}}
    return {prefix: config}


# the keys whose change makes a config section another thing altogether
_SECTION_IDENTITY = ("name", "enabled")


def config_changes(
    saved: Mapping[str, Any],
    current: Mapping[str, Any],
    *,
    may_change: Iterable[str],
    defaults: Mapping[str, Any] | None = None,
) -> list[str]:
    """The dotted keys whose values differ between two configs (plain nested dicts), each as
    ``key: old -> new``, leaving out the keys under any of the ``may_change`` prefixes.

    A section whose ``name`` or ``enabled`` changed (another env, MBAE turned off) is one entry,
    which counts its other changed keys rather than listing them. A key the saved config lacks is
    unchanged where its current value is its value in ``defaults`` (the schema's): a key added
    after the checkpoint was written, whose default keeps what the code did before.

    Examples:
        >>> saved = {"env": {"name": "particle", "n_dims": 10}, "collector": {"total_frames": 10}, "seed": 0}
        >>> current = {"env": {"name": "membrane", "n_dims": 5}, "collector": {"total_frames": 20}, "seed": 1}
        >>> config_changes(saved, current, may_change=["collector.total_frames"])
        ["env.name: 'particle' -> 'membrane' (and 1 other env key)", 'seed: 0 -> 1']
        >>> newer = {"seed": 0, "world_model": {"every": 1, "batch_size": None}}
        >>> config_changes({"seed": 0, "world_model": {"every": 1}}, newer, may_change=[], defaults=newer)
        []
    """
    allowed = tuple(may_change)
    old, new = _flatten(saved), _flatten(current)
    defaults_flat = _flatten(defaults) if defaults else {}

    def saved_value(key: str) -> Any:
        return old[key] if key in old else defaults_flat.get(key, "<absent>")

    differing = [
        key
        for key in sorted(old.keys() | new.keys())
        if saved_value(key) != new.get(key, "<absent>")
        and not any(key == prefix or key.startswith(prefix + ".") for prefix in allowed)
    ]
    # the section of each changed identifying key, and that key
    renamed = {
        key.rpartition(".")[0]: key for key in differing if key.rpartition(".")[2] in _SECTION_IDENTITY and "." in key
    }
    changes = []
    for key in differing:
        section = key.rpartition(".")[0]
        within_renamed = next((s for s in renamed if key.startswith(s + ".")), None)
        if within_renamed is not None and key != renamed[within_renamed]:
            continue
        change = f"{key}: {old.get(key, '<absent>')!r} -> {new.get(key, '<absent>')!r}"
        if section in renamed:
            others = sum(1 for other in differing if other.startswith(section + ".") and other != key)
            if others:
                change += f" (and {others} other {section} key{'s' if others > 1 else ''})"
        changes.append(change)
    return changes
