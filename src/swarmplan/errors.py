"""Errors that the command line turns into one clear line and exit code 2."""


class ScenarioError(ValueError):
    """Bad input: a scenario, plan or chart file that cannot be used.

    The message is one line that names the field and the problem, e.g.
    ``platforms[3].speed_mps: must be > 0``.
    """


class ScenarioWarning(UserWarning):
    """A likely mistake in a scenario that is still usable as written (e.g. coordinates
    that look like degrees in a scenario without a ``crs``). The command line prints it as
    one ``warning:`` line."""
