"""Outcome codes of a step or a gait search, and the error raised for invalid parameters.

The numeric values are the `status` constants of rollover_interfaces/msg/GaitResult, so a status
travels unchanged from the core to a ROS message and into a bag.
"""
from __future__ import annotations

import enum


class Status(enum.IntEnum):
    OK = 0
    NO_CONVERGENCE = 1        # Newton-Raphson did not meet eq. (28) within its iteration budget
    NO_HEEL_STRIKE = 2        # the swing foot never came down ahead of the hip within 3 s
    FALL = 3                  # hip below the minimum height
    LEADING_FOOT_LIFT = 4     # N2 < 0 in double stance before toe-off
    FLIGHT = 5                # N1 < 0 in single stance
    DOUBLE_STANCE_TIMEOUT = 6  # double stance longer than 1 s
    INVALID_REQUEST = 7       # parameters rejected before any simulation
    INTERNAL_ERROR = 8        # non-finite state, singular mass matrix, step-size underflow
    NEGATIVE_IMPULSE = 9      # trailing-foot impulse < 0 or a foot unloaded just after heel strike
    CANCELLED = 10            # the caller cancelled the search
    SWING_FELL_BACK = 11      # the swing leg fell back behind the hip with its foot clear

    @property
    def reason(self) -> str:
        return _REASONS[self]


_REASONS = {
    Status.OK: "ok",
    Status.NO_CONVERGENCE: "Newton-Raphson did not converge",
    Status.NO_HEEL_STRIKE: "no heel strike within 3 s of single stance (the swing foot never clears the ground ahead of the hip)",
    Status.FALL: "the walker fell (hip below 0.4 m)",
    Status.LEADING_FOOT_LIFT: "the leading foot lifted in double stance before toe-off",
    Status.FLIGHT: "flight: the stance foot's normal force went negative in single stance",
    Status.DOUBLE_STANCE_TIMEOUT: "double stance lasted longer than 1 s",
    Status.INVALID_REQUEST: "invalid request",
    Status.INTERNAL_ERROR: "numerical failure (non-finite state or singular mass matrix)",
    Status.NEGATIVE_IMPULSE: "heel strike would pull a foot into the ground (negative impulse or unloaded foot after impact)",
    Status.CANCELLED: "cancelled",
    Status.SWING_FELL_BACK: "the swing leg fell back behind the hip with its foot off the ground",
}


class ParameterError(ValueError):
    """A parameter is out of its physical range; the message says which and why."""
