"""The error of map-level tuning's inputs."""

from navopt.scenario import ScenarioError


class TuningError(ScenarioError):
    """A query file, a query or a tuned-field file that cannot be used (bad input, exit 2: a
    ScenarioError, so the CLI reports it like one); the message names the file and the row or
    field."""
