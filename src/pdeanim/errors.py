"""User-facing errors.

Every problem with a user's input (a file, a field, an argument) raises
:class:`PdeanimError`. The command-line tool prints its message and exits with
status 2 instead of showing a traceback, so messages must say *what* is wrong,
*where* (file, field, index or line) and *what would be right*.
"""


class PdeanimError(ValueError):
    """Bad input: the message names the culprit and the fix."""
