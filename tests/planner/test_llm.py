"""LLMPlanner through the real ``openai`` client against a real local chat server.

Every test talks HTTP to ``tests.planner.chat_server.ChatServer`` on 127.0.0.1; nothing else is
reached. Replies are scripted, so every test is deterministic.
"""

from __future__ import annotations

import base64
import copy
import io
import json
import logging
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from stepstl.compiler import check_consistency, compile_plan
from stepstl.errors import LLMError, PlannerError
from stepstl.planner import PlanRequest, RecallContext, make_planner
from stepstl.planner.llm import ChatCache, LLMConfig, LLMPlanner, llm_consistency_check
from stepstl.planner.llm.prompt import strip_fences
from stepstl.runtime.records import Event, EventKind, Feedback, HistoryRecord, Reason
from stepstl.skills import default_catalog
from stepstl.spec import TaskSpec, validate
from stepstl.world import tabletop_scene

from .chat_server import ChatServer, hang, raw, status

ROOT = Path(__file__).resolve().parents[2]
SPEC = json.loads((ROOT / "examples/specs/red_cube_left_of_mug.json").read_text())
INSTRUCTION = SPEC["instruction"]
SENTINEL = "sk-SENTINEL-7f3a9c-never-show-me"


@pytest.fixture
def server():
    with ChatServer() as srv:
        yield srv


@pytest.fixture
def scene():
    return tabletop_scene()


@pytest.fixture
def request_(scene):
    return PlanRequest(INSTRUCTION, scene)


def make(server, **kw) -> LLMPlanner:
    options = {"model": "test-model", "base_url": server.base_url, "api_key": SENTINEL,
               "max_retries": 0, "timeout_s": 5.0}
    options.update(kw)
    return LLMPlanner(**options)


def with_(path: list, value, spec: dict | None = None) -> dict:
    """A copy of SPEC with the value at ``path`` replaced."""
    out = copy.deepcopy(SPEC if spec is None else spec)
    node = out
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    return out


def png_bytes(h: int = 4, w: int = 6) -> bytes:
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(np.full((h, w, 3), 200, np.uint8)).save(buf, format="PNG")
    return buf.getvalue()


# --- one good round ---------------------------------------------------------------------------


def test_good_reply_gives_the_valid_spec(server, request_, scene):
    server.script(json.dumps(SPEC))
    with make(server) as planner:
        spec = planner.plan(request_)
    assert isinstance(spec, TaskSpec)
    assert spec == TaskSpec.model_validate(SPEC)
    assert validate(spec, default_catalog(), scene) == []
    assert len(server.requests) == 1
    assert planner.last_exchange is not None and len(planner.last_exchange.rounds) == 1


def test_request_carries_schema_catalog_entities_and_rules(server, request_, scene):
    server.script(json.dumps(SPEC))
    make(server, seed=7).plan(request_)
    (got,) = server.requests
    assert got.path == "/v1/chat/completions"
    body = got.body
    assert body["model"] == "test-model" and body["temperature"] == 0 and body["seed"] == 7
    fmt = body["response_format"]
    assert fmt["type"] == "json_schema"
    assert fmt["json_schema"]["name"] == "task_spec" and fmt["json_schema"]["strict"] is False
    schema = fmt["json_schema"]["schema"]
    catalog = default_catalog()
    assert schema["$defs"]["Subtask"]["properties"]["skill"]["enum"] == list(catalog.names)
    enum = schema["$defs"]["Avoid"]["properties"]["applies_to"]["items"]["enum"]
    assert "obstacle" in enum and "stove" in enum
    assert [m["role"] for m in got.messages] == ["system", "user"]
    text = got.text()
    assert catalog.describe() in text
    for name in scene.names:
        assert name in text
    assert "| obstacle |" in text  # roles next to names
    assert "one subtask per atomic skill" in text.lower()
    assert "-y is toward the robot" in text
    assert INSTRUCTION in got.messages[1]["content"]
    assert got.images() == []


def test_plain_string_instruction_without_fences_or_with_fences():
    body = json.dumps(SPEC)
    assert strip_fences(f"```json\n{body}\n```") == body
    assert strip_fences(f"```\n{body}\n```") == body
    assert strip_fences(f"Here it is:\n```json\n{body}\n```\nDone.") == body
    assert strip_fences(body) == body


def test_fenced_reply_is_accepted(server, request_):
    server.script(f"```json\n{json.dumps(SPEC, indent=2)}\n```")
    assert make(server).plan(request_).subtasks[1].skill == "place"


@pytest.mark.parametrize("kind", ["bytes", "array"])
def test_image_goes_as_a_base64_image_url_part(server, scene, kind):
    image = png_bytes() if kind == "bytes" else np.zeros((5, 7, 3), np.uint8)
    server.script(json.dumps(SPEC))
    make(server, image_detail="low").plan(PlanRequest(INSTRUCTION, scene, image=image))
    (got,) = server.requests
    (part,) = got.images()
    assert part["detail"] == "low"
    prefix = "data:image/png;base64,"
    assert part["url"].startswith(prefix)
    data = base64.b64decode(part["url"][len(prefix):])
    from PIL import Image

    decoded = np.asarray(Image.open(io.BytesIO(data)))
    assert decoded.shape == ((4, 6, 3) if kind == "bytes" else (5, 7, 3))
    assert "attached image" in got.text()


def test_bad_image_is_rejected_before_any_request(server, scene):
    with pytest.raises(LLMError, match=r"\(H, W, 3\) uint8"):
        make(server).plan(PlanRequest(INSTRUCTION, scene, image=np.zeros((4, 4), np.float32)))
    with pytest.raises(LLMError, match="neither PNG nor JPEG"):
        make(server).plan(PlanRequest(INSTRUCTION, scene, image=b"GIF89a...."))
    assert server.requests == []


@pytest.mark.parametrize("structured, fmt", [("json_object", {"type": "json_object"}),
                                             ("none", None)])
def test_servers_without_schema_support_get_the_schema_in_the_prompt(
        server, request_, structured, fmt):
    server.script(json.dumps(SPEC))
    make(server, structured=structured).plan(request_)
    (got,) = server.requests
    assert got.body.get("response_format") == fmt
    assert "# Output schema" in got.text() and '"Subtask"' in got.text()


# --- repair rounds ----------------------------------------------------------------------------


def test_malformed_json_then_good_takes_two_rounds(server, request_):
    bad = '{"instruction": "x", "subtasks": [ {"skill": "pick",, }'
    server.script(bad, json.dumps(SPEC))
    planner = make(server)
    spec = planner.plan(request_)
    assert spec.subtasks[0].skill == "pick"
    assert len(server.requests) == 2
    second = server.requests[1].messages
    assert [m["role"] for m in second] == ["system", "user", "assistant", "user"]
    assert second[2]["content"] == bad
    assert "invalid_json" in second[3]["content"] and "not valid JSON" in second[3]["content"]
    assert "round 1 of at most 3" in second[3]["content"]
    rounds = planner.last_exchange.rounds
    assert [bool(r.issues) for r in rounds] == [True, False]
    assert "invalid_json" in planner.last_exchange.transcript()


@pytest.mark.parametrize("bad, code, word", [
    (with_(["subtasks", 0, "skill"], "grab"), "unknown_skill", "grab"),
    (with_(["subtasks", 0, "description"], 7), "schema", "wrong JSON type"),
    (with_(["subtasks", 0, "params", "object"], 5), "bad_parameter", "entity name"),
    (with_(["subtasks", 0, "params", "object"], "yellow_cube"), "unknown_entity", "yellow_cube"),
    (with_(["constraints", 0, "applies_to"], ["lava"]), "bad_applies_to", "lava"),
    (with_(["subtasks", 0, "constraints"], [{"kind": "time_window", "start": 9, "end": 3}]),
     "", "time"),
], ids=["unknown_skill", "wrong_type", "number_for_entity", "unknown_entity", "unknown_applies_to", "bad_window"])
def test_invalid_replies_are_repaired(server, request_, bad, code, word):
    server.script(json.dumps(bad), json.dumps(SPEC))
    spec = make(server).plan(request_)
    assert spec == TaskSpec.model_validate(SPEC)
    repair = server.requests[1].messages[-1]["content"]
    assert code in repair and word in repair
    assert "fix all of them" in repair or "issue found" in repair


def test_always_bad_raises_after_max_rounds(server, request_):
    bad = json.dumps(with_(["subtasks", 0, "skill"], "grab"))
    server.script(bad, bad, bad, bad)
    planner = make(server, max_rounds=3)
    with pytest.raises(PlannerError, match=r"(?s)in 3 rounds.*no skill named 'grab' \[unknown_skill\]"):
        planner.plan(request_)
    assert len(server.requests) == 3
    assert len(planner.last_exchange.rounds) == 3 and not planner.last_exchange.ok
    assert len(server.requests[2].messages) == 6  # system, user, then two repair pairs


def test_exchange_so_far_is_kept_when_the_endpoint_fails_mid_repair(server, request_):
    server.script("not json", status(500))
    planner = make(server)
    with pytest.raises(LLMError, match="HTTP 500"):
        planner.plan(request_)
    (only,) = planner.last_exchange.rounds
    assert only.reply == "not json" and only.issues[0].code == "invalid_json"


def test_paraphrased_instruction_is_restored_verbatim(server, request_):
    server.script(json.dumps(with_(["instruction"], "move the cube next to the mug")))
    assert make(server).plan(request_).instruction == INSTRUCTION


# --- transport failures -----------------------------------------------------------------------


def test_429_with_retry_after_is_retried_by_the_client(server, request_):
    server.script(status(429, retry_after="0"), json.dumps(SPEC))
    spec = make(server, max_retries=2).plan(request_)
    assert spec.subtasks[1].skill == "place"
    assert len(server.requests) == 2


def test_500_is_retried_then_succeeds(server, request_):
    server.script(status(500), json.dumps(SPEC))
    assert make(server, max_retries=1).plan(request_).subtasks[0].skill == "pick"
    assert len(server.requests) == 2


def test_persistent_429_gives_a_clean_llm_error(server, request_):
    server.script(status(429, retry_after="0"), status(429, retry_after="0"))
    with pytest.raises(LLMError, match=r"127\.0\.0\.1.*HTTP 429.*after 1 retry"):
        make(server, max_retries=1).plan(request_)
    assert len(server.requests) == 2


def test_timeout_gives_llm_error(server, request_):
    server.script(hang(3.0))
    with pytest.raises(LLMError, match=r"did not answer within 0\.3 s.*raise timeout_s"):
        make(server, timeout_s=0.3).plan(request_)


def test_unreachable_server_gives_llm_error(request_):
    with ChatServer() as srv:
        url = srv.base_url
    with pytest.raises(LLMError, match=r"could not connect.*OPENAI_BASE_URL"):
        LLMPlanner(model="m", base_url=url, api_key="none", max_retries=0,
                   timeout_s=2).plan(request_)


def test_bad_request_suggests_json_object_mode(server, request_):
    server.script(status(400, message="response_format json_schema not supported"))
    with pytest.raises(LLMError, match=r"HTTP 400.*structured='json_object'"):
        make(server).plan(request_)


def test_body_that_is_not_json_gives_llm_error(server, request_):
    server.script(raw(b"<html>oops</html>"))
    with pytest.raises(LLMError):
        make(server).plan(request_)


# --- record / replay --------------------------------------------------------------------------


def test_replay_miss_raises_and_sends_nothing(server, request_, tmp_path):
    planner = make(server, cache=ChatCache(tmp_path / "c", "replay"))
    with pytest.raises(LLMError, match=r"no recorded reply for request [0-9a-f]{64}.*replay cache") as e:
        planner.plan(request_)
    assert str(tmp_path / "c") in str(e.value)
    assert server.requests == []


def test_replay_needs_no_endpoint(tmp_path, request_, monkeypatch):
    for var in ("OPENAI_BASE_URL", "OPENAI_API_KEY"):
        monkeypatch.delenv(var, raising=False)
    planner = LLMPlanner(model="m", cache=ChatCache(tmp_path, "replay"))
    with pytest.raises(LLMError, match="no recorded reply"):
        planner.plan(request_)


def test_record_then_replay_gives_the_same_spec_without_requests(server, scene, tmp_path):
    request = PlanRequest(INSTRUCTION, scene, image=png_bytes())
    bad = json.dumps(with_(["subtasks", 0, "skill"], "grab"))
    server.script(bad, json.dumps(SPEC))
    recorded = make(server, cache=ChatCache(tmp_path, "record")).plan(request)
    assert len(server.requests) == 2
    assert len(list(tmp_path.glob("*.json"))) == 2  # one entry per round
    replayer = make(server, cache=ChatCache(tmp_path, "replay"))
    assert replayer.plan(request) == recorded
    assert len(server.requests) == 2
    assert all(r.cached for r in replayer.last_exchange.rounds)
    # a different image is a different request
    other = PlanRequest(INSTRUCTION, scene, image=png_bytes(8, 8))
    with pytest.raises(LLMError, match="no recorded reply"):
        replayer.plan(other)


def test_cache_files_hold_image_digests_not_images(server, scene, tmp_path):
    image = png_bytes()
    server.script(json.dumps(SPEC))
    make(server, cache=ChatCache(tmp_path, "auto")).plan(PlanRequest(INSTRUCTION, scene,
                                                                      image=image))
    (entry,) = tmp_path.glob("*.json")
    text = entry.read_text()
    assert base64.b64encode(image).decode() not in text
    assert "sha256:" in text
    data = json.loads(text)
    assert data["key"] == entry.stem and json.loads(data["reply"]) == SPEC
    assert list(tmp_path.glob(".*tmp")) == []  # no temporary files left behind


def test_auto_mode_calls_once_then_reuses(server, request_, tmp_path):
    server.script(json.dumps(SPEC))
    cache = ChatCache(tmp_path, "auto")
    first = make(server, cache=cache).plan(request_)
    second = make(server, cache=cache).plan(request_)
    assert first == second and len(server.requests) == 1


def test_key_changes_with_model_temperature_and_seed(server, request_, tmp_path):
    cache = ChatCache(tmp_path, "record")
    for kw in ({}, {"model": "other"}, {"temperature": 0.5}, {"seed": 3}):
        server.script(json.dumps(SPEC))
        make(server, cache=cache, **kw).plan(request_)
    assert len(list(tmp_path.glob("*.json"))) == 4


def test_recording_never_overwrites_a_different_reply_silently(server, request_, tmp_path):
    cache = ChatCache(tmp_path, "record")
    server.script(json.dumps(SPEC))
    make(server, cache=cache).plan(request_)
    server.script(json.dumps(SPEC, indent=2))  # same spec, different text
    with pytest.raises(LLMError, match="already holds a different reply"):
        make(server, cache=cache).plan(request_)
    (entry,) = tmp_path.glob("*.json")
    assert json.loads(entry.read_text())["reply"] == json.dumps(SPEC)
    server.script(json.dumps(SPEC, indent=2))
    make(server, cache=ChatCache(tmp_path, "record", overwrite=True)).plan(request_)
    assert json.loads(entry.read_text())["reply"] == json.dumps(SPEC, indent=2)


def test_bad_cache_mode_is_rejected(tmp_path):
    with pytest.raises(LLMError, match="'off', 'record', 'replay'"):
        ChatCache(tmp_path, "sometimes")
    with pytest.raises(LLMError, match="needs a directory"):
        ChatCache(None, "record")


# --- recall -----------------------------------------------------------------------------------


def recall_context(scene) -> RecallContext:
    previous = TaskSpec.model_validate(SPEC)
    plan = compile_plan(previous, default_catalog(), scene)
    clause = plan.subtasks[1].clauses[0]
    feedback = Feedback(
        reason=Reason.VIOLATION, subtask=1, description="put the red cube 8 cm left of the mug",
        constraint=clause, label="1.goal", rho_lo=-0.031, rho_hi=-0.0123, margin=-0.0123,
        threshold=0.0, step=212, local_step=40, signals={"x": -0.0123},
        robot={"ee_position": [0.1, 0.3, 0.1]}, scene=scene,
    )
    history = tuple(
        HistoryRecord(step=200 + k, time=(200 + k) * 0.02, subtask=1, local_step=28 + k,
                      description="place", executor="mpc", observation={"red_cube": (0, 0, 0, 0)},
                      robot={}, signals={}, robustness={"1.goal": (-0.03, 0.01 * k)},
                      events=(Event(EventKind.VIOLATION, 200 + k, 1, "fell below"),)
                      if k == 12 else ()).to_dict()
        for k in range(13)
    )
    return RecallContext(previous=previous, completed=1, feedback=feedback,
                         formulas=tuple(str(s.formula) for s in plan.subtasks), history=history)


def test_recall_prompt_carries_feedback_previous_spec_and_history(server, scene):
    recall = recall_context(scene)
    revised = {
        "instruction": INSTRUCTION,
        "subtasks": [with_(["subtasks", 1, "params", "offset"], ["-9 cm", 0, 0])["subtasks"][1]],
        "constraints": SPEC["constraints"],
        "revisions": [{"path": "$.subtasks[0].params.offset[0]", "old": "-8 cm", "new": "-9 cm",
                       "reason": "goal violated by 0.0123 m at step 212"}],
    }
    server.script(json.dumps(revised))
    spec = make(server).plan(PlanRequest(INSTRUCTION, scene, recall=recall))
    assert len(spec.subtasks) == 1 and spec.revisions[0].new == "-9 cm"
    text = server.requests[0].text()
    assert recall.feedback.text() in text
    assert recall.remaining().to_json() in text
    assert recall.formulas[1] in text
    assert '"margin": -0.0123' in text and "Scene at that step" in text
    assert '"step":212' in text and '"fell below"' in text
    # all L records summarized: robustness sampled at 8 steps, not 13 raw lines
    assert "13 records, steps 200..212" in text and "sampled at 8 of them" in text
    assert text.count('"robustness":{"1.goal"') == 8
    assert "return the remaining task only" in text.lower()
    assert "revisions" in text and "change only the parameters" in text.lower()
    assert '"observation"' not in text  # the excerpt is compact


def test_recall_without_feedback_still_shows_the_previous_spec(server, scene):
    recall = RecallContext(previous=TaskSpec.model_validate(SPEC))
    server.script(json.dumps(SPEC))
    make(server).plan(PlanRequest(INSTRUCTION, scene, recall=recall))
    text = server.requests[0].text()
    assert "failed validation" in text and recall.remaining().to_json() in text


def test_recall_after_every_subtask_completed(server, scene):
    recall = RecallContext(previous=TaskSpec.model_validate(SPEC), completed=2)
    server.script(json.dumps(SPEC))
    make(server).plan(PlanRequest(INSTRUCTION, scene, recall=recall))
    assert "every subtask of the previous specification completed" in server.requests[0].text()


# --- the key never leaks ----------------------------------------------------------------------


def test_api_key_never_leaks(server, request_, tmp_path, caplog):
    caplog.set_level(logging.DEBUG)
    cache = ChatCache(tmp_path, "record")
    server.script("not json", json.dumps(SPEC))
    planner = make(server, cache=cache)
    planner.plan(request_)
    errors = []
    server.script(status(401, message="bad key"))
    with pytest.raises(LLMError) as e401:
        make(server).plan(request_)
    errors.append(str(e401.value))
    server.script(hang(2.0))
    with pytest.raises(LLMError) as etime:
        make(server, timeout_s=0.2).plan(request_)
    errors.append(str(etime.value))
    with pytest.raises(PlannerError) as ebad:
        server.script("nope", "nope")
        make(server, max_rounds=2).plan(request_)
    errors.append(str(ebad.value))
    assert "rejected the API key" in errors[0]
    # the server did get it, so the test would see a leak if there were one
    assert any(SENTINEL in v for r in server.requests for v in r.headers.values())
    for text in errors:
        assert SENTINEL not in text
    assert SENTINEL not in caplog.text
    assert all(SENTINEL not in rec.getMessage() for rec in caplog.records)
    for path in tmp_path.rglob("*"):
        if path.is_file():
            assert SENTINEL not in path.read_text()
        assert SENTINEL not in path.name
    assert SENTINEL not in repr(planner) and SENTINEL not in repr(planner.config)
    assert SENTINEL not in repr(planner.client) and SENTINEL not in str(planner.config.describe())
    assert SENTINEL not in planner.last_exchange.transcript()


# --- configuration ----------------------------------------------------------------------------


def test_config_comes_from_env(monkeypatch, server, request_):
    monkeypatch.setenv("STEPSTL_LLM_MODEL", "env-model")
    monkeypatch.setenv("OPENAI_BASE_URL", server.base_url)
    monkeypatch.setenv("OPENAI_API_KEY", "none")
    planner = LLMPlanner(max_retries=0)
    assert (planner.config.model, planner.config.base_url) == ("env-model", server.base_url)
    server.script(json.dumps(SPEC))
    planner.plan(request_)
    assert server.requests[0].body["model"] == "env-model"
    assert LLMPlanner(model="explicit").config.model == "explicit"  # explicit beats env
    assert make_planner("llm", model="via-factory").config.model == "via-factory"


def test_missing_settings_name_the_env_var(monkeypatch):
    for var in ("STEPSTL_LLM_MODEL", "OPENAI_BASE_URL", "OPENAI_API_KEY"):
        monkeypatch.delenv(var, raising=False)
    with pytest.raises(LLMError, match="STEPSTL_LLM_MODEL"):
        LLMPlanner()
    with pytest.raises(LLMError, match="OPENAI_BASE_URL.*OPENAI_API_KEY"):
        LLMPlanner(model="m")
    with pytest.raises(LLMError, match=r"OPENAI_API_KEY.*any\s+string"):
        LLMPlanner(model="m", base_url="http://localhost:11434/v1")
    only_key = LLMPlanner(model="m", api_key="k")
    assert only_key.config.base_url == "https://api.openai.com/v1"


def test_bad_options_are_rejected():
    with pytest.raises(LLMError, match="unknown LLM option.*'modle'"):
        LLMPlanner(modle="m")
    with pytest.raises(LLMError, match="json_object"):
        LLMConfig(structured="xml")
    with pytest.raises(LLMError, match="max_rounds"):
        LLMConfig(max_rounds=0)


def test_config_object_and_overrides_combine(server):
    cfg = LLMConfig(model="a", base_url=server.base_url, api_key="none", max_rounds=5)
    planner = LLMPlanner(cfg, max_rounds=2)
    assert planner.config.max_rounds == 2 and planner.config.model == "a"
    assert planner.name == "llm"


# --- the LLM consistency check ----------------------------------------------------------------


def test_llm_consistency_check_turns_replies_into_issues(server, scene):
    plan = compile_plan(SPEC, default_catalog(), scene)
    server.script("```json\n{\"issues\": [{\"subtask\": 1, \"message\": \"the offset puts "
                  "the cube right of the mug\", \"hint\": \"use -x for left\"}, {\"subtask\": "
                  "9, \"message\": \"vague\"}]}\n```")
    check = llm_consistency_check(make(server))
    issues = check_consistency(plan, scene, extra_checks=[check])
    found = [i for i in issues if i.code == "llm_consistency"]
    assert len(found) == 2
    assert found[0].path == plan.subtasks[1].source
    assert "right of the mug" in found[0].message and found[0].hint == "use -x for left"
    assert found[1].path == "$"
    (got,) = server.requests
    assert got.body["response_format"]["json_schema"]["name"] == "consistency_review"
    text = got.text()
    for clause in plan.subtasks[1].clauses:
        assert clause.words in text and str(clause.formula) in text
        if clause.reading:
            assert clause.reading in text


def test_llm_consistency_check_repairs_then_gives_up(server, scene):
    plan = compile_plan(SPEC, default_catalog(), scene)
    server.script("no", '{"issues": []}')
    assert llm_consistency_check(make(server))(plan, scene) == []
    server.script("no", "still no")
    with pytest.raises(LLMError, match="consistency check failed.*2 rounds"):
        llm_consistency_check(make(server, max_rounds=2))(plan, scene)


def test_llm_consistency_check_from_a_config(server, scene):
    plan = compile_plan(SPEC, default_catalog(), scene)
    server.script('{"issues": []}')
    cfg = LLMConfig(model="m", base_url=server.base_url, api_key="none", max_retries=0)
    assert llm_consistency_check(cfg)(plan, scene) == []


# --- imports ----------------------------------------------------------------------------------


def test_importing_the_llm_planner_does_not_import_openai():
    code = ("import sys, stepstl.planner, stepstl.planner.llm; "
            "print('openai' in sys.modules, 'PIL' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False False"


def test_cli_plan_with_the_llm_planner_records_then_replays(server, tmp_path, monkeypatch, capsys):
    from stepstl.cli import main

    monkeypatch.setenv("OPENAI_API_KEY", SENTINEL)
    server.script(json.dumps(SPEC))
    cache = tmp_path / "cache"
    args = ["plan", INSTRUCTION, "--planner", "llm", "--model", "test-model", "--base-url",
            server.base_url, "--cache", str(cache), "--json"]
    assert main(args) == 0
    first = json.loads(capsys.readouterr().out)
    assert first["ok"] is True and len(server.requests) == 1
    assert first["formulas"][1].startswith("F[250,400]((at_offset.red_cube.pink_mug >= 0)")
    # replay: the same answer from the cache, and the server is not asked again
    assert main(args[:-1] + ["--cache-mode", "replay", "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == first
    assert len(server.requests) == 1
    assert SENTINEL not in "".join(p.read_text() for p in cache.rglob("*") if p.is_file())
