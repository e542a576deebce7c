"""Exceptions raised by wheelsense.

Every error that bad input can cause is one of these, and its message names the
field and the form that was expected, e.g.::

    ShapeError: cov: expected shape (2, 2), got (3, 3)

The classes also derive from the built-in exception a Python user would reach
for (``ValueError``, ``KeyError``, ``OSError``) so that generic handlers keep
working.
"""

from __future__ import annotations

__all__ = [
    "WheelsenseError",
    "ValidationError",
    "ShapeError",
    "NonFiniteError",
    "NotStochasticError",
    "NegativeProbabilityError",
    "UnknownLabelError",
    "ZeroEvidenceError",
    "TimeOrderError",
    "DataFormatError",
    "ModelFormatError",
]


class WheelsenseError(Exception):
    """Base class of every wheelsense exception."""


class ValidationError(WheelsenseError, ValueError):
    """An argument has the wrong value or form."""


class ShapeError(ValidationError):
    """An array has the wrong number of dimensions or the wrong shape."""


class NonFiniteError(ValidationError):
    """An array that must be finite holds NaN or infinity."""


class NotStochasticError(ValidationError):
    """A probability vector or matrix does not sum to one where it must."""


class NegativeProbabilityError(ValidationError):
    """A probability is below zero."""


class UnknownLabelError(WheelsenseError, KeyError):
    """A control, measurement or state label is not one the model knows."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


class ZeroEvidenceError(WheelsenseError, ArithmeticError):
    """A Bayes update has zero evidence: the measurement is impossible under the belief."""


class TimeOrderError(ValidationError):
    """A timestamp is earlier than the previous one."""


class DataFormatError(WheelsenseError, OSError):
    """A file or message cannot be read: missing, truncated, or of another format."""


class ModelFormatError(DataFormatError):
    """A saved model has another format version or another feature layout."""
