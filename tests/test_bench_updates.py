"""The loss-step benchmark times every step the pipeline's agent trains, and refuses an unknown compile scope."""

import pytest

from benchmarks.bench_updates import run

SMALL = ["network.actor_hidden=[8]", "network.value_hidden=[8]", "world_model.hidden=[8]"]


def test_every_loss_step_of_the_mbae_agent_is_timed():
    result = run(overrides=["mbae=on", *SMALL], repeats=1, number=1)
    assert set(result["ms_per_step"]) == {"cacla", "world_model", "reward_model", "dyna"}
    assert all(value > 0 for value in result["ms_per_step"].values())
    # DYNA runs on every 5th update in the reference preset: a fifth of its step counts per update
    expected = sum(ms / result["every"][name] for name, ms in result["ms_per_step"].items())
    assert result["ms_per_agent_update"] == pytest.approx(expected)
    assert "compiled" not in result


def test_an_unknown_compile_scope_is_refused():
    with pytest.raises(ValueError, match=r"compile='graph'.*\('loss', 'step'\)"):
        run(overrides=SMALL, repeats=1, number=1, compile="graph")
