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


def test_the_breakdown_times_each_part_of_the_cacla_step_on_both_sides():
    parts = run(repeats=1, number=1, overrides=SMALL, breakdown=True)["cacla_breakdown_ms_cpu"]
    assert set(parts) == {"value", "td_target", "actor_mean", "diagnostics", "forward", "step", "rest_of_forward",
                          "backward_and_optimiser"}
    for side in ("pipeline", "plain"):
        named = sum(parts[part][side] for part in ("value", "td_target", "actor_mean", "diagnostics"))
        assert parts["rest_of_forward"][side] == pytest.approx(parts["forward"][side] - named)
        assert parts["backward_and_optimiser"][side] == pytest.approx(parts["step"][side] - parts["forward"][side])
