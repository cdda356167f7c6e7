"""The commonsense knowledge file: its shape, its independence from the simulator's tables, and the LLM backend."""

from __future__ import annotations

import ast
import json
import sys
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import numpy as np
import pytest

from agent.policy import (
    ROOM_TYPES,
    EscPolicy,
    KnowledgeFile,
    LLMConfig,
    LLMPriorSource,
    PolicyInput,
    PriorProvider,
    default_knowledge_path,
    norm_name,
)
from agent.sim.catalog import ROBOTHOR_TARGETS

REPO = Path(__file__).resolve().parents[2]
GENERATOR_TABLE = REPO / "agent" / "sim" / "data" / "placement_priors.json"


def test_knowledge_file_states_its_source_and_covers_the_targets():
    kb = KnowledgeFile()
    assert "household knowledge" in kb.source and "Not derived" in kb.source
    for t in ROBOTHOR_TARGETS:
        p = kb.lookup(t)
        assert p is not None and set(p.rooms) == set(ROOM_TYPES)
    assert kb.lookup("television").rooms["LivingRoom"] > kb.lookup("television").rooms["Bathroom"]
    assert kb.lookup("Espresso Machine").obj("counter") == pytest.approx(0.9)
    # symmetric co-occurrence: "a mug is near a kettle" tells where kettles are
    assert kb.lookup("Kettle").obj("Mug") is not None


def test_bad_knowledge_files_give_clear_errors(tmp_path):
    with pytest.raises(ValueError, match="not found"):
        KnowledgeFile(tmp_path / "nope.json")
    p = tmp_path / "bad.json"
    p.write_text('{"source": "x", "rooms": [], "object_room": {"Mug": {"Kitchen": 3}}, "object_object": {}}')
    with pytest.raises(ValueError, match=r"object_room\[Mug\]\[Kitchen\]"):
        KnowledgeFile(p)


def _leaves(doc: object, path: tuple[str, ...] = ()) -> dict[tuple[str, ...], float]:
    out: dict[tuple[str, ...], float] = {}
    if isinstance(doc, dict):
        for k, v in doc.items():
            out.update(_leaves(v, (*path, norm_name(str(k)))))
    elif isinstance(doc, list):
        for k, v in enumerate(doc):
            out.update(_leaves(v, (*path, str(k))))
    elif isinstance(doc, int | float) and not isinstance(doc, bool):
        out[path] = float(doc)
    return out


@pytest.mark.skipif(not GENERATOR_TABLE.exists(), reason="the simulator's placement table is not present")
def test_priors_are_not_the_generators_table():
    ours = json.loads(default_knowledge_path().read_text())
    theirs = json.loads(GENERATOR_TABLE.read_text())
    assert ours != theirs
    assert default_knowledge_path().read_bytes() != GENERATOR_TABLE.read_bytes()
    theirs_leaves = _leaves(theirs)
    # for every (object, room) belief of ours, look for a generator number filed under the same two names
    same = compared = 0
    for obj, rooms in ours["object_room"].items():
        for room, p in rooms.items():
            o, r = norm_name(obj), norm_name(room)
            hits = [v for k, v in theirs_leaves.items() if o in k and r in k]
            if hits:
                compared += 1
                same += any(abs(v - p) < 1e-9 for v in hits)
    assert compared == 0 or same / compared < 0.2, (same, compared)


def test_policy_never_opens_the_generators_table_nor_imports_the_sim():
    opened: list[str] = []
    recording = [True]

    def hook(event: str, args: tuple) -> None:
        if recording[0] and event == "open" and args and isinstance(args[0], str | bytes | Path):
            opened.append(str(args[0]))

    sys.addaudithook(hook)  # audit hooks cannot be removed; this one stops recording at the end
    try:
        from tests.policy.test_policy_psl import _two_frontier_map

        m, fr = _two_frontier_map()
        m.grid.add_layer("cat:Sofa", np.float32)[10:12, 10:12] = 0.9
        for target in ("Television", "Mug", "EspressoMachine", "unheard-of gadget"):
            EscPolicy(priors=PriorProvider()).rank(PolicyInput(m, fr, (0.0, 0.0), target))
    finally:
        recording[0] = False
    assert any(p.endswith("commonsense.json") for p in opened)
    assert not any("placement_priors" in p for p in opened)
    # and statically: no module of agent/policy (or agent/mapping) imports agent.sim or names that table
    for pkg in ("policy", "mapping"):
        for f in (REPO / "agent" / pkg).rglob("*.py"):
            src = f.read_text()
            assert "placement_priors" not in src, f
            for node in ast.walk(ast.parse(src)):
                if isinstance(node, ast.ImportFrom) and node.module:
                    assert not node.module.startswith("agent.sim"), f
                if isinstance(node, ast.Import):
                    assert not any(a.name.startswith("agent.sim") for a in node.names), f


class _ChatHandler(BaseHTTPRequestHandler):
    answers: dict[str, str] = {}
    seen: list[dict] = []

    def do_POST(self) -> None:  # noqa: N802 (http.server API)
        body = json.loads(self.rfile.read(int(self.headers["Content-Length"])))
        type(self).seen.append({"path": self.path, "body": body, "auth": self.headers.get("Authorization")})
        prompt = body["messages"][-1]["content"]
        text = next((a for k, a in self.answers.items() if k in prompt), "I do not know.")
        data = json.dumps(
            {
                "id": "x",
                "object": "chat.completion",
                "choices": [
                    {"index": 0, "message": {"role": "assistant", "content": text}, "finish_reason": "stop"}
                ],
            }
        ).encode()
        self.send_response(200)
        self.send_header("Content-Type", "application/json")
        self.send_header("Content-Length", str(len(data)))
        self.end_headers()
        self.wfile.write(data)

    def log_message(self, *args: object) -> None:
        pass


@pytest.fixture
def chat_server():
    _ChatHandler.seen = []
    _ChatHandler.answers = {
        "theremin": 'Sure:\n```json\n{"rooms": {"Living Room": 0.8, "office": 0.6, "Garage": 0.9},'
        ' "objects": {"Sofa": 0.4, "Shelving": 0.5}}\n```',
    }
    srv = ThreadingHTTPServer(("127.0.0.1", 0), _ChatHandler)
    th = threading.Thread(target=srv.serve_forever, daemon=True)
    th.start()
    yield f"http://127.0.0.1:{srv.server_address[1]}/v1"
    srv.shutdown()
    srv.server_close()
    th.join(timeout=5)


def test_llm_backend_asks_once_and_caches_on_disk(chat_server, tmp_path):
    cache = tmp_path / "llm_priors.json"
    src = LLMPriorSource(LLMConfig(base_url=chat_server, model="tiny", api_key="k", cache_path=cache))
    prov = PriorProvider([KnowledgeFile(), src])
    p = prov.get("theremin")
    assert p.source == "llm"
    assert p.rooms["LivingRoom"] == pytest.approx(0.8) and p.rooms["Office"] == pytest.approx(0.6)
    assert "Garage" not in p.rooms and p.rooms["Bathroom"] == pytest.approx(0.05)
    assert p.obj("shelving") == pytest.approx(0.5)
    assert _ChatHandler.seen[0]["path"] == "/v1/chat/completions"
    assert _ChatHandler.seen[0]["auth"] == "Bearer k"
    assert _ChatHandler.seen[0]["body"]["model"] == "tiny"
    # a file target never reaches the LLM
    assert prov.get("Mug").source == "file"
    assert len(_ChatHandler.seen) == 1
    # a fresh process reads the disk cache instead of asking again
    src2 = LLMPriorSource(LLMConfig(base_url=chat_server, model="tiny", cache_path=cache))
    assert src2.lookup("Theremin").rooms["LivingRoom"] == pytest.approx(0.8)
    assert src2.requests == 0 and len(_ChatHandler.seen) == 1


def test_llm_unusable_answers_and_dead_endpoints_fall_back_to_uniform(chat_server, tmp_path):
    src = LLMPriorSource(LLMConfig(base_url=chat_server, cache_path=tmp_path / "c.json"))
    prov = PriorProvider([KnowledgeFile(), src])
    assert prov.get("zither").source == "uniform"  # the server answers prose
    from tests.conftest import free_tcp_port

    dead = LLMPriorSource(LLMConfig(base_url=f"http://127.0.0.1:{free_tcp_port()}/v1", timeout_s=2.0))
    assert PriorProvider([dead]).get("theremin").source == "uniform"
    assert dead.requests == 1
