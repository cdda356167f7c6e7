"""The inline fast path of subscription delivery keeps the guarantees of the worker thread."""

from __future__ import annotations

import threading
import time

from tests.transport._helpers import bus_pair, wait_until
from transport import messages
from transport.delivery import Worker


def _state(i: int) -> messages.RobotState:
    return messages.RobotState(x_m=0.0, y_m=0.0, yaw_rad=0.0, step=i)


def test_fast_callback_goes_inline_in_order(tcp_port: int) -> None:
    got: list[tuple[int, str]] = []
    with bus_pair(tcp_port) as (server, agent):
        server.subscribe(
            "drnav/sim-0/state",
            lambda rid, m: got.append((m.step, threading.current_thread().name)),
            history=False,
        )
        assert wait_until(lambda: bool(agent.publish("sim-0", _state(0))) and bool(got), 5.0)
        n0 = len(got)
        for i in range(1, 101):
            agent.publish("sim-0", _state(i))
            time.sleep(0.001)
        # State is a drop topic: on a starved machine Zenoh may drop the last puts at congestion. Go on
        # publishing, slower, until one from 100 on arrives; order and uniqueness are what is checked.
        step = 100
        deadline = time.monotonic() + 10.0
        while not (got and got[-1][0] >= 100) and time.monotonic() < deadline:
            step += 1
            agent.publish("sim-0", _state(step))
            wait_until(lambda: bool(got) and got[-1][0] >= 100, 0.05)
        assert got and got[-1][0] >= 100, got[-5:]
        assert len(got) - n0 >= 50, f"only {len(got) - n0} of the burst's 100 states arrived"
    steps = [s for s, _ in got[n0:]]
    assert steps == sorted(steps) and len(set(steps)) == len(steps)
    assert any(not name.startswith("drnav-sub") for _, name in got), "never delivered inline"


def test_request_from_a_callback_that_went_inline_does_not_deadlock(tcp_port: int) -> None:
    replies: list[float] = []
    asked: list[int] = []

    def on_state(rid: str, msg: messages.WireMessage) -> None:
        assert isinstance(msg, messages.RobotState)
        # Well after probation this callback runs inline on a Zenoh thread. ">=", once: state is a drop topic,
        # and on a starved machine Zenoh may drop step 60 itself at congestion.
        if msg.step >= 60 and not asked:
            asked.append(msg.step)
            t0 = time.monotonic()
            rep = server.request("sim-0", "estop", messages.EStopRequest(engage=True), timeout_s=2.0)
            assert rep.estop
            replies.append(time.monotonic() - t0)

    with bus_pair(tcp_port) as (server, agent):
        agent.serve("sim-0", "estop", lambda req: messages.EStopReply(estop=req.engage))
        seen: list[int] = []
        server.subscribe(
            "drnav/sim-0/state", lambda rid, m: (seen.append(m.step), on_state(rid, m)), history=False
        )
        assert wait_until(lambda: bool(agent.publish("sim-0", _state(0))) and bool(seen), 5.0)
        for i in range(1, 80):
            agent.publish("sim-0", _state(i))
            time.sleep(0.001)
        assert wait_until(lambda: bool(replies), 5.0)
    assert replies[0] < 1.0, f"request from a callback took {replies[0]:.2f} s"


def test_close_from_inside_an_inline_callback(tcp_port: int) -> None:
    got: list[int] = []
    with bus_pair(tcp_port) as (server, agent):
        holder: dict[str, object] = {}

        def cb(rid: str, msg: messages.WireMessage) -> None:
            assert isinstance(msg, messages.RobotState)
            got.append(msg.step)
            if msg.step == 50:
                holder["sub"].close()  # type: ignore[attr-defined]

        holder["sub"] = server.subscribe("drnav/sim-0/state", cb, history=False)
        assert wait_until(lambda: bool(agent.publish("sim-0", _state(0))) and bool(got), 5.0)
        for i in range(1, 80):
            agent.publish("sim-0", _state(i))
            time.sleep(0.001)
        time.sleep(0.3)
        assert got[-1] == 50
        server.close()  # returns promptly
    assert server.closed


def test_slow_callback_is_moved_back_to_the_thread() -> None:
    names: list[str] = []
    delay = [0.0]

    def handle(item: int) -> None:
        names.append(threading.current_thread().name)
        time.sleep(delay[0])

    w = Worker("drnav-sub:test", 8, handle, lambda item: None)
    try:
        # Push until a delivery runs inline. On a starved machine a delivery can take longer than
        # INLINE_MAX_S by preemption alone, which restarts probation, so the count is bounded, not exact.
        me = threading.current_thread().name
        for i in range(500):
            w.push(i, droppable=True)
            assert wait_until(lambda n=i + 1: len(names) == n, 2.0)
            if names[-1] == me:
                break
        assert names[-1] == me, "never went inline"  # went inline
        assert names[: Worker.PROBATION] == ["drnav-sub:test"] * Worker.PROBATION  # not before probation
        n = len(names)
        delay[0] = 2 * Worker.INLINE_MAX_S
        w.push(99, droppable=True)  # inline, but slow
        delay[0] = 0.0
        w.push(100, droppable=True)
        assert wait_until(lambda: len(names) == n + 2, 2.0)
        assert names[-1] == "drnav-sub:test"  # back on the worker thread
    finally:
        w.stop(1.0)


def test_publish_returns_a_copy_with_the_header_filled_in(tcp_port: int) -> None:
    got: list[messages.WireMessage] = []
    with bus_pair(tcp_port) as (server, agent):
        server.subscribe("drnav/sim-0/frontiers", lambda rid, m: got.append(m), history=False)
        fr = messages.Frontiers(frontiers=[messages.Frontier(x_m=1.0, y_m=2.0, size_cells=3, score=0.5)])
        assert wait_until(lambda: bool(agent.publish("sim-0", fr)) and bool(got), 5.0)
        sent = agent.publish("sim-0", fr)
        assert sent is not None and sent is not fr
        assert fr.seq == 0 and fr.robot_id == ""  # the caller's message is untouched
        assert sent == fr.model_copy(update={"robot_id": "sim-0", "seq": sent.seq})
        assert sent.model_fields_set == fr.model_fields_set | {"robot_id", "seq"}
        assert wait_until(lambda: got[-1].seq == sent.seq, 5.0)
        assert got[-1] == sent
        sent.seq = 99  # still a normal, assignable model
        assert sent.seq == 99


def test_callback_publishing_to_its_own_key_in_process_neither_recurses_nor_deadlocks(tcp_port: int) -> None:
    steps: list[int] = []
    with bus_pair(tcp_port) as (server, _agent):

        def cb(rid: str, msg: messages.WireMessage) -> None:
            assert isinstance(msg, messages.RobotState)
            steps.append(msg.step)
            if msg.step < 200:  # the session delivers its own put at once: same key, same subscription
                server.publish("sim-0", _state(msg.step + 1))

        server.subscribe("drnav/sim-0/state", cb, history=False)
        server.publish("sim-0", _state(0))
        assert wait_until(lambda: len(steps) == 201, 5.0), len(steps)
    assert steps == list(range(201))
