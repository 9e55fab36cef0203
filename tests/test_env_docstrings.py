"""The docstring examples of ``torchrl_mbae_envs``, run under the package's installed name.

pytest's ``--doctest-modules`` would import ``envs/`` under its folder name (``envs.…``), a second
copy of every module whose exception names then differ from the documented ones.
"""
from __future__ import annotations

import doctest
import importlib
import pkgutil

import pytest

import torchrl_mbae_envs

MODULES = sorted(
    info.name for info in pkgutil.walk_packages(torchrl_mbae_envs.__path__, prefix="torchrl_mbae_envs.")
)


@pytest.mark.parametrize("module_name", MODULES)
def test_docstring_examples_run(module_name: str) -> None:
    module = importlib.import_module(module_name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE, verbose=False)
    assert result.failed == 0, f"{result.failed} of {result.attempted} docstring examples failed in {module_name}"


def test_every_env_module_is_collected() -> None:
    assert {"torchrl_mbae_envs.particle", "torchrl_mbae_envs.membrane.camera"} <= set(MODULES)
