"""Exceptions raised by the controllers' building blocks.

Every error is a subclass of a built-in exception so callers that do not know this module can
still catch it (``ValueError`` for bad input data, ``RuntimeError`` for a failure at run time).
Parameter errors of a controller's configuration are :class:`controllers.base.ParameterError`
(also a ``ValueError``), re-exported here for convenience.
"""

from __future__ import annotations

from controllers.base import ParameterError

__all__ = [
    "InfeasibleQPError",
    "ParameterError",
    "PolicyTableError",
    "RoadConditionError",
    "ShapeError",
]


class ShapeError(ValueError):
    """A matrix or vector has the wrong shape; the message names it and gives both shapes."""


class PolicyTableError(ValueError):
    """A weight-priority table is malformed: its rows leave a gap, overlap, or a row is invalid.

    The message names the table and the offending rows.
    """


class RoadConditionError(ValueError):
    """A road-condition value (grade or slip ratio) lies outside the domain of its policy table."""


class InfeasibleQPError(RuntimeError):
    """The QP has no usable solution and there is no feasible plan left to fall back on.

    Raised when no feasible plan was ever found since the last reset, or when the number of
    consecutive failed solves exceeds the solver's ``max_consecutive_failures``.

    Attributes
    ----------
    status : str
        OSQP status text of the last failed solve.
    status_val : int
        OSQP status value of the last failed solve.
    consecutive_failures : int
        Failed solves in a row, this one included.
    """

    def __init__(self, message: str, status: str, status_val: int, consecutive_failures: int):
        super().__init__(message)
        self.status = status
        self.status_val = status_val
        self.consecutive_failures = consecutive_failures
