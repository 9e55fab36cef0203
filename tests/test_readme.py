"""The README's two commands are the ones the project runs."""
import re
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def readme_commands() -> list[str]:
    blocks = re.findall(r"```bash\n(.*?)```", (REPO / "README.md").read_text(), flags=re.S)
    return [block.strip() for block in blocks]


def test_ci_runs_exactly_the_readme_test_command():
    test_command = next(command for command in readme_commands() if "pytest" in command)
    ci_lines = [line for line in (REPO / ".ci" / "run").read_text().splitlines()
                if line.strip() and not line.startswith(("#", "set ", "cd "))]
    assert ci_lines == [test_command]


def test_readme_train_command_sets_up_and_runs_train_py():
    train_command = readme_commands()[0]
    assert train_command.startswith("python3 -m venv .venv && .venv/bin/pip install -e .")
    assert train_command.endswith(".venv/bin/python train.py")
