"""torchrl_mbae.pipeline.config imports nothing heavy: composing a config needs neither torch nor torchrl."""
import subprocess
import sys

_COMPOSE_DEFAULT = """
import sys
from torchrl_mbae.pipeline.config import compose_config
cfg = compose_config()
heavy = sorted(name for name in ("torch", "torchrl", "tensordict", "gymnasium", "mujoco") if name in sys.modules)
print(cfg.algo.name, heavy)
"""


def test_composing_the_default_config_imports_no_torch():
    result = subprocess.run([sys.executable, "-c", _COMPOSE_DEFAULT], capture_output=True, text=True, check=True)
    assert result.stdout.strip() == "cacla []"
