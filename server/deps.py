"""Annotated FastAPI dependencies: the server context and the authenticated caller."""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, HTTPException, Request, WebSocket, status

from .auth import COOKIE_NAME, Principal, bearer_from_header
from .context import ServerContext


def get_context(request: Request) -> ServerContext:
    return request.app.state.ctx


ContextDep = Annotated[ServerContext, Depends(get_context)]


def principal_of(ctx: ServerContext, authorization: str | None, cookie: str | None) -> Principal | None:
    """The caller from an ``Authorization: Bearer`` header, else from the session cookie."""
    token = bearer_from_header(authorization) or cookie
    return ctx.tokens.authenticate(token)


def require_user(request: Request, ctx: ContextDep) -> Principal:
    p = principal_of(ctx, request.headers.get("authorization"), request.cookies.get(COOKIE_NAME))
    if p is None:
        raise HTTPException(
            status.HTTP_401_UNAUTHORIZED,
            "missing or invalid token: send 'Authorization: Bearer <token>' or open the dashboard with ?token=",
            headers={"WWW-Authenticate": "Bearer"},
        )
    return p


CurrentUser = Annotated[Principal, Depends(require_user)]


def require_operator(user: CurrentUser) -> Principal:
    if not user.can_command:
        raise HTTPException(status.HTTP_403_FORBIDDEN, "viewer tokens cannot command robots")
    return user


Operator = Annotated[Principal, Depends(require_operator)]


def websocket_principal(ws: WebSocket) -> Principal | None:
    ctx: ServerContext = ws.app.state.ctx
    return principal_of(ctx, ws.headers.get("authorization"), ws.cookies.get(COOKIE_NAME))
