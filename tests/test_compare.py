"""python -m torchrl_mbae.compare: runs grouped by what differs, against a committed baseline, short runs too."""
import pytest

from torchrl_mbae import compare
from torchrl_mbae.experiments.statistics import MULTIRUN_CURVE


def write_run(run_dir, overrides, rows):
    (run_dir / ".hydra").mkdir(parents=True)
    (run_dir / ".hydra" / "overrides.yaml").write_text("".join(f"- {override}\n" for override in overrides))
    (run_dir / MULTIRUN_CURVE).parent.mkdir(parents=True)
    (run_dir / MULTIRUN_CURVE).write_text("".join(f"{frame},{value}\n" for frame, value in rows))


@pytest.fixture
def sweep(tmp_path):
    # a multirun of two arms by three seeds, two evaluations each; every job has the same eval override
    for arm, level in (("true", -10.0), ("false", -50.0)):
        for seed in range(3):
            write_run(tmp_path / "sweep" / f"mbae.enabled-{arm}__seed-{seed}",
                      ["+experiment=smoke", f"mbae.enabled={arm}", f"seed={seed}", "eval.episodes=4"],
                      [(0, -100.0), (200, level + seed)])
    return tmp_path / "sweep"


def test_a_sweep_is_grouped_by_what_differs_and_compared_with_two_evaluations(sweep, capsys):
    assert compare.main([str(sweep), "--baseline", "mbae.enabled=false", "--reps", "200"]) == 0
    table = capsys.readouterr().out
    row = next(line for line in table.splitlines() if line.startswith("| mbae.enabled=true |"))
    # final score over the 2 evaluations there are; every true run ends above every false one
    assert "(last 2 evals)" in table and "1.00 [1.00, 1.00] | holds |" in row


def test_runs_are_compared_against_a_committed_curves_folder(sweep, tmp_path, capsys):
    published = tmp_path / "published" / "curves"
    published.mkdir(parents=True)
    for seed in range(3):
        (published / f"cacla_seed{seed}.csv").write_text(f"0,-100.0\n200,{-30.0 + seed}\n")
    assert compare.main([str(sweep), "--against", str(published), "--baseline", "curves/cacla", "--reps", "200",
                         "--plot", str(tmp_path / "compare.png")]) == 0
    table = capsys.readouterr().out
    assert "| curves/cacla | 3 |" in table and "| mbae.enabled=false | 3 |" in table
    assert (tmp_path / "compare.png").is_file()


def test_an_unknown_baseline_or_section_is_one_line(sweep, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert compare.main([str(sweep), "--against", "particle10d"]) == 1
    assert capsys.readouterr().err.strip() == ("compare: --against 'particle10d': not a curves folder, nor a section "
                                               "of the results report (none: no docs/results/report.yaml here)")
    assert compare.main([str(sweep), "--baseline", "nope"]) == 1
    assert capsys.readouterr().err.startswith("compare: --baseline 'nope' is not among the arms: ")
