"""The documentation's code runs as written."""
import importlib.util
from pathlib import Path

EXAMPLES = Path(__file__).resolve().parents[1] / "docs" / "examples"


def load(name: str):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_custom_pipeline_example_trains():
    before, after = load("custom_pipeline").main(total_frames=1_600)
    # a few hundred updates already move the policy away from its untrained return
    assert after > before


def test_td3_mbae_example_trains():
    result = load("td3_mbae").main(total_frames=960, updates_per_batch=40)
    # MBAE sets about p = 25 % of the actions collected after the random warm-up batch
    assert 0.15 < result["mbae_fraction"] < 0.35
    # the critic fits its TD3 targets: its loss over the last 20 updates is well below the first 20's
    losses = result["critic_losses"]
    assert len(losses) == 120 and sum(losses[-20:]) < 0.5 * sum(losses[:20])
