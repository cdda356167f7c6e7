"""Priors from a language model behind an OpenAI-compatible chat endpoint, cached on disk.

Asked only for targets the knowledge file lacks. The request is ``POST {base_url}/chat/completions`` with a
system and a user message; the reply's first choice must contain a JSON object
``{"rooms": {RoomType: p}, "objects": {Category: p}}``. Every answer (or the fact that it was unusable) is
cached in one JSON file, so a benchmark run asks each target once. Failures are values: ``lookup`` returns
None and logs why, and the caller falls back to uniform priors.
"""

from __future__ import annotations

import json
import logging
import re
import threading
from dataclasses import dataclass
from pathlib import Path

import httpx

from agent.policy.knowledge import ROOM_TYPES, TargetPriors, norm_name

log = logging.getLogger(__name__)

_PROMPT = (
    "A robot searches a home for a {target}. For each room type in {rooms}, give the probability (0 to 1) "
    "that a {target} is found there, and list up to 10 household objects or furniture it is usually on or "
    'next to, with a probability each. Answer with JSON only: {{"rooms": {{...}}, "objects": {{...}}}}.'
)


@dataclass(frozen=True, slots=True)
class LLMConfig:
    base_url: str
    """Endpoint root, e.g. ``http://127.0.0.1:8000/v1`` (``/chat/completions`` is appended)."""
    model: str = "gpt-4o-mini"
    api_key: str | None = None
    timeout_s: float = 20.0
    cache_path: Path | None = None
    """JSON file of cached answers; None keeps them in memory only."""


class LLMPriorSource:
    """A ``PriorSource`` that asks an LLM, once per target."""

    def __init__(self, config: LLMConfig, rooms: tuple[str, ...] = ROOM_TYPES):
        self.config = config
        self.rooms = rooms
        self.requests = 0
        self._lock = threading.Lock()
        self._cache: dict[str, dict | None] = {}
        if config.cache_path is not None and config.cache_path.exists():
            try:
                self._cache = json.loads(config.cache_path.read_text(encoding="utf-8"))
            except (OSError, json.JSONDecodeError) as e:
                log.warning("ignoring unreadable LLM prior cache %s: %s", config.cache_path, e)

    def _key(self, target: str) -> str:
        return f"{self.config.model}|{norm_name(target)}"

    def lookup(self, target: str) -> TargetPriors | None:
        key = self._key(target)
        with self._lock:
            if key not in self._cache:
                self._cache[key] = self._ask(target)
                self._save()
            entry = self._cache[key]
        if entry is None:
            return None
        return TargetPriors(target, dict(entry["rooms"]), dict(entry["objects"]), "llm")

    def _save(self) -> None:
        path = self.config.cache_path
        if path is None:
            return
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(path.suffix + ".tmp")
        tmp.write_text(json.dumps(self._cache, indent=1, sort_keys=True), encoding="utf-8")
        tmp.replace(path)

    def _ask(self, target: str) -> dict | None:
        c = self.config
        body = {
            "model": c.model,
            "temperature": 0,
            "messages": [
                {"role": "system", "content": "You answer with compact JSON only."},
                {"role": "user", "content": _PROMPT.format(target=target, rooms=", ".join(self.rooms))},
            ],
        }
        headers = {"Authorization": f"Bearer {c.api_key}"} if c.api_key else {}
        url = c.base_url.rstrip("/") + "/chat/completions"
        self.requests += 1
        try:
            r = httpx.post(url, json=body, headers=headers, timeout=c.timeout_s)
            r.raise_for_status()
            text = r.json()["choices"][0]["message"]["content"]
        except (httpx.HTTPError, KeyError, IndexError, TypeError, ValueError) as e:
            log.warning("LLM prior request for %r to %s failed: %s", target, url, e)
            return None
        return self._parse(target, text)

    def _parse(self, target: str, text: str) -> dict | None:
        m = re.search(r"\{.*\}", text, re.S)  # models wrap JSON in prose or code fences
        try:
            doc = json.loads(m.group(0)) if m else None
        except json.JSONDecodeError:
            doc = None
        if not isinstance(doc, dict) or not isinstance(doc.get("rooms"), dict):
            log.warning("LLM prior answer for %r is not the JSON asked for: %.200s", target, text)
            return None
        by_norm = {norm_name(r): r for r in self.rooms}
        rooms: dict[str, float] = {}
        for r, p in doc["rooms"].items():
            if norm_name(str(r)) in by_norm and isinstance(p, int | float):
                rooms[by_norm[norm_name(str(r))]] = float(min(1.0, max(0.0, p)))
        objects: dict[str, float] = {}
        for o, p in (doc.get("objects") or {}).items():
            if isinstance(p, int | float):
                objects[str(o)] = float(min(1.0, max(0.0, p)))
        if not rooms:
            log.warning("LLM prior answer for %r names none of the room types", target)
            return None
        return {"rooms": {r: rooms.get(r, 0.05) for r in self.rooms}, "objects": objects}
