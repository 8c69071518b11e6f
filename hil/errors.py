"""Errors the command line reports in one line with exit status 2."""


class UsageError(ValueError):
    """Bad input on the command line or in a file the user named."""
