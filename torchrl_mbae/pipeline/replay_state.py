"""The replay buffer in a checkpoint: its rows up to the fill level, never the capacity it has not written."""
from __future__ import annotations

import copy
from collections.abc import Callable
from typing import Any

import torch
from tensordict import TensorDictBase
from torchrl.data import TensorDictReplayBuffer

__all__ = ["replay_state", "load_replay_state"]


def _map(rows: dict[str, Any], function: Callable[[torch.Tensor], torch.Tensor]) -> dict[str, Any]:
    """The storage's state (a flat dict of tensors by dotted key, whose ``_metadata`` holds the batch size)
    with ``function`` applied to each tensor; the dict's type and metadata are kept."""
    mapped = copy.copy(rows)
    for key, value in rows.items():
        if isinstance(value, torch.Tensor):
            mapped[key] = function(value)
    return mapped


def replay_state(buffer: TensorDictReplayBuffer, *, with_rows: bool = True) -> dict[str, Any]:
    """``buffer.state_dict()`` with its storage cut to the rows written so far (``with_rows=False``: to none).

    A lazily allocated storage holds its whole capacity, whose unwritten rows are whatever memory held
    before: saved, they would make two identical runs write different files, carry stale process memory
    into a shared file and size the file by the capacity. Without rows (a transition log holds them), the
    state keeps the storage's keys, dtypes and shapes, and the write cursor.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
        >>> buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(1000))
        >>> _ = buffer.extend(TensorDict(x=torch.ones(3), batch_size=[3]))
        >>> replay_state(buffer)["_storage"]["_storage"]["x"].shape
        torch.Size([3])
    """
    state = buffer.state_dict()
    storage = state["_storage"]
    if storage.get("_storage") is not None:
        rows = storage["_len"] if with_rows else 0
        storage["_storage"] = _map(storage["_storage"], lambda tensor: tensor[:rows].clone())
    return state


def load_replay_state(
    buffer: TensorDictReplayBuffer,
    state: dict[str, Any],
    *,
    capacity: int,
    log_rows: TensorDictBase | None = None,
    rows_before: int = 0,
) -> None:
    """Loads a :func:`replay_state` into ``buffer``, its storage padded with zeros back to ``capacity``.

    ``log_rows``: the rows to write back from a transition log, the last ones collected, of which
    ``rows_before`` were collected before the first. Each goes where the buffer's round-robin writer put
    it (collected row ``k`` at ``k % capacity``), so that sampling draws exactly what it drew before.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
        >>> make = lambda: TensorDictReplayBuffer(storage=LazyTensorStorage(4))
        >>> original = make()
        >>> _ = original.extend(TensorDict(x=torch.arange(6.0), batch_size=[6]))  # wraps: rows 4, 5 at 0, 1
        >>> restored = make()
        >>> load_replay_state(restored, replay_state(original, with_rows=False), capacity=4,
        ...                   log_rows=TensorDict(x=torch.arange(2.0, 6.0), batch_size=[4]), rows_before=2)
        >>> restored[:]["x"].tolist() == original[:]["x"].tolist() == [4.0, 5.0, 2.0, 3.0]
        True
    """
    storage = state["_storage"]
    if storage.get("_storage") is None:
        buffer.load_state_dict(state)
        return

    def padded(tensor: torch.Tensor) -> torch.Tensor:
        full = tensor.new_zeros((capacity, *tensor.shape[1:]))
        full[: tensor.shape[0]] = tensor
        return full

    rows = _map(storage["_storage"], padded)
    if log_rows is not None:
        positions = (torch.arange(log_rows.numel()) + rows_before) % capacity
        for key, value in log_rows.items(include_nested=True, leaves_only=True):
            name = key if isinstance(key, str) else ".".join(key)
            rows[name][positions] = value.to(rows[name].dtype)
        if "index" in rows:
            # TorchRL's storage keeps each row's own position beside its data
            rows["index"] = torch.arange(capacity, dtype=rows["index"].dtype)
    buffer.load_state_dict({**state, "_storage": {**storage, "_storage": rows}})
