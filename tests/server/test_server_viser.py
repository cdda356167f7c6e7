"""The viser 3D view through the server's port: auth per WebSocket, and a viewer can never command from it.

These speak viser's own wire protocol through the relay (msgpack frames out, zstd+msgpack windows back), the
way its browser client does, so a crafted client is tested too, not just the panel a viewer is shown.
"""

from __future__ import annotations

import time

import msgspec
import pytest
import viser
import zstandard
from viser import _messages as vm
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

from .harness import OPERATOR_TOKEN, VIEWER_TOKEN, wait_for, wait_robot_online

PROTO = f"viser-v{viser.__version__}"


def _decode_window(frame: bytes) -> list[dict]:
    size = int.from_bytes(frame[:8], "little")
    csize = int.from_bytes(frame[8:16], "little")
    inner = zstandard.ZstdDecompressor().decompress(frame[16 : 16 + csize], max_output_size=size)
    return list(msgspec.msgpack.decode(inner)["messages"])


def _camera() -> bytes:
    msg = vm.ViewerCameraMessage(
        wxyz=(1.0, 0.0, 0.0, 0.0), position=(0.0, 0.0, 5.0), fov=1.0, near=0.01, far=100.0,
        image_height=480, image_width=640, look_at=(0.0, 0.0, 0.0), up_direction=(0.0, 0.0, 1.0),
    )  # fmt: skip
    return msgspec.msgpack.encode(msg.as_serializable_dict())


def _click(uuid: str) -> bytes:
    return msgspec.msgpack.encode(
        vm.GuiUpdateMessage(uuid=uuid, updates={"value": True}).as_serializable_dict()
    )


class ViserClient:
    """A headless viser client through the relay; ``view`` names the dashboard view it belongs to."""

    def __init__(self, url: str, token: str, view: str | None = None) -> None:
        self.ws = connect(
            url.replace("http://", "ws://") + "/viser" + (f"?view={view}" if view else ""),
            subprotocols=[PROTO],
            additional_headers={"Authorization": f"Bearer {token}"},
            open_timeout=10,
        )
        self.messages: list[dict] = []
        self.ws.send(_camera())  # viser counts a client as connected after its first camera message

    def pump(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            try:
                frame = self.ws.recv(timeout=0.2)
            except TimeoutError:
                continue
            if isinstance(frame, bytes):
                self.messages += _decode_window(frame)

    def buttons(self) -> dict[str, str]:
        return {m["props"]["label"]: m["uuid"] for m in self.messages if m["type"] == "GuiButtonMessage"}

    def markdown(self) -> str:
        return " ".join(m["props"]["_markdown"] for m in self.messages if m["type"] == "GuiMarkdownMessage")

    def look_at(self) -> tuple[float, float, float] | None:
        """The last camera look-at point the server sent (not the initial default), scene frame, metres."""
        sent = [m for m in self.messages if m["type"] == "SetCameraLookAtMessage" and not m.get("initial")]
        return tuple(sent[-1]["look_at"]) if sent else None

    def dropdown_value(self, label: str) -> str | None:
        """The current value of the panel's dropdown ``label`` (creation, then updates from the server)."""
        uuid, value = None, None
        for m in self.messages:
            if m["type"] == "GuiDropdownMessage" and m["props"]["label"] == label:
                uuid, value = m["uuid"], m["value"]
            elif m["type"] == "GuiUpdateMessage" and m["uuid"] == uuid and "value" in m["updates"]:
                value = m["updates"]["value"]
        return value

    def close(self) -> None:
        self.ws.close()


@pytest.fixture
def robot_up(server, agents):
    agents("robot-0")
    wait_robot_online(server, "robot-0")
    return server


def test_viser_websocket_needs_a_token(robot_up):
    with pytest.raises(InvalidStatus) as e:
        connect(robot_up.url.replace("http://", "ws://") + "/viser", subprotocols=[PROTO], open_timeout=5)
    assert e.value.response.status_code == 403


def test_viewer_gets_a_read_only_panel_and_its_clicks_never_reach_the_robot(robot_up):
    srv = robot_up
    op = ViserClient(srv.url, OPERATOR_TOKEN)
    viewer = ViserClient(srv.url, VIEWER_TOKEN)
    try:
        op.pump(2.0)
        viewer.pump(1.0)
        op_buttons = op.buttons()
        assert {"Find", "Cancel mission", "E-STOP", "Release e-stop"} <= set(op_buttons)
        assert "operator" in op.markdown()
        # The viewer's panel has no command at all.
        assert viewer.buttons() == {} and "viewer (read-only)" in viewer.markdown()
        # Even a crafted click on the operator's E-STOP, sent on the viewer's connection, does nothing.
        viewer.ws.send(_click(op_buttons["E-STOP"]))
        viewer.pump(1.5)
        with srv.client() as c:
            assert c.get("/api/v1/robots/robot-0").json()["estop"] is False
            assert (
                c.get("/api/v1/stats").json()["viser"]["viewer_messages_dropped"].get("GuiUpdateMessage") == 1
            )
            # The same click from the operator's connection engages it (so the crafted click was a real one).
            op.ws.send(_click(op_buttons["E-STOP"]))
            wait_for(lambda: c.get("/api/v1/robots/robot-0").json()["estop"], 5, what="e-stop from the GUI")
            op.ws.send(_click(op_buttons["Release e-stop"]))
            wait_for(
                lambda: not c.get("/api/v1/robots/robot-0").json()["estop"], 5, what="release from the GUI"
            )
    finally:
        op.close()
        viewer.close()


def test_scene_shows_the_robot_map_frontiers_and_path(robot_up):
    srv = robot_up
    with srv.client() as c:
        m = c.post("/api/v1/robots/robot-0/missions", json={"target": "Mug"}).json()
        wait_for(
            lambda: c.get(f"/api/v1/missions/{m['id']}").json()["status"] == "succeeded", 20, what="done"
        )
    client = ViserClient(srv.url, VIEWER_TOKEN)
    try:
        client.pump(2.0)
        names = {msg.get("name") for msg in client.messages if msg["type"].endswith("Message")}
        root = "/robots/robot-0"
        for part in ("map", "base", "camera", "frontiers", "path", "det/1", "det/2", "target"):
            assert f"{root}/{part}" in names, part
        kinds = {
            msg["name"]: msg["type"]
            for msg in client.messages
            if "name" in msg and not msg["type"].startswith(("Set", "Remove", "SceneNodeUpdate"))
        }
        assert kinds[f"{root}/map"] == "ImageMessage" and kinds[f"{root}/frontiers"] == "PointCloudMessage"
        assert (
            kinds[f"{root}/camera"] == "CameraFrustumMessage"
            and kinds[f"{root}/path"] == "LineSegmentsMessage"
        )
        # Proposal 1 was rejected (red) and proposal 2 confirmed (green).
        colors = {
            m["name"]: tuple(m["props"]["color"]) for m in client.messages if m["type"] == "IcosphereMessage"
        }
        assert colors[f"{root}/det/1"] == (230, 50, 50) and colors[f"{root}/det/2"] == (30, 200, 80)
    finally:
        client.close()
