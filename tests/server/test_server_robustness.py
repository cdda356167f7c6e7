"""The server against bad input from the bus and the command line, staleness, and late joining."""

from __future__ import annotations

import os
import signal
import subprocess
import sys

from .harness import REPO, AgentProcess, ServerProcess, _env, wait_for, wait_robot_online


def test_undecodable_bus_messages_are_dropped_counted_and_the_server_stays_up(server, agents):
    agents("robot-0", "--garbage")
    wait_robot_online(server, "robot-0")
    with server.client() as c:
        stats = wait_for(lambda: (s := c.get("/api/v1/stats").json())["bus"]["dropped_decode"] >= 5 and s, 10,
                         what="dropped payloads counted")  # fmt: skip
        assert stats["bus"]["decode_reasons"].get("invalid", 0) >= 5
        # Good messages from the same robot still flow, and the API answers.
        assert c.get("/healthz").status_code == 200
        r = c.get("/api/v1/robots/robot-0").json()
        assert r["online"] and r["pose"]["x"] == 1.0
        m = c.post("/api/v1/robots/robot-0/missions", json={"target": "Mug"})
        assert m.status_code == 201


def test_a_robot_that_stops_publishing_goes_stale_then_recovers(server, agents):
    a = agents("robot-0")
    wait_robot_online(server, "robot-0")
    with server.client() as c:
        os.killpg(a.proc.pid, signal.SIGSTOP)  # socket stays open: liveliness holds, state stops
        try:
            r = wait_for(
                lambda: (x := c.get("/api/v1/robots/robot-0").json())["stale"] and x, 6, what="stale"
            )
            assert r["online"] is True
        finally:
            os.killpg(a.proc.pid, signal.SIGCONT)
        wait_for(lambda: not c.get("/api/v1/robots/robot-0").json()["stale"], 6, what="fresh again")


def test_server_started_after_the_agent_catches_up(tmp_path):
    srv = ServerProcess(tmp_path, viser=False)
    # The agent connects to the server's endpoint and retries until the server is there.
    agent = AgentProcess(tmp_path, "robot-late", srv.zenoh_endpoint).start()
    try:
        import time

        time.sleep(1.5)
        srv.start()
        r = wait_robot_online(srv, "robot-late", timeout_s=20)
        assert r["pose"] == {"x": 1.0, "y": 1.0, "yaw": 0.0}
    finally:
        agent.stop()
        if srv.proc is not None:
            srv.stop()


def _server_cli(*args: str, env_extra: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    env = _env()
    env.update(env_extra or {})
    return subprocess.run(
        [sys.executable, "-m", "drnav_cli", "server", *args], cwd=REPO, env=env, capture_output=True, text=True,
        timeout=30,
    )  # fmt: skip


def test_non_loopback_bind_without_tokens_is_refused(tmp_path):
    r = _server_cli("--host", "0.0.0.0", "--db", str(tmp_path / "x.db"))
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and "drnav server: error:" in r.stderr and "without tokens" in r.stderr


def test_bad_tokens_file_and_bad_arguments_exit_2_with_one_line(tmp_path):
    bad = tmp_path / "tokens.txt"
    bad.write_text("admin sometoken123\n")
    r = _server_cli("--tokens", str(bad), "--db", str(tmp_path / "x.db"))
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "unknown role 'admin'" in r.stderr
    r = _server_cli("--tokens", str(tmp_path / "missing.txt"))
    assert r.returncode == 2 and "cannot read tokens file" in r.stderr
    r = _server_cli("--port", "notaport")
    assert r.returncode == 2 and r.stderr.count("\n") == 1
    r = _server_cli(env_extra={"DRNAV_TOKENS": "operator:short"})
    assert r.returncode == 2 and "too short" in r.stderr


def test_tokens_from_env_var(tmp_path):
    import httpx

    from tests.conftest import free_tcp_port

    env_token = "env-viewer-token-42"

    port, zport = free_tcp_port(), free_tcp_port()
    env = _env()
    env["DRNAV_TOKENS"] = f"viewer:{env_token}"
    p = subprocess.Popen(
        [sys.executable, "-m", "drnav_cli", "server", "--port", str(port), "--db", str(tmp_path / "e.db"),
         "--zenoh-listen", f"tcp/127.0.0.1:{zport}", "--no-viser", "--log-level", "warning"],
        cwd=REPO, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True,
    )  # fmt: skip
    try:
        url = f"http://127.0.0.1:{port}"

        def up():
            try:
                return httpx.get(url + "/healthz", timeout=1).status_code == 200
            except httpx.HTTPError:
                return False

        wait_for(up, 20, what="server up")
        h = {"Authorization": f"Bearer {env_token}"}
        assert httpx.get(url + "/api/v1/me", headers=h).json()["role"] == "viewer"
        assert httpx.post(url + "/api/v1/robots/x/estop", headers=h).status_code == 403
    finally:
        from .harness import stop_process

        stop_process(p)
