"""The CLI's error line is one line whatever the message holds: a scenario path with a newline
or an ANSI escape is printed escaped."""

import shutil
import subprocess
from pathlib import Path

from typer.testing import CliRunner

from navopt.cli import app

ENV2 = str(Path(__file__).resolve().parents[1] / "scenarios" / "env2.json")


def test_an_error_naming_a_path_with_control_characters_stays_one_line(tmp_path):
    hostile = tmp_path / "evil\n\x1b[31mname.json"
    result = CliRunner().invoke(app, ["validate", str(hostile)])
    assert result.exit_code == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "\x1b" not in lines[0] and "\\n" in lines[0] and "\\x1b" in lines[0]


def test_a_usage_error_of_the_console_script_is_one_line_naming_the_option():
    """click's four lines (usage, a hint, a blank, the error) for a value outside an option's
    range or an unknown option; the command's help stays where it was."""
    exe = shutil.which("navopt")
    assert exe is not None
    cases = [
        (["solve", ENV2, "--max-evals", "0"], "Invalid value for '--max-evals'", "navopt solve"),
        (
            ["plan", ENV2, "--planner", "ompl-rrtconnect", "--clearance", "nan"],
            "'--clearance'",
            "navopt plan",
        ),  # fmt: skip
        (["go", ENV2, "--tuned", "x"], "No such option: --tuned", "navopt go"),
        (["nosuch"], "No such command 'nosuch'", "navopt"),
    ]
    for args, says, command in cases:
        done = subprocess.run([exe, *args], capture_output=True, text=True, timeout=60)
        assert done.returncode == 2 and done.stdout == "", done.stderr
        (line,) = done.stderr.splitlines()
        assert line.startswith("error: ") and says in line and f"(see {command} --help)" in line
    done = subprocess.run([exe, "solve", "--help"], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0 and done.stdout.startswith("Usage: navopt solve")
