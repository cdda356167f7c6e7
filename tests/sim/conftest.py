"""Sim tests share one episode cache per session (workers inherit it through the environment)."""

from __future__ import annotations

import os

import pytest


@pytest.fixture(scope="session", autouse=True)
def _episode_cache(tmp_path_factory):
    old = os.environ.get("DRNAV_CACHE_DIR")
    os.environ["DRNAV_CACHE_DIR"] = str(tmp_path_factory.mktemp("drnav-cache"))
    yield
    if old is None:
        os.environ.pop("DRNAV_CACHE_DIR", None)
    else:
        os.environ["DRNAV_CACHE_DIR"] = old
