"""Train an agent: ``python train.py env=membrane_target mbae.p=0.25``.

Every option is in the config (``torchrl_mbae/pipeline/config/schema.py`` and ``conf/``); ``python train.py
--help`` lists the groups and ``--cfg job`` prints the composed config. Results land in the Hydra run
directory (``outputs/<date>/<time>/``): CSV logs under ``logs/scalars/`` and the checkpoint
``checkpoints/last.pt``. ``-m`` runs a sweep (docs/guide.md). The same as ``python -m
torchrl_mbae.cli`` and the installed ``torchrl-mbae-train``.
"""
from torchrl_mbae.cli import main

if __name__ == "__main__":
    main()
