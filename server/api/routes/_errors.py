"""Mapping command outcomes to HTTP errors (the only place besides deps that raises HTTPException)."""

from __future__ import annotations

from fastapi import HTTPException

from ...missions import CommandResult, Outcome

STATUS = {
    Outcome.UNKNOWN_ROBOT: 404,
    Outcome.NOT_FOUND: 404,
    Outcome.OFFLINE: 503,
    Outcome.BUSY: 409,
    Outcome.ESTOPPED: 409,
    Outcome.ALREADY_FINISHED: 409,
    Outcome.INVALID: 422,
    Outcome.NO_ANSWER: 504,
    Outcome.ROBOT_ERROR: 502,
}


def raise_for(res: CommandResult) -> None:
    """Raise the HTTPException for a failed command; return for a successful one."""
    if res.outcome is Outcome.OK:
        return
    raise HTTPException(STATUS[res.outcome], res.detail or res.outcome.value)
