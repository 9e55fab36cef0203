"""Train an agent from any directory: ``python -m torchrl_mbae.cli env=membrane_target mbae.p=0.25``.

The installed entry point ``torchrl-mbae-train`` and the repository's ``train.py`` run this. Every
option is in the config (``--cfg job`` prints it, ``--explain`` prints each value with the file it comes
from, ``--help`` lists the groups and keys); ``-m`` runs a sweep, which is resumable
(:mod:`torchrl_mbae.pipeline.multirun`, docs/guide.md).
"""
from __future__ import annotations

import time

# the summary's wall_seconds count from here: the imports, the config, the envs' setup and the training
_STARTED = time.perf_counter()

import argparse
import json
import signal
import sys
from pathlib import Path

import hydra
import yaml
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import DictConfig

from torchrl_mbae.pipeline.config import CONFIG_DIR, ConfigError, check_overrides, known_not_to_learn, validate_config

__all__ = ["main"]

@hydra.main(config_path=str(CONFIG_DIR), config_name="config", version_base=None)
def _train(cfg: DictConfig) -> None:
    from torchrl_mbae.pipeline.checkpoint import CheckpointError
    from torchrl_mbae.pipeline.guard import DivergenceError
    from torchrl_mbae.pipeline.multirun import continue_run, write_seed_overrides
    from torchrl_mbae.pipeline.trainer import WRITE_ERRNOS, OutputError, train

    run_dir = HydraConfig.get().runtime.output_dir
    multirun = HydraConfig.get().mode == RunMode.MULTIRUN
    warning = known_not_to_learn(cfg)
    if warning is not None:
        print(warning, file=sys.stderr)
    try:
        if multirun:
            # a job's directory may hold a damaged checkpoint: that is a one-line error too
            cfg = continue_run(cfg, run_dir)
            if cfg is None:
                print(json.dumps({"run_dir": run_dir, "skipped": "finished already"}))
                return
        if cfg.num_seeds > 1:
            # each seed's run folder names its overrides, once the config is known to be good
            validate_config(cfg)
            write_seed_overrides(run_dir, list(HydraConfig.get().overrides.task), seed=cfg.seed, num_seeds=cfg.num_seeds)
        summary = train(cfg, run_dir)
    except ConfigError as error:
        sys.exit(f"config error: {error}")
    except CheckpointError as error:
        sys.exit(f"checkpoint error: {error}")
    except (DivergenceError, OutputError) as error:
        sys.exit(str(error))
    except OSError as error:
        # a write before training (the run's provenance.json) on a full disk or into a read-only folder
        if error.errno not in WRITE_ERRNOS or error.filename is None:
            raise
        sys.exit(f"cannot write {error.filename}: {error.strerror}")
    summary["wall_seconds"] = time.perf_counter() - _STARTED
    # the run folder keeps the summary at full precision; the terminal gets it rounded
    try:
        (Path(run_dir) / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    except OSError as error:
        print(f"cannot write {error.filename}: {error.strerror}; the checkpoint {summary['checkpoint']} is complete",
              file=sys.stderr)
    print(json.dumps({key: round(value, 2) if isinstance(value, float) else value for key, value in summary.items()},
                     indent=2))
    if summary["interrupted"]:
        # a stopped run is not a finished one: shells and schedulers see the signal in the status, and a
        # sweep stops rather than start its next job; running it again resumes here
        print(
            f"stopped by {summary['stopped_by']} at frame {summary['frames']}; checkpoint {summary['checkpoint']}; "
            f"continue with resume={summary['run_dir']}",
            file=sys.stderr,
        )
        sys.exit(128 + signal.Signals[summary["stopped_by"]].value)


def _arguments() -> argparse.ArgumentParser:
    """Hydra's command line: its flags (as ``python train.py --hydra-help`` lists them) and the overrides."""
    parser = argparse.ArgumentParser(add_help=False)
    for flags in (("--help", "-h"), ("--hydra-help",), ("--version",), ("--resolve",), ("--run", "-r"),
                  ("--multirun", "-m"), ("--shell-completion", "-sc")):
        parser.add_argument(*flags, action="store_true")
    for flags in (("--cfg", "-c"), ("--package", "-p"), ("--config-path", "-cp"), ("--config-name", "-cn"),
                  ("--config-dir", "-cd"), ("--experimental-rerun",)):
        parser.add_argument(*flags)
    parser.add_argument("--info", "-i", nargs="?", const="all")
    # ours, not Hydra's: each value of the composed config with the file it comes from
    parser.add_argument("--explain", action="store_true")
    parser.add_argument("overrides", nargs="*")
    return parser


def _key(override: str) -> str:
    return override.split("=", 1)[0].lstrip("+~")


def with_saved_overrides(overrides: list[str]) -> list[str]:
    """``resume=<run dir>`` alone resumes that run: the overrides it was started with (its
    ``.hydra/overrides.yaml``) come first, and the command line's own, which win, after them.

    Examples:
        >>> import tempfile
        >>> run = Path(tempfile.mkdtemp())
        >>> (run / ".hydra").mkdir()
        >>> _ = (run / ".hydra" / "overrides.yaml").write_text("- env=membrane_target\\n- collector.total_frames=1000\\n")
        >>> with_saved_overrides([f"resume={run}", "collector.total_frames=2000"])[0]
        'env=membrane_target'
        >>> len(with_saved_overrides([f"resume={run}", "collector.total_frames=2000"]))
        3
    """
    resume = next((override.split("=", 1)[1] for override in overrides if _key(override) == "resume"), None)
    if not resume or resume == "null":
        return overrides
    run_dir = Path(resume).expanduser()
    saved_file = (run_dir if run_dir.is_dir() else run_dir.parent.parent) / ".hydra" / "overrides.yaml"
    if not saved_file.is_file():
        return overrides
    given = {_key(override) for override in overrides}
    # a resume of a resumed run continues the same run: its own resume and init_from do not carry over
    saved = [override for override in yaml.safe_load(saved_file.read_text()) or []
             if _key(override) not in given | {"resume", "resume_force", "init_from"}]
    return [*saved, *overrides]


def main() -> None:
    """Checks the config of every job the command line starts, then hands over to Hydra."""
    try:
        _main()
    except KeyboardInterrupt:
        # Ctrl-C before training installs its own handling (while importing, composing, building the envs)
        sys.stderr.write("interrupted before training started: nothing was written\n")
        sys.exit(130)


def _main() -> None:
    args, _ = _arguments().parse_known_args()
    if args.help:
        # every key with its type, default, allowed values and why; stored only when asked for, since a help
        # page this long makes every composition slower
        from torchrl_mbae.pipeline.config.help import HELP_NAME, register_help

        register_help(CONFIG_DIR)
        sys.argv.append(f"hydra/help={HELP_NAME}")
    if not (args.multirun or args.help or args.hydra_help or args.info or args.shell_completion):
        overrides = with_saved_overrides(args.overrides)
        if overrides != args.overrides:
            sys.argv = [sys.argv[0], *(arg for arg in sys.argv[1:] if arg not in args.overrides), *overrides]
            args.overrides = overrides
    if args.explain:
        from torchrl_mbae.pipeline.config.sources import explain_config

        try:
            print("\n".join(explain_config(args.overrides)))
        except ConfigError as error:
            sys.exit(f"config error: {error}")
        return
    if not (args.help or args.hydra_help or args.info or args.shell_completion):
        try:
            check_overrides(args.overrides, multirun=args.multirun)
        except ConfigError as error:
            sys.exit(f"config error: {error}")
    _train()


if __name__ == "__main__":
    main()
