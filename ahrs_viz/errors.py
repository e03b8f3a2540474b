"""Errors a user can cause and fix; the CLI prints them as one line, never a traceback."""


class UserError(Exception):
    """A bad file, option or configuration. The message says what and where."""


class FormatError(UserError):
    """A file that cannot be read as any supported format."""


class UsageError(UserError):
    """A bad command line (the CLI exits with status 2)."""
