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
