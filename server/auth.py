"""Bearer-token authentication with two roles: ``viewer`` reads, ``operator`` also commands.

Tokens come from a tokens file (one ``role token`` pair per line, ``#`` comments) and/or a
``role:token,role:token`` string (``DRNAV_TOKENS``). Lookup compares against every known token with
``hmac.compare_digest`` so that neither the match position nor a prefix leaks through timing.

A browser passes ``?token=`` once; the server answers with a redirect that strips it and sets an HttpOnly,
SameSite=Strict cookie holding the token, which every later request (fetch, EventSource, the viser iframe and its
WebSocket) carries automatically.
"""

from __future__ import annotations

import hashlib
import hmac
import secrets
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path

COOKIE_NAME = "drnav_token"
MIN_TOKEN_LEN = 8


class Role(StrEnum):
    """What a token may do."""

    VIEWER = "viewer"
    """Read everything, command nothing."""
    OPERATOR = "operator"
    """Read everything and command robots (goals, cancel, e-stop)."""


@dataclass(frozen=True)
class Principal:
    """An authenticated caller."""

    role: Role
    name: str
    """A label for logs: the token's line name, or ``role-N``; never the token itself."""

    @property
    def can_command(self) -> bool:
        return self.role is Role.OPERATOR


class TokenError(ValueError):
    """A tokens file or string is malformed."""


def _parse_role(text: str, where: str) -> Role:
    try:
        return Role(text.strip().lower())
    except ValueError:
        raise TokenError(f"{where}: unknown role {text!r} (use viewer or operator)") from None


def _check_token(token: str, where: str) -> str:
    if len(token) < MIN_TOKEN_LEN:
        raise TokenError(f"{where}: token too short (at least {MIN_TOKEN_LEN} characters)")
    return token


def parse_tokens_file(path: Path) -> list[tuple[Role, str, str]]:
    """Parse ``role token [name]`` lines; raises TokenError naming the bad line."""
    out = []
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as e:
        raise TokenError(f"cannot read tokens file {path}: {e.strerror}") from None
    for n, line in enumerate(text.splitlines(), start=1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        parts = line.split()
        where = f"{path}:{n}"
        if len(parts) not in (2, 3):
            raise TokenError(f"{where}: expected 'role token [name]'")
        role = _parse_role(parts[0], where)
        name = parts[2] if len(parts) == 3 else f"{role.value}-{n}"
        out.append((role, _check_token(parts[1], where), name))
    return out


def parse_tokens_string(spec: str) -> list[tuple[Role, str, str]]:
    """Parse ``role:token,role:token``; raises TokenError naming the bad entry."""
    out = []
    for k, item in enumerate(p.strip() for p in spec.split(",")):
        if not item:
            continue
        role_s, sep, token = item.partition(":")
        where = f"DRNAV_TOKENS entry {k + 1}"
        if not sep:
            raise TokenError(f"{where}: expected 'role:token'")
        role = _parse_role(role_s, where)
        out.append((role, _check_token(token.strip(), where), f"{role.value}-env{k + 1}"))
    return out


def generate_token() -> str:
    """A fresh random token (256 bits, URL-safe)."""
    return secrets.token_urlsafe(32)


class TokenBook:
    """The known tokens and their roles. Immutable after construction, so safe from any thread."""

    def __init__(self, entries: list[tuple[Role, str, str]]) -> None:
        # Digests of equal length make compare_digest's time independent of the token's length.
        self._entries = [(hashlib.sha256(t.encode()).digest(), Principal(r, name)) for r, t, name in entries]

    def __len__(self) -> int:
        return len(self._entries)

    def authenticate(self, token: str | None) -> Principal | None:
        """The principal for ``token``, or None. Always compares against every entry."""
        if not token:
            return None
        digest = hashlib.sha256(token.encode("utf-8", "surrogatepass")).digest()
        found: Principal | None = None
        for known, principal in self._entries:
            if hmac.compare_digest(known, digest):
                found = principal
        return found


def bearer_from_header(value: str | None) -> str | None:
    """The token of an ``Authorization: Bearer <token>`` header value, or None."""
    if not value:
        return None
    scheme, _, token = value.partition(" ")
    if scheme.lower() != "bearer" or not token.strip():
        return None
    return token.strip()
