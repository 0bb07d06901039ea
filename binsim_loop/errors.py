"""Errors a user can cause: the command line turns each into exit status 2 and one line."""

from __future__ import annotations

__all__ = [
    "AudioFileError",
    "HrirFileError",
    "Interrupted",
    "ScenarioError",
    "UserError",
    "one_line",
]


class UserError(Exception):
    """A mistake in the user's input: a scenario key, a file, an option.

    The message names the key or file and says what is wrong, in one line.
    """


class ScenarioError(UserError):
    """A scenario key is unknown, of the wrong type or out of range."""


class HrirFileError(UserError):
    """A SOFA file is missing, malformed or not a usable HRIR set."""


class AudioFileError(UserError):
    """A WAV file is missing, malformed or unusable."""


class Interrupted(Exception):
    """The user stopped a command (Ctrl-C); the message says what was kept and how to resume."""


#: Newlines, tabs, NUL and the other control characters, each as its Python escape.
_CONTROL_ESCAPES = {c: repr(chr(c))[1:-1] for c in [*range(32), 127]}


def one_line(text: object) -> str:
    """``text`` on one line: newlines, tabs, NUL and other control characters escaped."""
    return str(text).translate(_CONTROL_ESCAPES)
