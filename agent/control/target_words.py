"""Operators' free-text targets ("mug", "the red mug", "Espresso machine") mapped onto a known category.

Matching is case- and space-insensitive against a category list (the simulator's catalog for ``--sim``, or
perception's labels). The longest category whose words appear in the text wins; plurals ("mugs") match. The
rest of the text is kept as the instance description ("red mug"), which the validator is asked about.
An unmappable target is a value (``TargetParse.ok`` False with the reason), not an exception.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from agent.perception import category_phrase

_ARTICLES = {"a", "an", "the", "some", "my", "our", "this", "that", "find", "please"}


def _words(text: str) -> list[str]:
    return re.findall(r"[a-z0-9]+", text.lower())


def _singular(w: str) -> str:
    if len(w) > 3 and w.endswith("es") and w[-3] in "sxz":
        return w[:-2]
    if len(w) > 2 and w.endswith("s") and not w.endswith("ss"):
        return w[:-1]
    return w


@dataclass(frozen=True, slots=True)
class TargetParse:
    ok: bool
    category: str = ""
    """The matched CamelCase category."""
    description: str | None = None
    """The operator's words when they say more than the category ("red mug"), else None."""
    reason: str = ""


_RELATIONS = {
    "on",
    "near",
    "under",
    "in",
    "inside",
    "next",
    "by",
    "beside",
    "behind",
    "at",
    "with",
    "below",
    "above",
}


def _match(words: list[str], categories: list[str]) -> str | None:
    """The longest category whose (singularised) words appear contiguously in ``words``."""
    sing = [_singular(w) for w in words]
    compact = "".join(words)
    best: tuple[int, str] | None = None
    for cat in categories:
        cw = [_singular(w) for w in _words(category_phrase(cat))]
        c_compact = "".join(_words(category_phrase(cat)))
        n = len(cw)
        hit = any(sing[k : k + n] == cw for k in range(len(sing) - n + 1))
        # "espressomachine", "EspressoMachine", "tvstand" typed without spaces
        hit = hit or compact == c_compact or _singular(compact) == c_compact or compact.endswith(c_compact)
        if hit and (best is None or len(c_compact) > best[0]):
            best = (len(c_compact), cat)
    return best[1] if best else None


def parse_target(text: str, categories: list[str], description: str | None = None) -> TargetParse:
    """Map ``text`` onto one of ``categories``; ``description`` (from the request) is appended if given.

    The head of the phrase (before a relation word such as "on" or "near") is matched first, so "mug near
    the laptop" is a mug.
    """
    words = _words(text)
    if not words:
        return TargetParse(False, reason="the target is empty")
    cut = next((k for k, w in enumerate(words) if w in _RELATIONS and k > 0), len(words))
    cat = _match(words[:cut], categories) or _match(words, categories)
    if cat is None:
        sample = ", ".join(category_phrase(c) for c in sorted(categories)[:12])
        return TargetParse(
            False,
            reason=f"unknown target {text.strip()!r}: it names none of the {len(categories)} known "
            f"categories (e.g. {sample}, ...)",
        )
    k = 0
    while k < len(words) and words[k] in _ARTICLES:
        k += 1
    rest = words[k:]
    same = "".join(_singular(w) for w in rest) in (
        "".join(_words(category_phrase(cat))),
        _singular("".join(_words(category_phrase(cat)))),
    )
    same = same or "".join(rest) == "".join(_words(category_phrase(cat)))
    desc = None if same or not rest else " ".join(rest)
    extra = (description or "").strip()
    if extra:
        desc = f"{desc}, {extra}" if desc else extra
    return TargetParse(True, cat, desc)
