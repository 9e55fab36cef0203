"""The results report: three arms from held-out curves, refusals of unrecorded code, the marked blocks."""
import json
import re

import numpy as np
import pytest

from torchrl_mbae.experiments import report

COMMIT = "a" * 40
FRAMES = np.arange(0, 3001, 500)
# the arms' final levels: MBAE far above the models-only arm, which equals CACLA
LEVELS = {"cacla": 0.0, "cacla_models": 0.0, "cacla_mbae": 50.0}

PROTOCOL = """name: toy
arms:
  cacla: [mbae.enabled=false]
  cacla_models: [mbae.enabled=true, mbae.p=0]
  cacla_mbae: [mbae.enabled=true]
settings:
  first: []
  second: [algo.gamma=0.8]
tuning_seeds: [0, 1, 2]
heldout_seeds: [100, 101, 102, 103, 104, 105]
last_k: 2
early_up_to: 1000
"""
DOCUMENT = """# Results
<!-- report:summary -->
<!-- /report:summary -->
hand-written text stays
<!-- report:toy -->
<!-- /report:toy -->
"""


def _write_run(curves, arm, seed, level, *, commit=COMMIT, dirty=False, record=True):
    curves.mkdir(parents=True, exist_ok=True)
    returns = level * FRAMES / FRAMES[-1] + np.random.default_rng(seed).normal(0.0, 1.0, FRAMES.size)
    (curves / f"{arm}_seed{seed}.csv").write_text("".join(f"{f},{r}\n" for f, r in zip(FRAMES, returns)))
    record_path = curves / f"{arm}_seed{seed}.provenance.json"
    record_path.unlink(missing_ok=True)
    if record:
        segment = {"start_frame": 0, "commit": commit, "dirty": dirty}
        record_path.write_text(json.dumps({"segments": [segment]}))


@pytest.fixture
def toy(tmp_path):
    """A report file, its document, and a protocol folder with every tuning and held-out run landed."""
    out = tmp_path / "results" / "toy_protocol"
    out.mkdir(parents=True)
    (out / "protocol.yaml").write_text(PROTOCOL)
    for arm, level in LEVELS.items():
        for setting, shift in (("first", 0.0), ("second", -5.0)):
            for seed in (0, 1, 2):
                _write_run(out / "tuning" / setting / "curves", arm, seed, level + shift)
        for seed in range(100, 106):
            _write_run(out / "heldout" / "curves", arm, seed, level)
    (out / "selection.json").write_text(json.dumps({arm: {"setting": "first"} for arm in LEVELS}))
    (tmp_path / "results.md").write_text(DOCUMENT)
    report_file = tmp_path / "results" / "report.yaml"
    (tmp_path / "README.md").write_text("# Toy\n<!-- report:headline -->\n<!-- /report:headline -->\n")
    report_file.write_text(f"document: ../results.md\nheadline: ../README.md\nsections:\n  toy:\n    title: Toy\n"
                           f"    protocol: toy_protocol/protocol.yaml\n    commit: {COMMIT[:12]}\n"
                           f"    reference_frames: 6000\n    random_return: -100.0\n")
    return report_file


def test_the_report_gives_three_arms_and_symmetric_verdicts(toy):
    assert report.main([str(toy), "--reps", "500"]) == 0
    text = (toy.parent.parent / "results.md").read_text()
    assert "hand-written text stays" in text
    summary = json.loads((toy.parent / "toy_protocol" / "report.json").read_text())
    verdicts = {c["name"]: c["final_verdict"] for c in summary["comparisons"]}
    assert verdicts["the nudge"] == "holds" and verdicts["the whole method"] == "holds"
    assert verdicts["the models and DYNA"].startswith("inconclusive")
    # the summary row: the budget as a share of the reference's, and both headline verdicts
    row = next(line for line in text.splitlines() if line.startswith("| [Toy]"))
    assert "3k (50% of the reference's)" in row and row.count("**holds**") == 2
    assert (toy.parent / "toy_protocol" / "learning_curves.png").is_file()
    readme = (toy.parent.parent / "README.md").read_text()
    assert "- Toy (3k (50% of the reference's), 6 held-out seeds, each arm at its own tuned setting): the nudge **holds**" in readme
    # the search table marks each arm's pick
    assert "| `second` | `algo.gamma=0.8` |" in text and "**" in text.split("| `first` |")[1].splitlines()[0]


@pytest.mark.parametrize("change, message", [
    ({"commit": "b" * 40}, "ran bbbbbbbbbbbb, the section states aaaaaaaaaaaa: it is not reported"),
    ({"dirty": True}, "names no single commit on a clean tree: it is not reported"),
    ({"record": False}, "the code it ran is unknown, so it is not reported"),
])
def test_a_run_of_unrecorded_or_other_code_is_refused(toy, capsys, change, message):
    _write_run(toy.parent / "toy_protocol" / "heldout" / "curves", "cacla", 103, 0.0, **change)
    document = toy.parent.parent / "results.md"
    assert report.main([str(toy), "--reps", "200"]) == 1
    error = capsys.readouterr().err
    assert error.startswith("report: ") and "cacla_seed103.csv" in error and message in error
    assert len(error.strip().splitlines()) == 1
    # nothing was rewritten
    assert document.read_text() == DOCUMENT


def test_missing_held_out_seeds_are_reported_as_running(toy):
    (toy.parent / "toy_protocol" / "heldout" / "curves" / "cacla_mbae_seed105.csv").unlink()
    assert report.main([str(toy), "--reps", "200"]) == 0
    text = (toy.parent.parent / "results.md").read_text()
    assert "running: held-out seeds landed cacla 6, cacla_models 6, cacla_mbae 5 of 6" in text
    assert "No held-out statistic is reported until every arm has every seed" in text
    assert "holds" not in text
    assert "- Toy: the three-arm comparison is still running (5 of 6 held-out seeds landed in every arm)." in (
        toy.parent.parent / "README.md").read_text()


def test_a_document_without_the_block_is_one_line(toy, capsys):
    (toy.parent.parent / "results.md").write_text("# Results\n")
    assert report.main([str(toy), "--reps", "200"]) == 1
    assert capsys.readouterr().err.strip() == "report: no block <!-- report:toy --> ... <!-- /report:toy --> in the document"


def test_a_section_not_run_yet_shows_its_search_and_command(toy):
    toy.write_text(toy.read_text().replace(f"commit: {COMMIT[:12]}", "commit: null"))
    assert report.main([str(toy), "--reps", "200"]) == 0
    text = (toy.parent.parent / "results.md").read_text()
    assert "| [Toy](#toy) | not run yet under the protocol |" in text
    assert "`second` (`algo.gamma=0.8`)" in text
    assert "python -m torchrl_mbae.experiments.protocol docs/results/toy_protocol/protocol.yaml" in text


def test_a_protocol_of_seed_batches_says_so(toy):
    protocol = toy.parent / "toy_protocol" / "protocol.yaml"
    text = (toy.parent.parent / "results.md")
    assert report.main([str(toy), "--reps", "200"]) == 0
    assert "train as one process" not in text.read_text()
    protocol.write_text(protocol.read_text() + "seeds_per_run: 10\n")
    assert report.main([str(toy), "--reps", "200"]) == 0
    assert "Each arm's consecutive seeds train as one process of at most 10 (`num_seeds`" in text.read_text()


def test_unchanged_curves_reuse_the_statistics_and_a_changed_curve_recomputes_them(toy, monkeypatch):
    assert report.main([str(toy), "--reps", "200"]) == 0
    saved = toy.parent / "toy_protocol" / "report.json"
    first = json.loads(saved.read_text())
    computed = []
    section_report = report.section_report
    monkeypatch.setattr(report, "section_report", lambda *a, **k: computed.append(1) or section_report(*a, **k))
    assert report.main([str(toy), "--reps", "200"]) == 0
    assert computed == [] and json.loads(saved.read_text()) == first
    # a lower MBAE run: the statistics are computed again, with its score
    _write_run(toy.parent / "toy_protocol" / "heldout" / "curves", "cacla_mbae", 103, -40.0)
    assert report.main([str(toy), "--reps", "200"]) == 0
    second = json.loads(saved.read_text())
    assert computed == [1] and second["inputs"] != first["inputs"]
    assert min(second["arms"]["cacla_mbae"]["final_scores"]) < min(first["arms"]["cacla_mbae"]["final_scores"]) - 50
    # other bootstrap replications are other statistics too
    assert report.main([str(toy), "--reps", "300"]) == 0
    assert computed == [1, 1]


SCREEN = """name: toy_screen
common: [collector.total_frames=3000]
arms:
  cacla: [mbae.enabled=false]
  cacla_mbae: [mbae.enabled=true]
  cacla_mbae_fixed: [mbae.enabled=true, mbae.max_step=1.0]
settings:
  only: []
tuning_seeds: [0, 1, 2, 3, 4]
heldout_seeds: []
early_up_to: 1000
seeds_per_run: 5
"""


@pytest.fixture
def screen(toy):
    """The toy report with a screen beside its section: the fixed variant far above both baselines."""
    out = toy.parent / "toy_screen"
    out.mkdir()
    (out / "protocol.yaml").write_text(SCREEN)
    for arm, level in {"cacla": 0.0, "cacla_mbae": -50.0, "cacla_mbae_fixed": 50.0}.items():
        for seed in range(5):
            _write_run(out / "tuning" / "only" / "curves", arm, seed, level)
    toy.write_text(toy.read_text() + f"screens:\n  toy_screen:\n    title: Toy screen\n"
                   f"    protocol: toy_screen/protocol.yaml\n    commit: {COMMIT[:12]}\n"
                   f"    baselines: [cacla, cacla_mbae]\n")
    document = toy.parent.parent / "results.md"
    document.write_text(document.read_text() + "<!-- report:toy_screen -->\n<!-- /report:toy_screen -->\n")
    return toy


def test_a_screen_gives_each_variant_against_each_baseline(screen):
    assert report.main([str(screen), "--reps", "500"]) == 0
    text = (screen.parent.parent / "results.md").read_text()
    rows = {line.split(" | ")[0]: line for line in text.splitlines() if line.startswith("| `")}
    fixed, mbae = rows["| `cacla_mbae_fixed`"], rows["| `cacla_mbae`"]
    assert "`mbae.enabled=true` `mbae.max_step=1.0`" in fixed and fixed.count("**holds**") == 2
    # the same rule, the other way: plain MBAE ends below CACLA; against itself there is no comparison
    assert "**does not hold (the other way)**" in mbae and mbae.endswith("| — |")
    assert "on seeds 0, 1, 2, 3, 4" in text and "train as one process of at most 5" in text
    assert (screen.parent / "toy_screen" / "learning_curves.png").is_file()
    summary = json.loads((screen.parent / "toy_screen" / "report.json").read_text())
    assert len(summary["comparisons"]) == 4 and summary["frames"] == 3000


def test_a_screen_still_running_shows_what_landed(screen):
    (screen.parent / "toy_screen" / "tuning" / "only" / "curves" / "cacla_mbae_fixed_seed4.csv").unlink()
    assert report.main([str(screen), "--reps", "200"]) == 0
    text = (screen.parent.parent / "results.md").read_text()
    assert "running (seeds landed: [0, 1, 2, 3])" in text
    summary = json.loads((screen.parent / "toy_screen" / "report.json").read_text())
    assert [(c["arm"], c["baseline"]) for c in summary["comparisons"]] == [("cacla_mbae", "cacla"), ("cacla", "cacla_mbae")]


@pytest.mark.parametrize("change, message", [
    ("heldout_seeds: [100]", "a screen's protocol has one setting and no held-out seeds"),
    ("baselines: [cacla, td3]", "baselines ['td3'] are not arms of the screen"),
    ("early_up_to: null", "no early_up_to: the learning-speed score needs its frame"),
])
def test_a_screen_that_is_not_one_is_refused_in_one_line(screen, capsys, change, message):
    protocol = screen.parent / "toy_screen" / "protocol.yaml"
    if not change.startswith("baselines"):
        key = change.split(":")[0]
        protocol.write_text("\n".join(change if line.startswith(key) else line
                                      for line in protocol.read_text().splitlines()) + "\n")
    else:
        screen.write_text(screen.read_text().replace("baselines: [cacla, cacla_mbae]", change))
    assert report.main([str(screen), "--reps", "200"]) == 1
    error = capsys.readouterr().err.strip()
    assert error.startswith("report: ") and message in error and len(error.splitlines()) == 1


def test_a_screen_of_shares_gives_its_scores_two_digits(screen):
    protocol = screen.parent / "toy_screen" / "protocol.yaml"
    for scalar, digits in (("reward", 1), ("terminated", 2)):
        protocol.write_text(SCREEN + f"scalar: {scalar}\n")
        assert report.main([str(screen), "--reps", "200"]) == 0
        text = (screen.parent.parent / "results.md").read_text()
        block = text[text.index("<!-- report:toy_screen -->"):]
        row = next(line for line in block.splitlines() if line.startswith("| `cacla` |"))
        final_iqm = row.split(" | ")[2]
        assert re.fullmatch(rf"-?\d+\.\d{{{digits}}} \[-?\d+\.\d{{{digits}}}, -?\d+\.\d{{{digits}}}\]", final_iqm), row
