"""``?token=`` exchange: a browser URL's token becomes an HttpOnly, SameSite=Strict cookie, once.

A GET carrying ``token`` in its query string is answered with a 303 to the same URL without it and a
``Set-Cookie``, so the token leaves the address bar and history at once. An invalid token gets 401 and no
cookie.
"""

from __future__ import annotations

from urllib.parse import urlencode

from fastapi import Request, Response
from fastapi.responses import JSONResponse, RedirectResponse
from starlette.middleware.base import BaseHTTPMiddleware, RequestResponseEndpoint

from ..auth import COOKIE_NAME


class TokenExchangeMiddleware(BaseHTTPMiddleware):
    async def dispatch(self, request: Request, call_next: RequestResponseEndpoint) -> Response:
        token = request.query_params.get("token")
        if request.method != "GET" or token is None:
            return await call_next(request)
        principal = request.app.state.ctx.tokens.authenticate(token)
        if principal is None:
            return JSONResponse({"detail": "invalid token"}, status_code=401)
        rest = [(k, v) for k, v in request.query_params.multi_items() if k != "token"]
        url = request.url.path + ("?" + urlencode(rest) if rest else "")
        resp = RedirectResponse(url, status_code=303)
        resp.set_cookie(
            COOKIE_NAME,
            token,
            httponly=True,
            samesite="strict",
            secure=request.url.scheme == "https",
            path="/",
            max_age=7 * 24 * 3600,
        )
        return resp
