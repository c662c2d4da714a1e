"""The one exception type for bad input a person can fix.

`escape` prints a UserError's message in one line and exits 2; any other exception is a bug
and keeps its traceback. It is a ValueError, so code that catches ValueError still catches it.
Messages name the file or value at fault and say what to do instead.
"""


class UserError(ValueError):
    """Bad input (a path, a value, a name) with a message meant for the user as it is."""
