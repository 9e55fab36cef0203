"""provenance.json: the commit a run ran, dirty or clean, across resumes."""
import subprocess

from torchrl_mbae.pipeline.config import compose_config
from torchrl_mbae.pipeline.provenance import code_state, read_provenance, record_provenance, run_commit
from torchrl_mbae.pipeline.trainer import Trainer

from conftest import REPO, short_run


def _git(repo, *args):
    subprocess.run(["git", "-C", str(repo), "-c", "user.name=t", "-c", "user.email=t@t", *args], check=True,
                   capture_output=True)


def test_code_state_tells_a_clean_checkout_from_a_dirty_one(tmp_path):
    _git(tmp_path, "init", "-q")
    (tmp_path / "module.py").write_text("x = 1\n")
    _git(tmp_path, "add", "module.py")
    _git(tmp_path, "commit", "-q", "-m", "one")
    head = subprocess.run(["git", "-C", str(tmp_path), "rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip()
    clean = code_state(tmp_path)
    assert (clean["commit"], clean["dirty"]) == (head, False)
    (tmp_path / "module.py").write_text("x = 2\n")
    assert code_state(tmp_path)["dirty"] is True
    # a folder inside a checkout is not the checkout: its code is not known by that commit
    (tmp_path / "inner").mkdir()
    assert code_state(tmp_path / "inner")["commit"] is None


def test_a_run_records_each_start_and_a_resume_elsewhere_keeps_the_history(tmp_path):
    first = tmp_path / "first"
    Trainer(compose_config(short_run({"collector.total_frames": 1000})), first).train()
    segments = read_provenance(first)
    assert [segment["start_frame"] for segment in segments] == [0]
    head = subprocess.run(["git", "-C", str(REPO), "rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip()
    assert segments[0]["commit"] == head and segments[0]["versions"]["torchrl"]
    resumed = tmp_path / "resumed"
    Trainer(compose_config(short_run({"resume": str(first)})), resumed).train()
    assert [segment["start_frame"] for segment in read_provenance(resumed)] == [0, 1000]
    # the resumed-from run's own record is left as it was
    assert len(read_provenance(first)) == 1


def test_run_commit_refuses_mixed_code(tmp_path):
    record_provenance(tmp_path, start_frame=0, source=tmp_path)
    # tmp_path is no checkout: the commit is unknown
    assert run_commit(read_provenance(tmp_path)) is None
