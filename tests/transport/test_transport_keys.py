"""Key expressions: building, parsing and validation with clear errors."""

from __future__ import annotations

import pytest

from transport import keys


@pytest.mark.parametrize("rid", ["a", "sim-0", "robot_12", "0", "a" * 32, "x-y_z-9"])
def test_valid_robot_ids_build_and_parse_back(rid: str) -> None:
    for topic in keys.TOPICS:
        k = keys.topic_key(rid, topic)
        assert k == f"drnav/{rid}/{topic}"
        assert keys.parse_key(k) == keys.ParsedKey(rid, topic)
        assert keys.parse_key(k).is_topic
    for q in keys.QUERYABLES:
        assert keys.parse_key(keys.query_key(rid, q)).is_queryable
    assert keys.alive_key(rid) == f"drnav/{rid}/alive"


@pytest.mark.parametrize("rid", ["", "A", "Sim-0", "-a", "_a", "a" * 33, "a/b", "a*", "a b", "é", "a.b"])
def test_bad_robot_ids_are_rejected_with_the_rule(rid: str) -> None:
    with pytest.raises(ValueError, match=r"invalid robot id .*\[a-z0-9_-\]"):
        keys.topic_key(rid, "state")
    with pytest.raises(ValueError, match="invalid robot id"):
        keys.validate_robot_id(rid)


def test_unknown_channels_name_the_valid_ones() -> None:
    with pytest.raises(ValueError, match="unknown topic 'goal'.*state"):
        keys.topic_key("sim-0", "goal")
    with pytest.raises(ValueError, match="unknown queryable 'state'.*snapshot"):
        keys.query_key("sim-0", "state")
    with pytest.raises(ValueError, match="unknown channel"):
        keys.all_robots("nope")


@pytest.mark.parametrize(
    "bad",
    ["", "drnav", "drnav/sim-0", "drnav/sim-0/state/x", "foo/sim-0/state", "drnav/Sim/state", "drnav/s/x"],
)
def test_parse_rejects_non_drnav_keys(bad: str) -> None:
    with pytest.raises(ValueError):
        keys.parse_key(bad)


@pytest.mark.parametrize(
    "good", ["drnav/*/state", "drnav/sim-0/**", "drnav/**", "drnav/*/*", "drnav/sim-0/map"]
)
def test_user_key_expressions_accepted(good: str) -> None:
    assert keys.validate_key_expr(good) == good


@pytest.mark.parametrize(
    "bad",
    [
        "",
        "state",
        "foo/*/state",
        "drnav/",
        "drnav//state",
        "drnav/*/state/",
        "drnav/a*b/state",
        "drnav/a b/x",
    ],
)
def test_user_key_expressions_rejected(bad: str) -> None:
    with pytest.raises(ValueError, match="key expression"):
        keys.validate_key_expr(bad)
