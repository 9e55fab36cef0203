"""experiments.protocol: the same search for every arm, the pick on tuning seeds, then held-out seeds."""
import json
import re

import numpy as np
import pytest
import yaml

from torchrl_mbae.experiments import protocol as protocol_module
from torchrl_mbae.experiments.protocol import Job, load_protocol, pending_jobs, select_settings

from conftest import short_run

TINY = short_run({"collector.total_frames": 1000, "eval.every_frames": 500})
PROTOCOL = {
    "name": "tiny",
    "common": TINY,
    "arms": {"cacla": ["mbae.enabled=false"]},
    "settings": {"defaults": ["preset=none"], "gamma08": ["preset=none", "algo.gamma=0.8"]},
    "tuning_seeds": [0],
    "heldout_seeds": [100],
    "last_k": 2,
}


def _write(folder, data):
    path = folder / "protocol.yaml"
    path.write_text(json.dumps(data))  # JSON is YAML
    return path


def _curve(path, finals):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("".join(f"{frame},{value}\n" for frame, value in zip((0, 500, 1000), finals)))


@pytest.mark.parametrize("change, message", [
    ({"heldout_seeds": [0]}, "heldout_seeds and tuning_seeds share [0]: held-out seeds must be fresh"),
    ({"arms": {"a/b": []}}, "arms name 'a/b': must be a non-empty name without '/'"),
    ({"seeds_per_run": 0}, "seeds_per_run=0: must be a positive integer"),
    ({"scalar": "return"}, "scalar='return': must be one of ['reward', 'reward_std', 'episode_length', 'terminated']"),
])
def test_a_bad_protocol_is_one_line(tmp_path, change, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        load_protocol(_write(tmp_path, {**PROTOCOL, **change}))
    data = {key: value for key, value in PROTOCOL.items() if key != "settings"}
    with pytest.raises(ValueError, match="no 'settings': a protocol names settings"):
        load_protocol(_write(tmp_path, data))


def test_the_pick_is_the_best_tuning_iqm_and_held_out_runs_wait_for_it(tmp_path):
    protocol = load_protocol(_write(tmp_path, {**PROTOCOL, "tuning_seeds": [0, 1]}))
    assert pending_jobs(protocol, tmp_path, {}) == [
        Job("cacla", "defaults", (0,), False), Job("cacla", "defaults", (1,), False),
        Job("cacla", "gamma08", (0,), False), Job("cacla", "gamma08", (1,), False)]
    for seed, (low, high) in enumerate([(-5.0, -3.0), (-7.0, -1.0)]):
        _curve(tmp_path / "tuning" / "defaults" / "curves" / f"cacla_seed{seed}.csv", [-9, low, low])
        _curve(tmp_path / "tuning" / "gamma08" / "curves" / f"cacla_seed{seed}.csv", [-9, high, high])
    selection = select_settings(protocol, tmp_path)
    assert selection["cacla"]["setting"] == "gamma08"
    assert selection["cacla"]["tuning_iqm"] == {"defaults": -6.0, "gamma08": -2.0}
    assert pending_jobs(protocol, tmp_path, selection) == [Job("cacla", "gamma08", (100,), True)]


def test_a_protocol_runs_lands_its_curves_with_their_provenance_and_skips_them_again(tmp_path, monkeypatch):
    out = tmp_path / "out"
    out.mkdir()
    path = _write(out, PROTOCOL)
    runs = tmp_path / "runs"
    assert protocol_module.main([str(path), "--runs", str(runs)]) == 0
    landed = sorted(p.relative_to(out).as_posix() for p in out.rglob("*.csv"))
    assert landed == ["heldout/curves/cacla_seed100.csv", "tuning/defaults/curves/cacla_seed0.csv",
                      "tuning/gamma08/curves/cacla_seed0.csv"]
    record = json.loads((out / "heldout" / "curves" / "cacla_seed100.provenance.json").read_text())
    assert record["segments"][0]["start_frame"] == 0 and "commit" in record["segments"][0]
    selection = json.loads((out / "selection.json").read_text())
    assert (runs / selection["cacla"]["setting"] / "cacla" / "seed_100").is_dir()
    # the held-out curve is the selected setting's run on seed 100
    copied = np.loadtxt(out / "heldout" / "curves" / "cacla_seed100.csv", delimiter=",")
    assert copied[-1, 0] == 1000
    # a second run finds nothing to do, and starts no job
    monkeypatch.setattr(protocol_module.subprocess, "run", lambda *a, **k: pytest.fail("a job started again"))
    assert protocol_module.main([str(path), "--runs", str(runs)]) == 0


def test_seed_batches_take_the_consecutive_seeds_not_landed(tmp_path):
    protocol = load_protocol(_write(tmp_path, {**PROTOCOL, "tuning_seeds": [0, 1, 2], "seeds_per_run": 2,
                                               "heldout_seeds": [100, 101, 102, 103, 104]}))
    _curve(tmp_path / "tuning" / "defaults" / "curves" / "cacla_seed1.csv", [-9, -5, -5])
    assert pending_jobs(protocol, tmp_path, {})[:3] == [
        Job("cacla", "defaults", (0,), False), Job("cacla", "defaults", (2,), False),
        Job("cacla", "gamma08", (0, 1), False)]
    selection = {"cacla": {"setting": "gamma08"}}
    assert pending_jobs(protocol, tmp_path, selection)[-3:] == [
        Job("cacla", "gamma08", (100, 101), True), Job("cacla", "gamma08", (102, 103), True),
        Job("cacla", "gamma08", (104,), True)]
    assert Job("cacla", "gamma08", (102, 103), True).run_dir(tmp_path) == tmp_path / "gamma08" / "cacla" / "seeds_102-103"


def test_a_protocol_of_seed_batches_lands_each_seed_as_a_run_of_its_own(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    path = _write(out, {**PROTOCOL, "settings": {"defaults": ["preset=none"]}, "tuning_seeds": [0, 1],
                        "heldout_seeds": [100, 101], "seeds_per_run": 2})
    runs = tmp_path / "runs"
    assert protocol_module.main([str(path), "--runs", str(runs)]) == 0
    landed = sorted(p.relative_to(out).as_posix() for p in out.rglob("*.csv"))
    assert landed == ["heldout/curves/cacla_seed100.csv", "heldout/curves/cacla_seed101.csv",
                      "tuning/defaults/curves/cacla_seed0.csv", "tuning/defaults/curves/cacla_seed1.csv"]
    batch = runs / "defaults" / "cacla" / "seeds_100-101"
    for offset, seed in enumerate((100, 101)):
        # each seed's curve and record are its own folder's in the batch, which trained both seeds
        assert (out / "heldout" / "curves" / f"cacla_seed{seed}.csv").read_bytes() == \
            (batch / f"seed_{offset}" / "logs" / "scalars" / "eval" / "reward.csv").read_bytes()
        record = json.loads((out / "heldout" / "curves" / f"cacla_seed{seed}.provenance.json").read_text())
        assert "commit" in record["segments"][0]
    # the batch's second seed reads as a run of seed 101 alone
    assert "seed=101" in yaml.safe_load((batch / "seed_1" / ".hydra" / "overrides.yaml").read_text())


def test_a_protocol_scored_by_another_eval_scalar_lands_that_curve(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    path = _write(out, {**PROTOCOL, "settings": {"defaults": ["preset=none"]}, "heldout_seeds": [],
                        "scalar": "episode_length"})
    runs = tmp_path / "runs"
    assert protocol_module.main([str(path), "--runs", str(runs)]) == 0
    landed = out / "tuning" / "defaults" / "curves" / "cacla_seed0.csv"
    logged = runs / "defaults" / "cacla" / "seed_0" / "logs" / "scalars" / "eval"
    assert landed.read_bytes() == (logged / "episode_length.csv").read_bytes() != (logged / "reward.csv").read_bytes()


def test_a_bad_arm_fails_in_one_line_before_any_run(tmp_path, capsys):
    arms = {"cacla": ["mbae.enabled=false"], "cacla_gamma2": ["mbae.enabled=false", "algo.gamma=2"]}
    path = _write(tmp_path, {**PROTOCOL, "arms": arms})
    assert protocol_module.main([str(path), "--runs", str(tmp_path / "runs")]) == 2
    assert capsys.readouterr().err.splitlines() == [
        "config error: arm cacla_gamma2 at setting defaults: algo.gamma=2.0 is invalid: must be a finite number in [0, 1]"]
    assert not (tmp_path / "runs").exists()
