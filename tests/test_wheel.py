"""The CI job for the package: build the wheel, install it non-editable, train from outside the clone."""
import json
import os
import shutil
import subprocess
import sys
import sysconfig
import venv
import zipfile
from pathlib import Path

import pytest

pytestmark = pytest.mark.integration

REPO = Path(__file__).resolve().parents[1]
# what a clone holds besides the sources
NOT_SOURCES = shutil.ignore_patterns(".git", ".venv", "build", "outputs", "multirun", "*.egg-info", "__pycache__",
                                     ".pytest_cache")


def run(*command, cwd: Path, env: dict | None = None) -> subprocess.CompletedProcess:
    result = subprocess.run([str(part) for part in command], cwd=cwd, env=env, capture_output=True, text=True,
                            timeout=600)
    assert result.returncode == 0, (command, result.stdout[-2000:], result.stderr[-3000:])
    return result


def test_the_installed_wheel_trains_from_any_directory(tmp_path):
    # a copy of the sources, so that the build leaves nothing in the clone (and no stale build/ gets in)
    source = tmp_path / "source"
    shutil.copytree(REPO, source, ignore=NOT_SOURCES)
    run(sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w", tmp_path / "dist", ".",
        cwd=source)
    (wheel,) = (tmp_path / "dist").glob("torchrl_mbae-*.whl")
    # the library and its analysis tools, without the studies of research/ or the benchmarks
    packages = {name.split("/")[0] for name in zipfile.ZipFile(wheel).namelist() if "/" in name}
    assert {"torchrl_mbae", "torchrl_mbae_envs"} <= packages and not packages & {"research", "benchmarks", "tests"}
    tools = {Path(name).stem for name in zipfile.ZipFile(wheel).namelist()
             if name.startswith("torchrl_mbae/experiments/")}
    assert tools == {"__init__", "batch_vs_separate", "plot_curves", "protocol", "report", "scalar_curves", "statistics",
                     "sweep"}

    # a fresh venv that sees this one's packages (torch, torchrl, ...) but not its editable install
    environment = tmp_path / "venv"
    venv.create(environment, with_pip=False)
    site_packages = Path(sysconfig.get_path("purelib", vars={"base": environment, "platbase": environment}))
    (site_packages / "test_env_packages.pth").write_text(sysconfig.get_path("purelib") + "\n")
    python = environment / "bin" / "python"
    run(sys.executable, "-m", "pip", "--python", python, "install", "--no-deps", "-q", wheel, cwd=tmp_path)

    work = tmp_path / "work"
    work.mkdir()
    env = {key: value for key, value in os.environ.items() if key != "PYTHONPATH"}
    located = run(python, "-c", "import torchrl_mbae, torchrl_mbae_envs; print(torchrl_mbae.__file__, "
                  "torchrl_mbae_envs.__file__)", cwd=work, env=env)
    assert all(path.startswith(str(site_packages)) for path in located.stdout.split()), located.stdout
    result = run(environment / "bin" / "torchrl-mbae-train", "+experiment=smoke", "hydra.run.dir=run", cwd=work, env=env)
    summary = json.loads(result.stdout[result.stdout.index("{"):])
    assert summary["frames"] == 400 and summary["run_dir"] == str(work / "run")
    assert (work / "run" / "logs" / "scalars" / "eval" / "reward.csv").read_text().count("\n") == 3
