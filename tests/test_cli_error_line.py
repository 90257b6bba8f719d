"""The CLI's error line is one line whatever the message holds: a scenario path with a newline
or an ANSI escape is printed escaped."""

from typer.testing import CliRunner

from navopt.cli import app


def test_an_error_naming_a_path_with_control_characters_stays_one_line(tmp_path):
    hostile = tmp_path / "evil\n\x1b[31mname.json"
    result = CliRunner().invoke(app, ["validate", str(hostile)])
    assert result.exit_code == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "\x1b" not in lines[0] and "\\n" in lines[0] and "\\x1b" in lines[0]
