import json

import numpy as np
import pytest

from research.membrane_reward_sample import main, reward_sample

pytestmark = pytest.mark.research


def test_the_distance_weight_scales_the_distance_term_and_the_bounds_are_mean_plus_minus_two_std():
    plain = reward_sample(distance_weight=1.0, episodes=2, steps=32)
    heavy = reward_sample(distance_weight=178.2, episodes=2, steps=32)
    # the same seeded episodes: the heavy weight's distance term dominates, and costs far more per step
    assert plain["steps"] == heavy["steps"] == 64
    assert heavy["mean"] < 10 * plain["mean"] < 0
    assert heavy["std"] > 5 * plain["std"]
    for sample in (plain, heavy):
        np.testing.assert_allclose(sample["bounds"], [sample["mean"] - 2 * sample["std"],
                                                      sample["mean"] + 2 * sample["std"]])
    # seeded: the same call gives the same sample
    assert reward_sample(distance_weight=1.0, episodes=2, steps=32) == plain


def test_the_command_prints_one_row_a_weight_and_writes_the_json(tmp_path, capsys):
    out = tmp_path / "sample.json"
    samples = main(["--weights", "1.0", "2.0", "--episodes", "1", "--json", str(out)])
    rows = [line for line in capsys.readouterr().out.splitlines() if line.startswith("| ") and line[2].isdigit()]
    assert [row.split(" | ")[0] for row in rows] == ["| 1", "| 2"]
    assert json.loads(out.read_text()) == samples
