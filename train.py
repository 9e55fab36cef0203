"""Train an agent: ``python train.py env=membrane_target mbae.p=0.25``.

Every option is in ``conf/``; ``python train.py --help`` lists the groups and ``--cfg job`` prints the
composed config. Results land in the Hydra run directory (``outputs/<date>/<time>/``): CSV logs under
``logs/scalars/`` and the checkpoint ``checkpoints/last.pt``.
"""
from __future__ import annotations

import json
import signal
import sys

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from torchrl_mbae.pipeline.compose import CONFIG_DIR
from torchrl_mbae.pipeline.config import ConfigError, validate_config, validate_group_choices


@hydra.main(config_path=str(CONFIG_DIR), config_name="config", version_base=None)
def main(cfg: DictConfig) -> None:
    run_dir = HydraConfig.get().runtime.output_dir
    try:
        validate_config(cfg)
    except ConfigError as error:
        sys.exit(f"config error: {error}")
    # torch and torchrl load only once the config is known to be good, so a bad one fails fast
    from torchrl_mbae.pipeline.checkpoint import CheckpointError
    from torchrl_mbae.pipeline.guard import DivergenceError
    from torchrl_mbae.pipeline.trainer import train

    try:
        summary = train(cfg, run_dir)
    except (ConfigError, CheckpointError) as error:
        sys.exit(f"config error: {error}")
    except DivergenceError as error:
        sys.exit(str(error))
    print(json.dumps(summary, indent=2))
    if summary["interrupted"]:
        # a stopped run is not a finished one: schedulers and shells see the signal in the status
        print(f"stopped by {summary['stopped_by']} at frame {summary['frames']}; checkpoint {summary['checkpoint']}; "
              f"continue with resume={summary['run_dir']}", file=sys.stderr)
        sys.exit(128 + signal.Signals[summary["stopped_by"]].value)


if __name__ == "__main__":
    try:
        validate_group_choices(sys.argv[1:], CONFIG_DIR)
    except ConfigError as error:
        sys.exit(f"config error: {error}")
    main()
