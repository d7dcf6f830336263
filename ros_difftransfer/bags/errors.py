"""The errors and warnings of the bag package, shared by its writer and its reader."""

from __future__ import annotations


class BagError(RuntimeError):
    """A bag cannot be written or read; the message names the file and the problem."""


class BagNotFoundError(BagError, FileNotFoundError):
    """The bag path does not exist (also a FileNotFoundError)."""


class BagTruncatedWarning(UserWarning):
    """A bag was cut short (writer killed); only the data up to the cut is returned."""
