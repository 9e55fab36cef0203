"""docs/results/protocol_queue.sh refuses what it cannot run in one line, before it makes any checkout."""
from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "docs" / "results" / "protocol_queue.sh"

REPORT = """sections:
  ready:
    protocol: ready_protocol/protocol.yaml
    commit: null
"""


@pytest.fixture
def results(tmp_path: Path) -> Path:
    """A repository whose docs/results holds a report.yaml and one protocol whose commit is not set."""
    subprocess.run(["git", "init", "-q", str(tmp_path)], check=True)
    results = tmp_path / "docs" / "results"
    (results / "ready_protocol").mkdir(parents=True)
    (results / "ready_protocol" / "protocol.yaml").write_text("name: ready\n")
    (results / "report.yaml").write_text(REPORT)
    return results


def run_queue(results: Path, dir_: Path, *folders: str, **env_vars: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "RESULTS": str(results), "DIR": str(dir_), **env_vars}
    return subprocess.run(["bash", str(SCRIPT), *folders], env=env, capture_output=True, text=True, timeout=60)


def test_a_protocol_whose_commit_is_null_is_refused(results: Path, tmp_path: Path) -> None:
    done = run_queue(results, tmp_path / "sweeps", "ready_protocol")
    assert done.returncode == 2
    assert done.stderr.strip() == ("protocol_queue: ready_protocol has commit null in report.yaml; "
                                   "set the commit it is to run from")
    assert not any((tmp_path / "sweeps" / "checkouts").iterdir())


def test_a_folder_without_a_protocol_is_refused(results: Path, tmp_path: Path) -> None:
    done = run_queue(results, tmp_path / "sweeps", "missing_protocol")
    assert done.returncode == 2
    assert done.stderr.strip() == f"protocol_queue: no {results}/missing_protocol/protocol.yaml"


def test_a_protocol_no_section_names_is_refused(results: Path, tmp_path: Path) -> None:
    (results / "orphan").mkdir()
    (results / "orphan" / "protocol.yaml").write_text("name: orphan\n")
    done = run_queue(results, tmp_path / "sweeps", "orphan")
    assert done.returncode == 2
    assert done.stderr.strip() == "protocol_queue: report.yaml names no section with protocol orphan/protocol.yaml"


def test_a_refusal_stops_the_queue_before_the_protocols_after_it(results: Path, tmp_path: Path) -> None:
    done = run_queue(results, tmp_path / "sweeps", "missing_protocol", "ready_protocol")
    assert done.returncode == 2
    assert "missing_protocol" in done.stderr and "ready_protocol" not in done.stderr


@pytest.mark.parametrize("jobs", ["0", "two", "-1"])
def test_a_bad_jobs_count_is_refused_before_any_checkout(results: Path, tmp_path: Path, jobs: str) -> None:
    done = run_queue(results, tmp_path / "sweeps", "ready_protocol", JOBS=jobs)
    assert done.returncode == 2
    assert done.stderr.strip() == f"protocol_queue: JOBS={jobs}: must be a positive integer (runs at a time)"
    assert not (tmp_path / "sweeps").exists()


def run_checkout_of(repo: Path, dir_: Path, commit: str) -> subprocess.CompletedProcess:
    return subprocess.run(["bash", "-c", f"source {SCRIPT.with_name('checkout_of.sh')}; checkout_of {repo} {dir_} {commit}"],
                          capture_output=True, text=True, timeout=60)


def test_a_checkout_with_its_venv_is_reused_as_it_is(tmp_path: Path) -> None:
    code = tmp_path / "sweeps" / "checkouts" / "abc123"
    (code / ".venv" / "bin").mkdir(parents=True)
    (code / ".venv" / "bin" / "python").write_text("#!/bin/sh\n")
    (code / ".venv" / "bin" / "python").chmod(0o755)
    # the repository argument is no repository: reusing the checkout must not touch git or pip
    done = run_checkout_of(tmp_path / "no_repo", tmp_path / "sweeps", "abc123")
    assert done.returncode == 0 and done.stdout.strip() == str(code)
    assert not (tmp_path / "sweeps" / "logs" / "venv_abc123.log").exists()


def test_a_missing_checkout_of_a_bad_commit_fails_without_a_path(tmp_path: Path) -> None:
    subprocess.run(["git", "init", "-q", str(tmp_path / "repo")], check=True)
    done = run_checkout_of(tmp_path / "repo", tmp_path / "sweeps", "0000000")
    assert done.returncode != 0 and done.stdout == ""
    assert not (tmp_path / "sweeps" / "checkouts" / "0000000").exists()
