"""``POST`` / ``DELETE /api/v1/robots/{id}/estop``: engage and release the emergency stop."""

from fastapi import APIRouter

from ...deps import ContextDep, Operator
from ...models import EStopPublic
from ._errors import raise_for
from .robots import RobotId

router = APIRouter(prefix="/api/v1/robots", tags=["estop"])

ERRORS = {403: {"description": "Viewer token"}, 404: {"description": "Unknown robot"},
          503: {"description": "Robot offline"}, 504: {"description": "No answer"}}  # fmt: skip


@router.post("/{robot_id}/estop", response_model=EStopPublic, responses=ERRORS)
async def engage_estop(robot_id: RobotId, ctx: ContextDep, _op: Operator) -> EStopPublic:
    res = await ctx.run_blocking(ctx.control.set_estop, robot_id, True)
    raise_for(res)
    return EStopPublic(estop=bool(res.estop))


@router.delete("/{robot_id}/estop", response_model=EStopPublic, responses=ERRORS)
async def release_estop(robot_id: RobotId, ctx: ContextDep, _op: Operator) -> EStopPublic:
    res = await ctx.run_blocking(ctx.control.set_estop, robot_id, False)
    raise_for(res)
    return EStopPublic(estop=bool(res.estop))
