"""The floor benchmark times each of the agent's loss steps beside a plain-torch version of it."""
import pytest

from benchmarks.bench_floor import run

SMALL = ["network.actor_hidden=[8]", "network.value_hidden=[8]", "world_model.hidden=[8]",
         "world_model.discriminator_hidden=[8]", "world_model.reward_hidden=[8]"]


def test_every_loss_step_has_a_plain_version_timed_beside_it():
    result = run(repeats=1, number=1, overrides=SMALL)
    assert set(result["ms_per_step"]) == {"cacla", "world_model", "reward_model", "dyna"}
    for name, sides in result["ms_per_step"].items():
        assert sides["pipeline"]["wall"] > 0 and sides["plain"]["wall"] > 0, name
        assert result["ratio"][name]["wall"] == pytest.approx(sides["pipeline"]["wall"] / sides["plain"]["wall"])
