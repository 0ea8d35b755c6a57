"""The project's one error type: whatever a user can get wrong raises it; the CLI prints it in one line."""

from __future__ import annotations


class WallfollowError(Exception):
    """Bad input or an impossible request, with where it happened.

    Args:
        message: what is wrong and, where it helps, what to change.
        where: the file (``path`` or ``path:line``) or config key the message is about, if any.
    """

    def __init__(self, message: str, where: str | None = None) -> None:
        self.message = message
        self.where = where
        super().__init__(f"{where}: {message}" if where else message)
