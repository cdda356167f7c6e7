"""The tiled map stream converges to the exact grid: deltas, gaps, late joins, growth, bad tiles."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from transport import codec, messages
from transport.mapstream import DEFAULT_KEYFRAME_INTERVAL_S, MapStreamDecoder, MapStreamEncoder, MapTileCache


class FakeClock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


# One step of a changing map: paint a rectangle, grow the map (new origin), or leave it unchanged.
_paint = st.tuples(
    st.just("paint"),
    st.sampled_from(["cells", "room"]),
    st.integers(0, 199),
    st.integers(0, 199),
    st.integers(1, 80),
    st.integers(1, 80),
    st.integers(0, 5),
)
_grow = st.tuples(
    st.just("grow"), st.integers(0, 70), st.integers(0, 70), st.integers(0, 70), st.integers(0, 70)
)
_step = st.one_of(_paint, _paint, _paint, _grow, st.just(("same",)))


def _apply_step(cells: np.ndarray, room: np.ndarray, origin: list[float], step: tuple, res_m: float):
    if step[0] == "paint":
        _, layer, i, j, h, w, v = step
        grid = cells if layer == "cells" else room
        grid[i % grid.shape[0] : i % grid.shape[0] + h, j % grid.shape[1] : j % grid.shape[1] + w] = v
    elif step[0] == "grow":
        _, top, bottom, left, right = step
        cells = np.pad(cells, ((top, bottom), (left, right)))
        room = np.pad(room, ((top, bottom), (left, right)))
        origin = [origin[0] - left * res_m, origin[1] - top * res_m]
    return cells, room, origin


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    steps=st.lists(_step, min_size=1, max_size=25),
    lost=st.lists(st.booleans(), min_size=25, max_size=25),
    join_at=st.integers(0, 10),
    tile_size=st.sampled_from([16, 64]),
)
def test_decoder_converges_despite_lost_updates_and_late_join(steps, lost, join_at, tile_size) -> None:
    clock = FakeClock()
    enc = MapStreamEncoder(tile_size=tile_size, keyframe_interval_s=3.0, clock=clock)
    dec = MapStreamDecoder()
    cache = MapTileCache()  # the publishing bus's mirror, for snapshots
    res_m, origin = 0.05, [-2.0, -3.0]
    cells = np.zeros((150, 170), np.uint8)
    room = np.zeros_like(cells)
    lossy_since_key = True  # the receiver has not seen a keyframe yet
    for k, step in enumerate(steps):
        clock.t += 1.0
        cells, room, origin = _apply_step(cells, room, origin, step, res_m)
        upd = enc.encode(
            cells, room, res_m=res_m, origin_xy_m=(origin[0], origin[1]), room_labels=["Kitchen"]
        )
        if upd is None:
            continue
        cache.apply(upd)
        # Through the wire codec, as a subscriber would receive it.
        upd = codec.decode(codec.encode(upd))
        if k < join_at or lost[k]:
            lossy_since_key = True
            continue
        if upd.kind == "keyframe":
            lossy_since_key = False
        res = dec.apply(upd)
        if not lossy_since_key:
            assert not res.needs_keyframe, res
            assert np.array_equal(dec.cells, cells) and np.array_equal(dec.room, room)
            assert dec.origin_xy_m == (origin[0], origin[1]) and dec.room_labels == ["Kitchen"]
        if not res.needs_keyframe:
            # Whenever the decoder claims to be exact, it is.
            assert np.array_equal(dec.cells, cells) and np.array_equal(dec.room, room)
    # A snapshot from the publisher's tile cache makes a fresh receiver exact.
    snap = cache.keyframe()
    assert snap is not None
    fresh = MapStreamDecoder()
    assert not fresh.apply(codec.decode(codec.encode(snap))).needs_keyframe
    assert np.array_equal(fresh.cells, cells) and np.array_equal(fresh.room, room)
    # A keyframe on request always makes the receiver exact.
    enc.request_keyframe()
    clock.t += 0.1
    final = enc.encode(cells, room, res_m=res_m, origin_xy_m=(origin[0], origin[1]))
    assert final is not None and final.kind == "keyframe"
    assert not dec.apply(codec.decode(codec.encode(final))).needs_keyframe
    assert np.array_equal(dec.cells, cells) and np.array_equal(dec.room, room)


def test_only_changed_tiles_are_sent_and_nothing_when_unchanged() -> None:
    clock = FakeClock()
    enc = MapStreamEncoder(keyframe_interval_s=10.0, clock=clock)
    cells = np.zeros((480, 480), np.uint8)
    cells[:, :] = messages.MapCell.FREE
    key = enc.encode(cells, res_m=0.05, origin_xy_m=(0.0, 0.0))
    assert key is not None and key.kind == "keyframe" and len(key.tiles) == 64  # 8x8 tiles, room all zero
    cells[70, 70] = messages.MapCell.OBSTACLE  # inside tile (1, 1)
    cells[479, 0] = messages.MapCell.VISITED  # inside the edge tile (7, 0)
    delta = enc.encode(cells, res_m=0.05, origin_xy_m=(0.0, 0.0))
    assert delta is not None and delta.kind == "delta"
    assert sorted((t.layer, t.ti, t.tj) for t in delta.tiles) == [("cells", 1, 1), ("cells", 7, 0)]
    assert len(codec.encode(delta)) < len(codec.encode(key)) / 10
    assert enc.encode(cells, res_m=0.05, origin_xy_m=(0.0, 0.0)) is None
    clock.t = 11.0  # keyframe interval passed
    again = enc.encode(cells, res_m=0.05, origin_xy_m=(0.0, 0.0))
    assert again is not None and again.kind == "keyframe" and again.seq == delta.seq + 1


def test_with_the_default_interval_a_receiver_that_missed_tiles_still_converges() -> None:
    """Periodic keyframes are rare by default; a passive receiver is exact again at the next one, an active
    one (keyframe on request, or a snapshot from the publisher's cache) at once."""
    clock = FakeClock()
    enc = MapStreamEncoder(clock=clock)  # the default keyframe interval
    cache = MapTileCache()
    passive, active = MapStreamDecoder(), MapStreamDecoder()
    cells = np.zeros((256, 256), np.uint8)
    kinds = []
    for k in range(int(DEFAULT_KEYFRAME_INTERVAL_S * 5) + 10):  # 5 Hz, a little past one interval
        clock.t = k / 5.0
        if k == 3:
            cells[200, 200] = 5  # in a tile that no later update touches
        else:
            cells[(k * 7) % 128, (k * 13) % 128] = k % 5 + 1  # one new cell per update
        upd = enc.encode(cells, res_m=0.05, origin_xy_m=(0.0, 0.0))
        assert upd is not None
        cache.apply(upd)
        kinds.append((clock.t, upd.kind))
        upd = codec.decode(codec.encode(upd))
        if k == 3:  # both receivers miss this update's tiles
            continue
        res = passive.apply(upd)
        if 3 < k and clock.t < DEFAULT_KEYFRAME_INTERVAL_S:
            assert res.needs_keyframe and not np.array_equal(passive.cells, cells)
        if active.apply(upd).needs_keyframe:
            snap = cache.keyframe()  # what MapFollower asks the publisher's bus for
            assert snap is not None and not active.apply(codec.decode(codec.encode(snap))).needs_keyframe
        assert np.array_equal(active.cells, cells)
    keyframes = [t for t, kind in kinds if kind == "keyframe"]
    assert keyframes == [0.0, DEFAULT_KEYFRAME_INTERVAL_S]  # the first update, then one interval later
    assert not passive.needs_keyframe and np.array_equal(passive.cells, cells)
    # A keyframe on request does not wait for the interval.
    enc.request_keyframe()
    clock.t += 0.2
    cells[0, 0] = 4
    upd = enc.encode(cells, res_m=0.05, origin_xy_m=(0.0, 0.0))
    assert upd is not None and upd.kind == "keyframe"


def test_gap_is_reported_and_a_snapshot_keyframe_continues_the_stream() -> None:
    enc = MapStreamEncoder(keyframe_interval_s=1e9)
    cache = MapTileCache()  # what the publishing bus keeps
    dec = MapStreamDecoder()
    cells = np.zeros((200, 300), np.uint8)
    for k in range(6):
        cells[k * 30 : k * 30 + 5, :] = k % 5 + 1
        upd = enc.encode(cells, res_m=0.1, origin_xy_m=(1.0, 2.0))
        assert upd is not None
        cache.apply(upd)
        if k in (0, 1, 4, 5):  # updates 2 and 3 are lost
            res = dec.apply(upd)
    assert res.needs_keyframe and dec.gaps == 1 and not np.array_equal(dec.cells, cells)
    snap = cache.keyframe()
    assert snap is not None and snap.kind == "keyframe" and snap.seq == enc.seq
    assert not dec.apply(codec.decode(codec.encode(snap))).needs_keyframe
    assert np.array_equal(dec.cells, cells)
    cells[199, 299] = 5
    nxt = enc.encode(cells, res_m=0.1, origin_xy_m=(1.0, 2.0))
    assert nxt is not None and not dec.apply(nxt).needs_keyframe and np.array_equal(dec.cells, cells)


def test_delta_before_keyframe_and_geometry_mismatch_ask_for_a_keyframe() -> None:
    enc = MapStreamEncoder()
    cells = np.ones((64, 64), np.uint8)
    enc.encode(cells, res_m=0.05, origin_xy_m=(0.0, 0.0))
    cells[0, 0] = 2
    delta = enc.encode(cells, res_m=0.05, origin_xy_m=(0.0, 0.0))
    assert delta is not None
    dec = MapStreamDecoder()
    res = dec.apply(delta)
    assert not res.applied and res.needs_keyframe and "before any keyframe" in res.reason
    # Growth that is not a whole-tile shift (10 rows at the top moves the origin by 0.5 m): a keyframe.
    grown = enc.encode(np.pad(cells, ((10, 0), (0, 0))), res_m=0.05, origin_xy_m=(0.0, -0.5))
    assert grown is not None and grown.kind == "keyframe"
    assert dec.apply(grown).applied and dec.cells is not None and dec.cells.shape == (74, 64)
    stale = delta.model_copy(update={"seq": grown.seq + 1})
    assert dec.apply(stale).reason == "delta for a different map geometry"
    assert dec.apply(grown).applied  # a keyframe repairs it


def test_whole_tile_growth_is_a_small_delta_and_stays_exact() -> None:
    enc = MapStreamEncoder(keyframe_interval_s=1e9)
    cache = MapTileCache()
    dec = MapStreamDecoder()
    cells = np.zeros((128, 128), np.uint8)
    cells[10:120, 10:120] = messages.MapCell.FREE
    first = enc.encode(cells, res_m=0.05, origin_xy_m=(0.0, 0.0))
    assert first is not None
    cache.apply(first)
    dec.apply(first)
    # Grow by one 64-cell chunk at the top and left (origin moves by -3.2 m) and one at the bottom.
    big = np.pad(cells, ((64, 64), (64, 0)))
    big[60:70, 60:70] = messages.MapCell.OBSTACLE  # new content across the old corner
    upd = enc.encode(big, res_m=0.05, origin_xy_m=(-3.2, -3.2))
    assert upd is not None and upd.kind == "delta" and upd.width == 192 and upd.height == 256
    assert len(upd.tiles) <= 4 and len(codec.encode(upd)) < len(codec.encode(first))
    cache.apply(upd)
    res = dec.apply(codec.decode(codec.encode(upd)))
    assert res.applied and not res.needs_keyframe, res
    assert np.array_equal(dec.cells, big) and dec.origin_xy_m == (-3.2, -3.2)
    snap = cache.keyframe()
    assert snap is not None
    fresh = MapStreamDecoder()
    assert not fresh.apply(snap).needs_keyframe and np.array_equal(fresh.cells, big)


def test_growth_past_a_short_edge_tile_keeps_the_snapshot_exact() -> None:
    """A 150x170 grid has short tiles along its bottom and right edges; when it grows past them their old
    PNGs no longer fit, so the delta re-sends them and the publisher's tile cache stays usable."""
    enc = MapStreamEncoder(tile_size=16, keyframe_interval_s=1e9)
    cache, dec = MapTileCache(), MapStreamDecoder()
    cells = np.zeros((150, 170), np.uint8)
    cells[140:150, 0:170] = messages.MapCell.OBSTACLE  # content in the short bottom row of tiles
    cells[0:150, 165:170] = messages.MapCell.FREE  # and in the short right column
    steps = [
        (cells, (0.0, 0.0)),
        (np.pad(cells, ((0, 1), (0, 0))), (0.0, 0.0)),  # one row at the bottom
        (np.pad(cells, ((16, 20), (32, 3))), (-1.6, -0.8)),  # a tile at the top, two at the left, ...
    ]
    for k, (grown, origin) in enumerate(steps):
        upd = enc.encode(grown, res_m=0.05, origin_xy_m=origin)
        assert upd is not None and upd.kind == ("keyframe" if k == 0 else "delta")
        cache.apply(upd)
        assert not dec.apply(codec.decode(codec.encode(upd))).needs_keyframe
        assert np.array_equal(dec.cells, grown)
        snap = cache.keyframe()
        assert snap is not None
        fresh = MapStreamDecoder()
        assert not fresh.apply(codec.decode(codec.encode(snap))).needs_keyframe
        assert np.array_equal(fresh.cells, grown)


def test_corrupt_tile_leaves_the_grid_intact_and_asks_for_a_keyframe() -> None:
    enc = MapStreamEncoder()
    cells = np.full((128, 128), 1, np.uint8)
    dec = MapStreamDecoder()
    key = enc.encode(cells, res_m=0.05, origin_xy_m=(0.0, 0.0))
    assert key is not None and dec.apply(key).applied
    before = dec.cells.copy()
    cells[5, 5] = 2
    delta = enc.encode(cells, res_m=0.05, origin_xy_m=(0.0, 0.0))
    assert delta is not None
    bad_tile = delta.tiles[0].model_copy(update={"png": b"\x89PNG garbage"})
    res = dec.apply(delta.model_copy(update={"tiles": [bad_tile]}))
    assert res.needs_keyframe and "PNG" in res.reason and np.array_equal(dec.cells, before)
    wrong_size = messages.MapTile(
        layer="cells", ti=0, tj=0, png=codec.encode_tile(np.zeros((8, 8), np.uint8))
    )
    res = dec.apply(delta.model_copy(update={"tiles": [wrong_size], "seq": delta.seq + 1}))
    assert res.needs_keyframe and np.array_equal(dec.cells, before)
    broken_key = key.model_copy(update={"tiles": [bad_tile], "seq": 99})
    assert not dec.apply(broken_key).applied and np.array_equal(dec.cells, before)


def test_encoder_rejects_bad_layers_with_the_expected_shape() -> None:
    import pytest

    enc = MapStreamEncoder()
    with pytest.raises(ValueError, match=r"uint8 array of shape \(H, W\)"):
        enc.encode(np.zeros((4, 4), np.int8), res_m=0.05, origin_xy_m=(0, 0))
    with pytest.raises(ValueError, match="expected"):
        enc.encode(np.zeros((4, 4), np.uint8), np.zeros((4, 5), np.uint8), res_m=0.05, origin_xy_m=(0, 0))
