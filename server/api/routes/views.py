"""``/api/v1/views/{view_id}``: which robot a dashboard tab's 3D view focuses (an addition to DESIGN.md).

A dashboard tab makes up a random view id and puts it on its 3D iframe's WebSocket URL; the relay ties the
iframe's viser client to it (``server.relay``). Selecting a robot in the dashboard then ``PUT``s the focus here
and the server moves that tab's 3D camera (and its panel's robot selector) to the robot. Focusing only moves
the caller's own view, so a viewer may do it too.
"""

from typing import Annotated, Any

from fastapi import APIRouter, HTTPException
from fastapi import Path as PathParam
from pydantic import BaseModel, ConfigDict, Field

from ...deps import ContextDep, CurrentUser
from ...models import RobotIdPath
from ...relay import VIEW_ID_PATTERN

router = APIRouter(prefix="/api/v1/views", tags=["views"])

ViewId = Annotated[
    str, PathParam(pattern=VIEW_ID_PATTERN, description="A dashboard tab's view id, [A-Za-z0-9_-]{8,64}.")
]


class FocusUpdate(BaseModel):
    """Body of ``PUT /api/v1/views/{view_id}/focus``."""

    model_config = ConfigDict(extra="forbid")

    robot_id: RobotIdPath


class ClientFocus(BaseModel):
    client_id: int = Field(description="viser's id for the 3D client.")
    robot_id: str | None = Field(description="The robot its panel and camera are on.")
    focus_m: list[float] | None = Field(
        description="Where the server last pointed its camera (scene frame: map frame plus the robot's "
        "layout offset along +y, metres)."
    )
    look_at_m: list[float] | None = Field(
        description="Where the browser last reported its camera looking (same frame), from its own camera "
        "messages; null until it reports."
    )


class ViewPublic(BaseModel):
    view_id: str
    robot_id: str | None = Field(description="The robot the dashboard last selected for this view.")
    clients: list[ClientFocus] = Field(description="The view's connected 3D clients (normally one iframe).")


def _gui(ctx: Any) -> Any:
    if ctx.gui is None:
        raise HTTPException(404, "the 3D view is disabled (--no-viser)")
    return ctx.gui


@router.put("/{view_id}/focus", response_model=ViewPublic, responses={404: {"description": "Unknown robot"}})
def focus_view(view_id: ViewId, body: FocusUpdate, ctx: ContextDep, _user: CurrentUser) -> dict[str, Any]:
    gui = _gui(ctx)
    if ctx.fleet.get(body.robot_id) is None:
        raise HTTPException(404, f"unknown robot {body.robot_id!r}")
    gui.focus_view(view_id, body.robot_id)
    return gui.view_state(view_id)


@router.get("/{view_id}", response_model=ViewPublic, responses={404: {"description": "Unknown view"}})
def get_view(view_id: ViewId, ctx: ContextDep, _user: CurrentUser) -> dict[str, Any]:
    state = _gui(ctx).view_state(view_id)
    if state is None:
        raise HTTPException(404, f"unknown view {view_id!r}")
    return state
