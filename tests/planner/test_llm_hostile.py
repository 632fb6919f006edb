"""Hostile and broken replies through the real ``openai`` client and the local chat server:
every one is a repair round or one clear LLMError, never a crash, a hang or a leaked key."""

from __future__ import annotations

import json
import logging
import time

import pytest

from stepstl.errors import LLMError, PlannerError
from stepstl.planner import PlanRequest
from stepstl.planner.llm import ChatCache
from stepstl.planner.llm.prompt import parse_json_reply

from .chat_server import raw, trickle
from .test_llm import INSTRUCTION, SENTINEL, SPEC, make, with_


@pytest.fixture
def request_(scene):
    return PlanRequest(INSTRUCTION, scene)


@pytest.fixture
def scene():
    from stepstl.world import tabletop_scene

    return tabletop_scene()


@pytest.fixture
def server():
    from .chat_server import ChatServer

    with ChatServer() as srv:
        yield srv


def completion(content) -> bytes:
    """A chat-completion body whose message content is ``content`` as is (any JSON type)."""
    return json.dumps({
        "id": "x", "object": "chat.completion", "created": 0, "model": "m",
        "choices": [{"index": 0, "finish_reason": "stop",
                     "message": {"role": "assistant", "content": content}}],
    }).encode()


def test_trickling_server_is_cut_off_by_the_total_deadline(server, request_):
    # one byte every 50 ms never stalls a read for 1 s, but the body takes ~15 s in all
    server.script(trickle(json.dumps(SPEC), every_s=0.05))
    start = time.monotonic()
    with pytest.raises(LLMError, match=r"did not answer within 1 s"):
        make(server, timeout_s=1.0).plan(request_)
    assert time.monotonic() - start < 4.0


@pytest.mark.parametrize("content", [42, ["a"], True], ids=["number", "list", "bool"])
def test_content_that_is_not_a_string_gets_a_repair_round(server, request_, content):
    server.script(raw(completion(content)), json.dumps(SPEC))
    planner = make(server)
    spec = planner.plan(request_)
    assert spec.instruction == INSTRUCTION
    assert len(planner.last_exchange.rounds) == 2
    assert planner.last_exchange.rounds[0].issues


def test_content_that_is_the_spec_object_itself_is_validated_like_its_text(server, request_):
    server.script(raw(completion(SPEC)))
    assert make(server).plan(request_).instruction == INSTRUCTION


@pytest.mark.parametrize("body, word", [
    ("[" * 3000 + "]" * 3000, "levels deep"),
    ('{"instruction": "x", "subtasks": [], "n": ' + "9" * 5000 + "}", "digits"),
    (json.dumps(with_(["subtasks", 1, "constraints", 0, "end"], "1e400 s")), "float range"),
    (json.dumps(with_(["subtasks", 1, "constraints", 0, "end"], 1e8)), "episode length"),
    (json.dumps(with_(["subtasks", 1, "constraints", 0, "end"], 10 ** 60)), "episode length"),
], ids=["deep", "huge-int", "1e400-window", "1e8-s", "60-digit-int"])
def test_malformed_replies_go_back_for_repair(server, request_, body, word):
    server.script(body.replace("1e400 s", "1e400 s"), json.dumps(SPEC))
    planner = make(server)
    planner.plan(request_)
    first = planner.last_exchange.rounds[0]
    assert first.issues and any(word in str(i) for i in first.issues)
    # and the repair prompt told the model about it
    assert word in server.requests[1].text()


def test_parse_json_reply_never_raises_on_non_text():
    for value in (None, 3, {"a": 1}, b"{}"):
        out, issue = parse_json_reply(value)
        assert out is None and issue.code == "invalid_json"


def test_a_reply_echoing_the_key_leaks_it_nowhere(server, request_, tmp_path, caplog):
    caplog.set_level(logging.DEBUG)
    echo = json.dumps(with_(["subtasks", 0, "description"], f"key {SENTINEL} Bearer abcdef12345"))
    bad = with_(["subtasks", 0, "skill"], f"pick {SENTINEL}")
    server.script(echo, json.dumps(bad), json.dumps(bad))
    planner = make(server, cache=ChatCache(tmp_path, "record"), max_rounds=2)
    spec = planner.plan(request_)
    assert SENTINEL not in spec.to_json() and "abcdef12345" not in spec.to_json()
    with pytest.raises(PlannerError) as exc:
        make(server, cache=ChatCache(tmp_path / "b", "record"), max_rounds=2).plan(request_)
    texts = [str(exc.value), repr(exc.value), planner.last_exchange.transcript(), caplog.text]
    texts += [p.read_text() for p in tmp_path.rglob("*.json")]
    assert len(texts) > 5
    for text in texts:
        assert SENTINEL not in text
        assert "abcdef12345" not in text
    assert any("[redacted]" in t for t in texts)


@pytest.mark.parametrize("content", [b"\xff\xfe\x00garbage", b"[" * 5000, b'["no reply"]',
                                     b'{"reply": 5}'],
                         ids=["binary", "deep", "list", "reply-not-text"])
def test_corrupted_cache_entry_is_an_llm_error_naming_the_file(tmp_path, request_, content):
    planner = make_replay(tmp_path, request_)
    entry = next(tmp_path.glob("*.json"))
    entry.write_bytes(content)
    with pytest.raises(LLMError, match=r"cache entry .*" + entry.name + r".*delete (the file|it)"):
        planner.plan(request_)


def make_replay(tmp_path, request_):
    from .chat_server import ChatServer

    with ChatServer() as srv:
        srv.script(json.dumps(SPEC))
        make(srv, cache=ChatCache(tmp_path, "record")).plan(request_)
    return make_offline(tmp_path)


def make_offline(tmp_path):
    from stepstl.planner.llm import LLMPlanner

    return LLMPlanner(model="test-model", cache=ChatCache(tmp_path, "replay"), env={})


def test_cache_folder_that_is_a_file_is_an_llm_error(server, request_, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    server.script(json.dumps(SPEC))
    with pytest.raises(LLMError, match=r"cannot write cache entry .*writable directory"):
        make(server, cache=ChatCache(blocker / "cache", "record")).plan(request_)
