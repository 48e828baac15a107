"""User-facing errors.

A :class:`UserError` is a mistake in what the user gave us (a file, a key, a name). The CLI
prints its message as one line and exits with code 2, without a traceback. Messages name the
place first (file, key path or chunk) and then what was expected.
"""

from __future__ import annotations


class UserError(Exception):
    """A problem with user input; printed as one line by the CLI (exit code 2)."""

    def __init__(self, message: str, *, where: str | None = None) -> None:
        self.where = where
        super().__init__(f"{where}: {message}" if where else message)
