"""``GET /api/v1/me``: who the caller is (role), so the dashboard knows whether to offer commands.

An addition to the DESIGN.md table; it reveals nothing but the caller's own role and token label.
"""

from fastapi import APIRouter
from pydantic import BaseModel

from ...deps import CurrentUser

router = APIRouter(prefix="/api/v1", tags=["auth"])


class Me(BaseModel):
    role: str
    name: str
    can_command: bool


@router.get("/me", response_model=Me)
def me(user: CurrentUser) -> Me:
    return Me(role=user.role.value, name=user.name, can_command=user.can_command)
