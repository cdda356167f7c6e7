"""The dashboard (``web/``): ``/`` and its static files under ``/ui/``. The files hold no secrets, so they
load without a token; everything they fetch needs one."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from fastapi import APIRouter, HTTPException
from fastapi.responses import FileResponse

router = APIRouter(include_in_schema=False)

_TYPES = {".html": "text/html; charset=utf-8", ".js": "text/javascript; charset=utf-8",
          ".css": "text/css; charset=utf-8", ".svg": "image/svg+xml", ".png": "image/png"}  # fmt: skip


def web_root() -> Path:
    """The installed dashboard folder (the ``web`` package)."""
    return Path(str(resources.files("web")))


def _serve(rel: str) -> FileResponse:
    root = web_root().resolve()
    path = (root / rel).resolve()
    if root not in path.parents or not path.is_file() or path.suffix not in _TYPES:
        raise HTTPException(404, "not found")
    return FileResponse(path, media_type=_TYPES[path.suffix], headers={"Cache-Control": "no-cache"})


@router.get("/")
def index() -> FileResponse:
    return _serve("index.html")


@router.get("/ui/{path:path}")
def static(path: str) -> FileResponse:
    return _serve(path)
