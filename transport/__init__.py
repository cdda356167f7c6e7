"""drnav's transport: the only package that imports zenoh.

Modules: ``messages`` (every wire message), ``keys`` (key expressions), ``codec`` (wire framing, map tiles,
JPEG), ``bus`` (the Zenoh session wrapper).
"""

from __future__ import annotations

from transport import messages

__all__ = ["messages"]
