"""``/api/v1/robots``: the fleet."""

from typing import Annotated, Any

from fastapi import APIRouter, HTTPException
from fastapi import Path as PathParam

from transport.messages import ROBOT_ID_PATTERN

from ...deps import ContextDep, CurrentUser
from ...models import RobotPublic

router = APIRouter(prefix="/api/v1/robots", tags=["robots"])

RobotId = Annotated[str, PathParam(pattern=ROBOT_ID_PATTERN, description="Robot id.")]


@router.get("", response_model=list[RobotPublic])
def list_robots(ctx: ContextDep, _user: CurrentUser) -> list[dict[str, Any]]:
    return ctx.fleet.list()


@router.get("/{robot_id}", response_model=RobotPublic, responses={404: {"description": "Unknown robot"}})
def get_robot(robot_id: RobotId, ctx: ContextDep, _user: CurrentUser) -> dict[str, Any]:
    robot = ctx.fleet.get(robot_id)
    if robot is None:
        raise HTTPException(404, f"unknown robot {robot_id!r}")
    return robot
