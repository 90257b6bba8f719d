"""The README's quick start is what CI runs: its two commands stand in .ci/run to the letter, in
the README's order, so a change to one that breaks the other is caught here first."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def quick_start_commands() -> list[str]:
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    section = readme.split("## Quick start", 1)[1].split("\n## ", 1)[0]
    return [block.strip() for block in re.findall(r"```bash\n(.*?)```", section, flags=re.S)]


def test_the_quick_start_is_an_install_and_solve_then_a_test_install_and_the_tests():
    first, second = quick_start_commands()
    assert first.startswith("python3 -m pip install .") and "navopt solve" in first
    assert "[test" in second and second.endswith("python3 -m pytest")


def test_ci_runs_the_two_quick_start_commands_in_order_in_one_venv():
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8").splitlines()
    first, second = quick_start_commands()
    assert ci.index(first) < ci.index(second)
    venv = next(i for i, line in enumerate(ci) if line.startswith("source "))
    assert venv < ci.index(first)
