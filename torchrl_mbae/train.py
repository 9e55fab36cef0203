"""Train an agent from any directory: ``python -m torchrl_mbae.train env=membrane_target mbae.p=0.25``.

The installed entry point ``torchrl-mbae-train`` and the repository's ``train.py`` run this. Every
option is in the config (``--cfg job`` prints it, ``--help`` lists the groups); ``-m`` runs a sweep,
which is resumable (:mod:`torchrl_mbae.pipeline.multirun`, docs/guide.md).
"""
from __future__ import annotations

import json
import signal
import sys

import hydra
from hydra._internal.utils import get_args_parser
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import DictConfig

from torchrl_mbae.pipeline.compose import CONFIG_DIR, check_overrides
from torchrl_mbae.pipeline.config import ConfigError

__all__ = ["main"]

@hydra.main(config_path=str(CONFIG_DIR), config_name="config", version_base=None)
def _train(cfg: DictConfig) -> None:
    from torchrl_mbae.pipeline.checkpoint import CheckpointError
    from torchrl_mbae.pipeline.guard import DivergenceError
    from torchrl_mbae.pipeline.multirun import continue_run
    from torchrl_mbae.pipeline.trainer import train

    run_dir = HydraConfig.get().runtime.output_dir
    multirun = HydraConfig.get().mode == RunMode.MULTIRUN
    if multirun:
        cfg = continue_run(cfg, run_dir)
        if cfg is None:
            print(json.dumps({"run_dir": run_dir, "skipped": "finished already"}))
            return
    try:
        summary = train(cfg, run_dir)
    except ConfigError as error:
        sys.exit(f"config error: {error}")
    except CheckpointError as error:
        sys.exit(f"checkpoint error: {error}")
    except DivergenceError as error:
        sys.exit(str(error))
    print(json.dumps(summary, indent=2))
    if summary["interrupted"]:
        # a stopped run is not a finished one: shells and schedulers see the signal in the status, and a
        # sweep stops rather than start its next job; running it again resumes here
        print(
            f"stopped by {summary['stopped_by']} at frame {summary['frames']}; checkpoint {summary['checkpoint']}; "
            f"continue with resume={summary['run_dir']}",
            file=sys.stderr,
        )
        sys.exit(128 + signal.Signals[summary["stopped_by"]].value)


def main() -> None:
    """Checks the config of every job the command line starts, then hands over to Hydra."""
    args = get_args_parser().parse_args()
    if not (args.help or args.hydra_help or args.info or args.shell_completion):
        try:
            check_overrides(args.overrides, multirun=args.multirun)
        except ConfigError as error:
            sys.exit(f"config error: {error}")
    _train()


if __name__ == "__main__":
    main()
