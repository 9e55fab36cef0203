import json

import pytest

from research.filter_rates import ROW_KINDS, STATISTICS, filter_rates, main

pytestmark = pytest.mark.research


def _write_run(run_dir, values_by_kind, *, early=5.0):
    scalars = run_dir / "logs" / "scalars" / "cacla"
    scalars.mkdir(parents=True)
    for name in STATISTICS:
        for kind in ROW_KINDS:
            rows = [f"0,{early}", *(f"{1000 * (i + 1)},{v}" for i, v in enumerate(values_by_kind[kind]))]
            (scalars / f"{name}_{kind}.csv").write_text("\n".join(rows) + "\n")
    return run_dir


def test_rates_average_the_updates_after_the_start_and_summarise_over_runs(tmp_path):
    first = _write_run(tmp_path / "a", {"mbae": [0.6, 0.8], "gaussian": [0.5, 0.5], "greedy": [0.2, float("nan")]})
    second = _write_run(tmp_path / "b", {"mbae": [0.4, 0.4], "gaussian": [0.3, 0.5], "greedy": [0.1, 0.1]})
    result = filter_rates([first, second], from_frames=1000)
    rates = result["summary"]["positive_td_fraction"]
    # the early value (5.0) is left out, a non-finite one is skipped
    assert rates["mbae"] == pytest.approx({"mean": 0.55, "min": 0.4, "max": 0.7})
    assert rates["greedy"] == pytest.approx({"mean": 0.15, "min": 0.1, "max": 0.2})
    assert filter_rates([first], from_frames=0)["runs"][str(first)]["td_error_mean"]["gaussian"] == pytest.approx(2.0)
    out = tmp_path / "rates.json"
    main([str(first), str(second), "--from-frames", "1000", "--json", str(out)])
    assert json.loads(out.read_text())["summary"] == result["summary"]


def test_a_run_without_mbae_rows_names_the_missing_log(tmp_path):
    run = tmp_path / "cacla_only"
    (run / "logs" / "scalars" / "cacla").mkdir(parents=True)
    with pytest.raises(FileNotFoundError, match="positive_td_fraction_mbae.csv does not exist"):
        filter_rates([run])


def test_no_value_after_the_start_is_an_error(tmp_path):
    run = _write_run(tmp_path / "a", {kind: [0.5] for kind in ROW_KINDS})
    with pytest.raises(ValueError, match="no finite value at or after frame 5000"):
        filter_rates([run], from_frames=5000)
