"""Which code a run ran: the commit of the checkout the package was imported from, and whether it was dirty.

Every start of a run (a fresh one, or a resume) appends one *segment* to ``<run dir>/provenance.json``:
the frame it started from, the commit, whether the checkout had uncommitted changes, and the versions
of the packages that compute. A run resumed into a new directory copies the segments of the run it
resumes first, so the file always covers every frame. A report trusts a run only where every segment
names the same commit on a clean tree (:func:`run_commit`).
"""
from __future__ import annotations

import json
import os
import socket
import subprocess
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path
from typing import Any

__all__ = ["PROVENANCE_NAME", "code_state", "record_provenance", "read_provenance", "run_commit"]

PROVENANCE_NAME = "provenance.json"
_PACKAGES = ("torchrl-mbae", "torch", "torchrl", "tensordict")
# the checkout an editable install imports from: the folder above the package
_SOURCE = Path(__file__).resolve().parents[2]


def _git(source: Path, *args: str) -> str | None:
    try:
        result = subprocess.run(["git", "-C", str(source), *args], capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return result.stdout.strip() if result.returncode == 0 else None


def code_state(source: str | Path | None = None) -> dict[str, Any]:
    """The commit of ``source`` (default: the checkout this package runs from), its dirtiness and versions.

    ``commit`` and ``dirty`` are ``None`` when ``source`` is not the top of a git checkout (an
    installed wheel): the code is then known by its ``torchrl-mbae`` version only. ``dirty`` counts
    modified tracked files and untracked files that git does not ignore.

    Examples:
        >>> import tempfile
        >>> state = code_state(tempfile.mkdtemp())  # not a checkout
        >>> state["commit"], state["dirty"], sorted(state["versions"])
        (None, None, ['tensordict', 'torch', 'torchrl', 'torchrl-mbae'])
    """
    source = Path(source).resolve() if source is not None else _SOURCE
    top = _git(source, "rev-parse", "--show-toplevel")
    commit = dirty = None
    if top is not None and Path(top).resolve() == source:
        commit = _git(source, "rev-parse", "HEAD")
        status = _git(source, "status", "--porcelain")
        dirty = None if status is None else bool(status)
    versions = {}
    for package in _PACKAGES:
        try:
            versions[package] = metadata.version(package)
        except metadata.PackageNotFoundError:
            versions[package] = None
    return {"commit": commit, "dirty": dirty, "source": str(source), "versions": versions}


def read_provenance(run_dir: str | Path) -> list[dict[str, Any]]:
    """The segments of ``run_dir``'s ``provenance.json``, oldest first; ``[]`` if it has none."""
    path = Path(run_dir) / PROVENANCE_NAME
    if not path.is_file():
        return []
    return json.loads(path.read_text())["segments"]


def record_provenance(run_dir: str | Path, *, start_frame: int, resumed_from: str | Path | None = None,
                      source: str | Path | None = None) -> list[dict[str, Any]]:
    """Appends this start's segment to ``run_dir/provenance.json`` (atomically) and returns every segment.

    ``resumed_from``: the run directory this run resumes; its segments come first when it is another
    directory.

    Examples:
        >>> import tempfile
        >>> run = tempfile.mkdtemp()
        >>> _ = record_provenance(run, start_frame=0)
        >>> [segment["start_frame"] for segment in record_provenance(run, start_frame=500, resumed_from=run)]
        [0, 500]
    """
    run_dir = Path(run_dir)
    segments = read_provenance(run_dir)
    if resumed_from is not None and Path(resumed_from).resolve() != run_dir.resolve():
        segments = read_provenance(resumed_from)
    segment = {
        "start_frame": int(start_frame),
        **code_state(source),
        "host": socket.gethostname(),
        "started": datetime.now(timezone.utc).isoformat(timespec="seconds"),
    }
    segments = [*segments, segment]
    run_dir.mkdir(parents=True, exist_ok=True)
    path = run_dir / PROVENANCE_NAME
    temporary = path.with_suffix(".json.tmp")
    temporary.write_text(json.dumps({"segments": segments}, indent=2) + "\n")
    os.replace(temporary, path)
    return segments


def run_commit(segments: list[dict[str, Any]]) -> str | None:
    """The one commit every segment ran on a clean checkout, or ``None`` (unknown, dirty, or mixed code).

    Examples:
        >>> clean = {"commit": "abc", "dirty": False}
        >>> run_commit([clean, clean]), run_commit([clean, {"commit": "def", "dirty": False}])
        ('abc', None)
        >>> run_commit([{"commit": "abc", "dirty": True}]), run_commit([])
        (None, None)
    """
    commits = {segment.get("commit") for segment in segments}
    if len(commits) != 1 or None in commits or any(segment.get("dirty") is not False for segment in segments):
        return None
    return commits.pop()
