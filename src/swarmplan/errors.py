"""Errors that the command line turns into one clear line and exit code 2."""


class ScenarioError(ValueError):
    """Bad input: a scenario, plan or chart file that cannot be used.

    The message is one line that names the field and the problem, e.g.
    ``platforms[3].speed_mps: must be > 0``.
    """
