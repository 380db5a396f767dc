"""The exceptions of obbcage. The native module raises them by name."""

from __future__ import annotations

from typing import TYPE_CHECKING, Optional

if TYPE_CHECKING:
    from . import Cage

__all__ = ["Error", "InputError", "UnverifiedError", "Cancelled"]


class Error(Exception):
    """Anything obbcage could not do: the base of its other errors."""


class InputError(Error, ValueError):
    """Bad input or parameters, with the command line's one-line message."""


class UnverifiedError(Error):
    """The cage failed its exact checks after every repair.

    ``failures`` lists one phrase per failed check; ``cage`` is the failed cage when the call
    asked for it (``keep_failed=True``), else None. A failed cage is never handed out as good.
    """

    def __init__(self, message: str, failures: Optional[list[str]] = None,
                 cage: Optional["Cage"] = None) -> None:
        super().__init__(message)
        self.failures: list[str] = list(failures or [])
        self.cage: Optional["Cage"] = cage


class Cancelled(Error):
    """The run was stopped by its ``cancel`` object (``cancel.is_set()`` became true)."""
