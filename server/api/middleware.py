"""``?token=`` exchange: a browser URL's token becomes an HttpOnly, SameSite=Strict cookie, once.

A GET carrying ``token`` in its query string is answered with a 303 to the same URL without it and a
``Set-Cookie``, so the token leaves the address bar and history at once. An invalid token gets 401 and no
cookie. Pure ASGI (not ``BaseHTTPMiddleware``): requests without ``token=`` pass through at no cost.
"""

from __future__ import annotations

from urllib.parse import parse_qsl, urlencode

from fastapi.responses import JSONResponse, RedirectResponse
from starlette.types import ASGIApp, Receive, Scope, Send

from ..auth import COOKIE_NAME


class TokenExchangeMiddleware:
    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        query = scope.get("query_string", b"") if scope["type"] == "http" else b""
        if scope["type"] != "http" or scope["method"] != "GET" or b"token=" not in query:
            await self.app(scope, receive, send)
            return
        params = parse_qsl(query.decode("latin-1"), keep_blank_values=True)
        token = next((v for k, v in params if k == "token"), None)
        if token is None:
            await self.app(scope, receive, send)
            return
        principal = scope["app"].state.ctx.tokens.authenticate(token)
        if principal is None:
            await JSONResponse({"detail": "invalid token"}, status_code=401)(scope, receive, send)
            return
        rest = [(k, v) for k, v in params if k != "token"]
        url = scope["path"] + ("?" + urlencode(rest) if rest else "")
        resp = RedirectResponse(url, status_code=303)
        resp.set_cookie(
            COOKIE_NAME,
            token,
            httponly=True,
            samesite="strict",
            secure=scope.get("scheme") == "https",
            path="/",
            max_age=7 * 24 * 3600,
        )
        await resp(scope, receive, send)
