"""The resolvers ``conf/config.yaml`` uses: ``min`` (``eval.num_envs``) and ``job_dir`` (a sweep job's folder)."""
from __future__ import annotations

import hashlib
import re

from omegaconf import OmegaConf

__all__ = ["job_dir_name", "register_resolvers"]

_UNSAFE = re.compile(r"[^A-Za-z0-9._-]+")
# longer job folder names are cut and end in a hash of the whole
_MAX_NAME = 80


def job_dir_name(override_dirname: str) -> str:
    """A sweep job's folder name from its overrides: file-system safe (letters, digits, ``.``, ``_``, ``-``),
    deterministic, so that running the sweep again finds each job's folder, and at most 80 characters.

    Each ``key=value`` becomes ``key-value``, and they are joined by ``__``; a longer name is cut and ends in
    a hash of the overrides. The job's ``.hydra/overrides.yaml`` keeps them as given.

    Examples:
        >>> job_dir_name("mbae.enabled=False,seed=1")
        'mbae.enabled-False__seed-1'
        >>> job_dir_name("+experiment=smoke,env.kwargs={a: 1}")
        'experiment-smoke__env.kwargs-a-1-'
        >>> len(job_dir_name(",".join(f"key{i}=value{i}" for i in range(20))))
        80
    """
    if not override_dirname:
        return "default"
    name = "__".join(re.sub("-+", "-", _UNSAFE.sub("-", item.replace("=", "-", 1))).lstrip("-")
                     for item in override_dirname.split(","))
    if len(name) <= _MAX_NAME:
        return name
    digest = hashlib.sha256(override_dirname.encode()).hexdigest()[:10]
    return f"{name[: _MAX_NAME - len(digest) - 1]}-{digest}"


def register_resolvers() -> None:
    """Registers ``min`` (``eval.num_envs: ${min:${eval.episodes},50}``) and ``job_dir`` (``hydra.sweep.subdir``)."""
    for name, resolver in (("min", lambda *values: min(values)), ("job_dir", job_dir_name)):
        if not OmegaConf.has_resolver(name):
            OmegaConf.register_new_resolver(name, resolver)
