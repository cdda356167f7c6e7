"""drnav mission control: FastAPI server, SQLite store, viser 3D view. Knows robots only through the bus."""

from .app import create_app
from .auth import Principal, Role, TokenBook
from .settings import Settings
from .store import Store

__all__ = ["Principal", "Role", "Settings", "Store", "TokenBook", "create_app"]
