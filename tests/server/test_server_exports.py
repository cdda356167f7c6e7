"""The server package's public names are what ``__all__`` claims; settings refuse unsafe binds."""

from __future__ import annotations

import pytest
from pydantic import ValidationError

import server
from server.auth import Role, TokenBook, TokenError, parse_tokens_string
from server.settings import Settings, is_loopback


def test_all_names_exist():
    assert sorted(server.__all__) == sorted(set(server.__all__))
    for name in server.__all__:
        assert getattr(server, name) is not None


def test_settings_refuse_open_bind_without_tokens_and_accept_loopback():
    assert is_loopback("127.0.0.1") and is_loopback("::1") and is_loopback("localhost")
    assert not is_loopback("0.0.0.0") and not is_loopback("192.168.1.4")
    with pytest.raises(ValidationError, match="without tokens"):
        Settings(host="0.0.0.0")
    assert Settings(host="0.0.0.0", tokens="operator:abcdefgh123").host == "0.0.0.0"
    assert Settings().host == "127.0.0.1"


def test_token_book_roles_and_bad_specs():
    book = TokenBook(parse_tokens_string("operator:op-secret-1, viewer:view-secret-2"))
    assert book.authenticate("op-secret-1").role is Role.OPERATOR
    assert book.authenticate("view-secret-2").role is Role.VIEWER
    assert book.authenticate("op-secret-") is None and book.authenticate("") is None
    assert book.authenticate(None) is None
    for bad in ("admin:abcdefgh12", "operator", "viewer:short"):
        with pytest.raises(TokenError):
            parse_tokens_string(bad)
