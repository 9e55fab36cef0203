"""The training configs, installed as the package data ``torchrl_mbae.conf`` (see pyproject.toml)."""
