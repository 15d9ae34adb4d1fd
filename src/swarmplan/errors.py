"""Errors that the command line turns into one clear line and exit code 2."""

import reprlib


class ScenarioError(ValueError):
    """Bad input: a scenario, plan or chart file that cannot be used.

    The message is one line that names the field and the problem, e.g.
    ``platforms[3].speed_mps: must be > 0``.
    """


def brief(value) -> str:
    """``repr(value)`` cut short, for quoting user data in a one-line message.

    Bounded work whatever the value: long strings are cut in the middle, long lists
    after a few items, nesting after three levels (a YAML alias bomb, fully printed,
    would run for hours), and integers of thousands of digits are not spelled out;
    the result has at most :data:`BRIEF_CHARS` characters.
    """
    text = _BRIEF.repr(value)
    return text if len(text) <= BRIEF_CHARS else text[: BRIEF_CHARS - 3] + "..."


#: The longest quote of a value in a message.
BRIEF_CHARS = 120


class _Brief(reprlib.Repr):
    def __init__(self):
        super().__init__()
        self.maxlevel, self.maxlist, self.maxtuple, self.maxdict = 3, 6, 6, 4
        self.maxstring, self.maxother, self.maxlong = 60, 60, 40

    def repr_int(self, x, level):
        try:
            return super().repr_int(x, level)
        except ValueError:  # more digits than Python converts to text
            return "<an integer of thousands of digits>"


_BRIEF = _Brief()


class ScenarioWarning(UserWarning):
    """A likely mistake in a scenario that is still usable as written (e.g. coordinates
    that look like degrees in a scenario without a ``crs``). The command line prints it as
    one ``warning:`` line."""


def one_line_error(exc: BaseException) -> str:
    """``Type: message`` on one line (whitespace folded, at most 300 characters)."""
    text = " ".join(str(exc).split())
    text = text if len(text) <= 300 else text[:297] + "..."
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__
