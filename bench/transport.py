"""Transport benchmark: two processes on loopback, drnav bus against raw Zenoh in the same run.

    .venv/bin/python bench/transport.py [--quick] [--json out.json]
    .venv/bin/python bench/transport.py --sweep      # map stream bytes against the keyframe interval
    .venv/bin/python bench/transport.py --micro      # the bus's Python per message, no peer
    .venv/bin/python bench/transport.py --pin        # each process on its own CPU (Linux)

Measures
- RobotState round trip (publish -> peer's subscription -> peer re-publishes -> our subscription), and the same
  bytes through a raw Zenoh put/subscriber echo; p50/p99, one way = round trip / 2. Then, in a loop of its own
  against its own raw series, the raw echo plus only the codec (encode, peer decode + re-encode, decode), no
  bus: the floor of any bus whose messages are validated pydantic models.
- Request/reply (``bus.request`` against a raw ``session.get`` with the same payloads).
- MapUpdate keyframes and tile deltas for 480x480 and 2000x2000 grids: bytes, encode time, end-to-end latency
  (encode, send, peer decodes the PNG tiles into its grid, peer acks), and the raw Zenoh round trip of the same
  bytes.
- A synthetic exploration that grows its map: bytes/s of the tile-delta stream (with its periodic and growth
  keyframes) against sending a full frame every update. The peer rebuilds the grid and reports its checksum.
"""

from __future__ import annotations

import argparse
import json
import os
import queue
import socket
import subprocess
import sys
import time
import zlib
from collections.abc import Callable
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from transport import Bus, BusConfig, MapStreamDecoder, MapStreamEncoder, codec, messages  # noqa: E402
from transport.qos import CONGESTION, PRIORITY, QOS  # noqa: E402

A, B = "bench-a", "bench-b"  # our robot id, the peer's
RAW = "bench/raw"


def state_qos() -> dict:
    """The bus's QoS for ``state``: the raw ping and pong travel exactly as a RobotState does."""
    q = QOS["state"]
    return {
        "congestion_control": CONGESTION[q.congestion],
        "priority": PRIORITY[q.priority],
        "express": q.express,
    }


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


# ---------------------------------------------------------------- the peer process


def pin_cpus() -> tuple[int, int]:
    """Two CPUs this process may run on: ours and the peer's (``--pin``); SystemExit(2) if there are not two."""
    cpus = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
    if len(cpus) < 2:
        print(f"--pin needs two CPUs this process may use, found {len(cpus)}", file=sys.stderr)
        raise SystemExit(2)
    return cpus[0], cpus[1]


def child(port: int, cpu: int | None) -> int:
    if cpu is not None:  # before the session opens, so Zenoh's threads inherit it
        os.sched_setaffinity(0, {cpu})
    with Bus(BusConfig.agent(port)) as bus:
        raw = bus._session  # the raw baseline shares the same Zenoh session (and link)
        dec = MapStreamDecoder()

        def on_state(rid: str, msg: messages.WireMessage) -> None:
            # Echo the message as our own robot's: the delivered object is ours to change, and two
            # assignments cost ~0.3 µs where model_copy(update=...) costs ~1.1 µs (the raw echo forwards bytes).
            msg.seq, msg.robot_id = 0, ""
            bus.publish(B, msg)

        def on_map(rid: str, msg: messages.WireMessage) -> None:
            assert isinstance(msg, messages.MapUpdate)
            t0 = time.perf_counter()  # CLOCK_MONOTONIC: comparable across processes on one machine
            res = dec.apply(msg)
            apply_ms = (time.perf_counter() - t0) * 1e3
            crc = zlib.crc32(dec.cells.tobytes()) if dec.cells is not None else 0
            crc = zlib.crc32(dec.room.tobytes(), crc) if dec.room is not None else crc
            peer_ms = (time.perf_counter() - t0) * 1e3  # apply + the checksum, both outside the transport
            data = {"seq": msg.seq, "apply_ms": apply_ms, "peer_ms": peer_ms, "exact": not res.needs_keyframe}
            data["crc"] = crc
            data["t_recv"] = t0
            bus.publish(
                B, messages.MissionEvent(mission_id="bench", event="map-ack", status="exploring", data=data)
            )

        bus.subscribe(f"drnav/{A}/state", on_state, queue_size=1024, history=False)
        bus.subscribe(f"drnav/{A}/map", on_map, queue_size=1024, history=False)
        bus.serve(B, "estop", lambda req: messages.EStopReply(estop=req.engage))
        pong = raw.declare_publisher(f"{RAW}/pong", **state_qos())
        cpong = raw.declare_publisher(f"{RAW}/cpong", **state_qos())
        encode, decode = codec.encode, codec.decode

        def codec_echo(s) -> None:
            # the codec floor: decode and re-encode as the bus must, with none of its bookkeeping
            msg = decode(s.payload.to_bytes())
            msg.seq, msg.robot_id = 2, B
            cpong.put(encode(msg))

        subs = [
            raw.declare_subscriber(f"{RAW}/ping", lambda s: pong.put(s.payload.to_bytes())),
            raw.declare_subscriber(f"{RAW}/cping", codec_echo),
            raw.declare_subscriber(f"{RAW}/map", lambda s: pong.put(b"ack")),
        ]
        reply_bytes = codec.encode(messages.EStopReply(estop=True, robot_id=B, seq=1))

        def on_query(q) -> None:
            with q:
                q.payload.to_bytes()
                q.reply(q.key_expr, reply_bytes)

        subs.append(raw.declare_queryable(f"{RAW}/q", on_query))
        print("READY", flush=True)
        sys.stdin.readline()  # the parent closes our stdin when done
        for s in subs:
            s.undeclare()
    return 0


# ---------------------------------------------------------------- measurements


def pct(xs: list[float]) -> dict[str, float]:
    a = np.asarray(xs)
    return {"p50": float(np.percentile(a, 50)), "p99": float(np.percentile(a, 99)), "n": len(xs)}


class Echo:
    """Waits for the peer's answers: drnav messages and raw pongs."""

    def __init__(self, bus: Bus) -> None:
        self.states: queue.Queue = queue.Queue()
        self.acks: queue.Queue = queue.Queue()
        self.raw: queue.Queue = queue.Queue()
        bus.subscribe(f"drnav/{B}/state", lambda rid, m: self.states.put(time.perf_counter()), history=False)
        bus.subscribe(
            f"drnav/{B}/events", lambda rid, m: self.acks.put((time.perf_counter(), m)), history=False
        )
        self.codec: queue.Queue = queue.Queue()
        self._sub = bus._session.declare_subscriber(
            f"{RAW}/pong", lambda s: self.raw.put(time.perf_counter())
        )
        decode = codec.decode
        self._csub = bus._session.declare_subscriber(
            f"{RAW}/cpong", lambda s: (decode(s.payload.to_bytes()), self.codec.put(time.perf_counter()))
        )


def bench_state(bus: Bus, echo: Echo, n: int) -> dict:
    state = messages.RobotState(x_m=1.5, y_m=-2.0, yaw_rad=0.3, vx_mps=0.2, mode="exploring", mission_id="m-1",
                                mission_status="exploring", step=42, status_text="heading to frontier 2")  # fmt: skip
    payload = codec.encode(state.model_copy(update={"robot_id": A, "seq": 1}))
    ping = bus._session.declare_publisher(f"{RAW}/ping", **state_qos())
    cping = bus._session.declare_publisher(f"{RAW}/cping", **state_qos())

    def via_bus() -> float:
        bus.publish(A, state)
        return echo.states.get(timeout=5.0)

    def raw() -> float:
        ping.put(payload)
        return echo.raw.get(timeout=5.0)

    def codec_only() -> float:
        cping.put(codec.encode(state))  # what publish() must do at least: serialise
        return echo.codec.get(timeout=5.0)

    drnav_rtt, raw_rtt = paired_rtts_us(n, via_bus, raw)
    # The codec floor in a loop of its own, with its own raw baseline: interleaved with the bus it would warm
    # the codec's code for the bus's next round trip and flatter the bus.
    codec_rtt, raw2_rtt = paired_rtts_us(n, codec_only, raw)
    return {
        "bytes": len(payload),
        "drnav_rtt_us": pct(drnav_rtt),
        "raw_rtt_us": pct(raw_rtt),
        "raw_codec_rtt_us": pct(codec_rtt),
        "raw_codec_baseline_rtt_us": pct(raw2_rtt),
    }


def paired_rtts_us(
    n: int, first: Callable[[], float], second: Callable[[], float], warmup: int = 50
) -> tuple[list[float], list[float]]:
    """Round trips of two kinds, alternated so both see the same machine load; each callable sends and returns
    the ``perf_counter`` stamp of the answer's arrival. The first ``warmup`` pairs are not kept."""
    a, b = [], []
    for i in range(n + warmup):
        t0 = time.perf_counter()
        t1 = first()
        t2 = time.perf_counter()
        t3 = second()
        if i >= warmup:
            a.append((t1 - t0) * 1e6)
            b.append((t3 - t2) * 1e6)
    return a, b


def bench_request(bus: Bus, n: int) -> dict:
    req = messages.EStopRequest(engage=True)
    payload = codec.encode(req.model_copy(update={"robot_id": B, "seq": 1}))
    querier = bus._session.declare_querier(f"{RAW}/q", timeout=2.0)  # key resolved once, as the bus does
    drnav, raw = [], []
    for i in range(n + 20):
        t0 = time.perf_counter()
        bus.request(B, "estop", req, timeout_s=2.0)
        t1 = time.perf_counter()
        for reply in querier.get(payload=payload):
            codec.decode(reply.ok.payload.to_bytes())  # the raw side still has to parse what it got
            break  # the first reply, as bus.request takes it (not waiting for the query to finish)
        t2 = time.perf_counter()
        if i >= 20:
            drnav.append((t1 - t0) * 1e6)
            raw.append((t2 - t1) * 1e6)
    querier.undeclare()
    return {"drnav_rtt_us": pct(drnav), "raw_rtt_us": pct(raw)}


def synthetic_house(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """An explored n x n house: rooms of 3-6 m separated by walls with doors, unknown outside."""
    rng = np.random.default_rng(seed)
    cells = np.zeros((n, n), np.uint8)
    room = np.zeros((n, n), np.uint8)
    m = n // 10
    cells[m : n - m, m : n - m] = messages.MapCell.FREE
    xs = [m]
    while xs[-1] < n - m - 60:
        xs.append(xs[-1] + int(rng.integers(60, 120)))
    xs[-1] = n - m
    for k, (a, b) in enumerate(zip(xs[:-1], xs[1:], strict=True)):
        for q, (c, d) in enumerate(zip(xs[:-1], xs[1:], strict=True)):
            room[a:b, c:d] = (k * 3 + q) % 7 + 1
    for x in xs:
        cells[m : n - m, max(0, x - 2) : x + 2] = messages.MapCell.OBSTACLE
        cells[max(0, x - 2) : x + 2, m : n - m] = messages.MapCell.OBSTACLE
    for a in xs[:-1]:  # doors
        for c in xs[:-1]:
            cells[a + 20 : a + 36, max(0, c - 2) : c + 2] = messages.MapCell.FREE
            cells[max(0, a - 2) : a + 2, c + 20 : c + 36] = messages.MapCell.FREE
    room[cells == 0] = 0
    return cells, room


def send_map(bus: Bus, echo: Echo, upd: messages.MapUpdate) -> tuple[float, dict]:
    t0 = time.perf_counter()
    bus.publish(A, upd)
    while True:
        t1, ack = echo.acks.get(timeout=30.0)
        if ack.data["seq"] == upd.seq:
            ack.data["one_way_ms"] = (ack.data["t_recv"] - t0) * 1e3
            return (t1 - t0) * 1e3, ack.data


def raw_roundtrip_ms(bus: Bus, echo: Echo, data: bytes, reps: int) -> float:
    pub = bus._session.declare_publisher(f"{RAW}/map")
    out = []
    for _ in range(reps):
        t0 = time.perf_counter()
        pub.put(data)
        t1 = echo.raw.get(timeout=30.0)
        out.append((t1 - t0) * 1e3)
    pub.undeclare()
    return float(np.median(out))


def bench_map(bus: Bus, echo: Echo, n: int, reps: int) -> dict:
    cells, room = synthetic_house(n, seed=n)
    rng = np.random.default_rng(1)
    enc = MapStreamEncoder(keyframe_interval_s=1e9)
    labels = ["Kitchen", "LivingRoom", "Bedroom", "Bathroom", "Office", "DiningRoom", "Hallway"]
    out: dict = {"grid": f"{n}x{n}"}
    for kind in ("keyframe", "delta"):
        enc_ms, e2e_ms, apply_ms, peer_ms, one_way, sizes, frames = [], [], [], [], [], [], []
        for _ in range(reps):
            if kind == "delta":  # a sensor sweep: a 3 m disc around a random point becomes explored
                ci, cj = rng.integers(70, n - 70, 2)
                yy, xx = np.ogrid[:n, :n]
                disc = (yy - ci) ** 2 + (xx - cj) ** 2 <= 60**2
                cells[disc & (cells == messages.MapCell.FREE)] = messages.MapCell.VISITED
                cells[ci, cj - 30 : cj + 30] = messages.MapCell.OBSTACLE
            else:
                enc.request_keyframe()
            t0 = time.perf_counter()
            upd = enc.encode(
                cells, room, res_m=0.05, origin_xy_m=(-n * 0.025, -n * 0.025), room_labels=labels
            )
            enc_ms.append((time.perf_counter() - t0) * 1e3)
            assert upd is not None and upd.kind == kind
            frame = codec.encode(upd.model_copy(update={"robot_id": A}))
            sizes.append(len(frame))
            frames.append(frame)
            lat, ack = send_map(bus, echo, upd)
            assert ack["exact"] and ack["crc"] == zlib.crc32(room.tobytes(), zlib.crc32(cells.tobytes()))
            e2e_ms.append(lat + enc_ms[-1])
            apply_ms.append(ack["apply_ms"])
            peer_ms.append(ack["peer_ms"])
            one_way.append(ack["one_way_ms"])
        raw_ms = raw_roundtrip_ms(bus, echo, frames[len(frames) // 2], reps)
        transfer = float(np.median(np.array(e2e_ms) - np.array(enc_ms) - np.array(peer_ms)))
        out[kind] = {
            "bytes": int(np.median(sizes)),
            "tiles": len(upd.tiles),
            "encode_ms": float(np.median(enc_ms)),
            "peer_apply_ms": float(np.median(apply_ms)),
            "e2e_ms": float(np.median(e2e_ms)),
            "transfer_ms": transfer,
            "one_way_ms": float(np.median(one_way)),
            "raw_same_bytes_ms": raw_ms,
        }
    out["raw_grid_bytes"] = 2 * n * n
    return out


def bench_exploration(
    bus: Bus | None,
    echo: Echo | None,
    steps: int,
    rate_hz: float = 5.0,
    keyframe_interval_s: float | None = None,
) -> dict:
    """A robot explores a 40 m house at 0.05 m; the map starts small and grows by 64-cell chunks.

    With ``bus=None`` only the bytes are counted (nothing is sent; ``peer_exact`` is then None).
    """
    world_cells, world_room = synthetic_house(800, seed=7)
    res, chunk = 0.05, 64
    t = [0.0]
    kw = {} if keyframe_interval_s is None else {"keyframe_interval_s": keyframe_interval_s}
    enc = MapStreamEncoder(clock=lambda: t[0], **kw)  # the default keyframe interval unless given
    full = MapStreamEncoder(keyframe_interval_s=0.0, clock=lambda: t[0])
    known = np.zeros_like(world_cells)
    known_room = np.zeros_like(world_room)
    lo, hi = np.array([336, 336]), np.array([464, 464])  # the map's window onto the world, cells
    pos, heading = np.array([400.0, 400.0]), 0.0
    rng = np.random.default_rng(3)
    yy, xx = np.mgrid[-60:61, -60:61]
    r2 = yy**2 + xx**2
    delta_bytes, full_bytes, keyframes, growths = 0, 0, 0, 0
    for k in range(steps):
        t[0] = k / rate_hz
        # Move 0.25 m, turning away from obstacles and now and then at random.
        for _ in range(8):
            nxt = pos + 5.0 * np.array([np.sin(heading), np.cos(heading)])
            i, j = int(nxt[0]), int(nxt[1])
            if 85 < i < 715 and 85 < j < 715 and world_cells[i, j] == messages.MapCell.FREE:
                pos = nxt
                break
            heading += rng.uniform(0.5, 2.5)
        if rng.random() < 0.05:
            heading += rng.uniform(-1.0, 1.0)
        # Sense a 79-degree wedge of 3 m in front of the robot.
        ang = np.arctan2(yy, xx) - (np.pi / 2 - heading)
        ang = (ang + np.pi) % (2 * np.pi) - np.pi
        wedge = (r2 <= 60**2) & (np.abs(ang) <= np.radians(39.5))
        ci, cj = int(pos[0]), int(pos[1])
        sl = (slice(ci - 60, ci + 61), slice(cj - 60, cj + 61))
        known[sl][wedge] = world_cells[sl][wedge]
        known_room[sl][wedge] = world_room[sl][wedge]
        known[ci - 2 : ci + 3, cj - 2 : cj + 3] = messages.MapCell.VISITED
        # Grow the map window by whole chunks when the sensing nears its edge.
        new_lo = np.minimum(lo, ((np.array([ci, cj]) - 61) // chunk) * chunk)
        new_hi = np.maximum(hi, (-(-(np.array([ci, cj]) + 62) // chunk)) * chunk)
        if (new_lo != lo).any() or (new_hi != hi).any():
            growths += 1
            lo, hi = new_lo, new_hi
        win = (slice(lo[0], hi[0]), slice(lo[1], hi[1]))
        cells, room = known[win], known_room[win]
        origin = (float(lo[1] * res - 20.0), float(lo[0] * res - 20.0))
        upd = enc.encode(cells, room, res_m=res, origin_xy_m=origin, room_labels=["Kitchen"] * 7)
        ful = full.encode(cells, room, res_m=res, origin_xy_m=origin, room_labels=["Kitchen"] * 7)
        assert ful is not None
        full_bytes += len(codec.encode(ful))
        if upd is None:
            continue
        keyframes += upd.kind == "keyframe"
        delta_bytes += len(codec.encode(upd.model_copy(update={"robot_id": A})))
        if bus is not None and echo is not None:
            _, ack = send_map(bus, echo, upd)
    crc = zlib.crc32(room.tobytes(), zlib.crc32(cells.tobytes()))
    exact = None if bus is None else bool(ack["exact"] and ack["crc"] == crc)
    dur_s = steps / rate_hz
    return {
        "steps": steps,
        "rate_hz": rate_hz,
        "keyframe_interval_s": enc.keyframe_interval_s,
        "final_grid": f"{cells.shape[0]}x{cells.shape[1]}",
        "growths": growths,
        "keyframes": keyframes,
        "delta_stream_Bps": delta_bytes / dur_s,
        "full_frames_Bps": full_bytes / dur_s,
        "ratio": delta_bytes / full_bytes,
        "peer_exact": exact,
    }


# ---------------------------------------------------------------- report


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--child", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--child-cpu", type=int, help=argparse.SUPPRESS)
    ap.add_argument(
        "--pin",
        action="store_true",
        help="run this process and the peer each on its own CPU (fewer migrations: lower, steadier latency)",
    )
    ap.add_argument("--quick", action="store_true", help="fewer repetitions (a few seconds)")
    ap.add_argument("--json", type=Path, help="also write the JSON results here")
    ap.add_argument(
        "--micro", action="store_true", help="only the bus's Python per message, in one process (no peer)"
    )
    ap.add_argument(
        "--sweep",
        action="store_true",
        help="only the exploration's bytes at several keyframe intervals (no peer, no timing)",
    )
    args = ap.parse_args()
    if args.child is not None:
        return child(args.child, args.child_cpu)
    if args.sweep:
        return sweep(150 if args.quick else 600)
    if args.micro:
        m = micro(2000 if args.quick else 20000)
        print("\n| per message, in process | hot | cold caches |\n|---|---|---|")
        for name, d in m.items():
            print(f"| {name} | {d['hot_us']:.2f} µs | {d['cold_us']:.2f} µs |")
        print("\n" + json.dumps(m))
        return 0
    n_state, n_req, reps, steps = (300, 100, 3, 150) if args.quick else (2000, 500, 15, 600)
    cmd = [sys.executable, __file__, "--child", str(port := free_port())]
    pinned = ""
    if args.pin:
        ours, peer = pin_cpus()
        os.sched_setaffinity(0, {ours})
        cmd += ["--child-cpu", str(peer)]
        pinned = f", pinned to CPUs {ours} and {peer}"
    with Bus(BusConfig.server(port)) as bus:
        proc = subprocess.Popen(
            cmd,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
        )
        try:
            assert proc.stdout is not None and proc.stdout.readline().strip() == "READY", "peer did not start"
            echo = Echo(bus)
            time.sleep(0.5)
            results = {
                "machine": f"{os.cpu_count()}-core shared CPU, no GPU; loopback, two processes{pinned}",
                "state": bench_state(bus, echo, n_state),
                "request": bench_request(bus, n_req),
                "map": [bench_map(bus, echo, 480, reps), bench_map(bus, echo, 2000, max(3, reps // 2))],
                "exploration": bench_exploration(bus, echo, steps),
            }
        finally:
            if proc.stdin:
                proc.stdin.close()
            proc.wait(10.0)
            if proc.stdout:
                proc.stdout.close()
    report(results)
    if args.json:
        args.json.write_text(json.dumps(results, indent=2))
    return 0


class _NoPut:
    """Stands in for a Zenoh publisher, so ``publish`` is timed without the put itself."""

    def put(self, data: bytes) -> None:
        pass


class _Sample:
    """What the bus's sample callback reads from a Zenoh sample: kind, key and payload."""

    def __init__(self, kind: object, key: str, data: bytes) -> None:
        self.kind, self.key_expr, self.payload = kind, key, self
        self._data = data

    def __len__(self) -> int:
        return len(self._data)

    def to_bytes(self) -> bytes:
        return self._data


def micro(n: int) -> dict:
    """The bus's Python per message, in one process with the Zenoh calls left out (put and delivery):
    hot (a tight loop, best of 5) and cold (the CPU caches flushed before each call, median), µs."""
    with Bus(BusConfig()) as bus:
        real = bus._session
        probe: list = []
        sub = real.declare_subscriber("bench/probe", probe.append)
        real.put("bench/probe", b"x")
        deadline = time.monotonic() + 2.0
        while not probe and time.monotonic() < deadline:
            time.sleep(0.001)
        sub.undeclare()
        kind = probe[0].kind  # a real SampleKind.PUT, without importing zenoh here
        state = messages.RobotState(x_m=1.5, y_m=-2.0, yaw_rad=0.3, vx_mps=0.2, mode="exploring", mission_id="m-1",
                                    mission_status="exploring", step=42, status_text="heading to frontier 2")  # fmt: skip
        bus.publish(A, state)
        for route in bus._routes.values():
            route.pub = _NoPut()
        captured: list = []

        class Capture:  # records the sample callback the bus declares
            def __getattr__(self, name: str) -> object:
                return getattr(real, name)

            def declare_subscriber(self, key: str, cb: object, *a: object, **kw: object) -> object:
                captured.append(cb)
                return real.declare_subscriber(key, cb, *a, **kw)

        bus._session = Capture()
        bus.subscribe(f"drnav/{A}/state", lambda rid, m: None, history=False)
        bus._session = real
        on_sample = captured[0]
        frame = codec.encode(state.model_copy(update={"robot_id": A, "seq": 1}))
        sample = _Sample(kind, f"drnav/{A}/state", frame)
        for _ in range(100):  # past the inline probation
            on_sample(sample)
        time.sleep(0.1)
        fns = {
            "codec.encode": lambda: codec.encode(state),
            "codec.decode": lambda: codec.decode(frame),
            "publish (no put)": lambda: bus.publish(A, state),
            "receive (sample to callback)": lambda: on_sample(sample),
        }
        out: dict = {}
        junk = np.ones(16 << 20, np.uint8)  # bigger than the caches
        for name, f in fns.items():
            best = float("inf")
            for _ in range(5):
                t0 = time.perf_counter()
                for _ in range(n):
                    f()
                best = min(best, (time.perf_counter() - t0) / n * 1e6)
            cold = []
            for _ in range(max(200, n // 10)):
                junk.sum()
                t0 = time.perf_counter()
                f()
                cold.append((time.perf_counter() - t0) * 1e6)
            out[name] = {"hot_us": best, "cold_us": float(np.median(cold))}
    return out


def sweep(steps: int) -> int:
    """Delta stream / full frames of the exploration against the periodic keyframe interval."""
    print("\n| keyframe interval | keyframes | delta stream | full frames | ratio |")
    print("|---|---|---|---|---|")
    for interval in (10.0, 20.0, 30.0, 60.0, float("inf")):
        e = bench_exploration(None, None, steps, keyframe_interval_s=interval)
        print(
            f"| {interval:g} s | {e['keyframes']} | {e['delta_stream_Bps'] / 1e3:.2f} kB/s | "
            f"{e['full_frames_Bps'] / 1e3:.1f} kB/s | {100 * e['ratio']:.2f}% |"
        )
    return 0


def report(r: dict) -> None:
    s, q = r["state"], r["request"]
    print(f"\ndrnav transport benchmark ({r['machine']})\n")
    print("| measurement | drnav bus | raw zenoh, same bytes | ratio |")
    print("|---|---|---|---|")
    for name, d in (("RobotState round trip", s), ("request/reply round trip", q)):
        for p in ("p50", "p99"):
            a, b = d["drnav_rtt_us"][p], d["raw_rtt_us"][p]
            print(f"| {name} {p} | {a:.0f} µs | {b:.0f} µs | {a / b:.2f}× |")
    a, b = s["drnav_rtt_us"]["p50"] / 2, s["raw_rtt_us"]["p50"] / 2
    print(f"| RobotState one way p50 (RTT/2), {s['bytes']} B | {a:.0f} µs | {b:.0f} µs | {a / b:.2f}× |")
    if "raw_codec_rtt_us" in s:  # the floor: raw Zenoh plus only the codec's encode and decode at every hop
        for p in ("p50", "p99"):
            a, b = s["raw_codec_rtt_us"][p], s["raw_codec_baseline_rtt_us"][p]
            print(f"| raw zenoh + codec only (no bus) {p} | {a:.0f} µs | {b:.0f} µs | {a / b:.2f}× |")
    print(
        "\n| map update | bytes | tiles | encode | publish to peer callback | peer decode+apply "
        "| end to end, acked | bus part of it | raw zenoh RTT, same bytes |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for m in r["map"]:
        for kind in ("keyframe", "delta"):
            d = m[kind]
            print(
                f"| {m['grid']} {kind} | {d['bytes']:,} | {d['tiles']} | {d['encode_ms']:.1f} ms | "
                f"{d['one_way_ms']:.2f} ms | {d['peer_apply_ms']:.1f} ms | {d['e2e_ms']:.1f} ms | "
                f"{d['transfer_ms']:.2f} ms | {d['raw_same_bytes_ms']:.2f} ms |"
            )
    e = r["exploration"]
    print(
        f"\nexploration ({e['steps']} updates at {e['rate_hz']:g} Hz, map grew {e['growths']}x to {e['final_grid']},"
        f" {e['keyframes']} keyframes, one per {e['keyframe_interval_s']:g} s): delta stream {e['delta_stream_Bps'] / 1e3:.1f} kB/s, full frames "
        f"{e['full_frames_Bps'] / 1e3:.1f} kB/s, ratio {100 * e['ratio']:.2f}% (goal < 10%); "
        f"peer grid exact: {e['peer_exact']}"
    )
    print("\n" + json.dumps(r))


if __name__ == "__main__":
    raise SystemExit(main())
