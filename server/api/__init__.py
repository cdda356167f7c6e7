"""HTTP API v1 routers."""

from .routes import all_routers

__all__ = ["all_routers"]
