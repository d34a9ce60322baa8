"""Issue 14: LLM runs that cannot mislead (fallback reasons, preflight, secrets, non-OpenAI replies),
safe resumes and interrupts, defaults that fit the server, lean prompts, and the hybrid engine.

Logic is tested with the scripted provider and a scripted HTTP server on 127.0.0.1 (no model)."""

from __future__ import annotations

import csv
import json
import socket
import threading
import time
from pathlib import Path

import pytest
from typer.testing import CliRunner

from llm_support import ScriptedServer
from sort3d.bench.runner import BenchError, read_results, run_ground_bench
from sort3d.cli import app
from sort3d.engine import GroundingError, ground
from sort3d.llm.agent import ground_llm, tool_definitions
from sort3d.llm.config import LLMConfig, LLMConfigError, is_loopback_url, load_config
from sort3d.llm.provider import OpenAIProvider, PreflightError, ProviderError, TransientError
from sort3d.llm.testing import ScriptedProvider
from sort3d.scene.model import make_scene

FILTER_OK = [("text", '{"objects": ["chair", "door"]}'), ("text", '{"ids": [1, 2, 3]}')]
SECRET = "sk-live-0123456789abcdef"


@pytest.fixture
def scene():
    return make_scene("t", [
        dict(id=1, label="chair", center=[1.0, 1.0, 0.45], size=[0.5, 0.5, 0.9]),
        dict(id=2, label="chair", center=[3.0, 1.0, 0.45], size=[0.5, 0.5, 0.9]),
        dict(id=3, label="door", center=[3.5, 0.0, 1.0], size=[1.0, 0.1, 2.0]),
        dict(id=4, label="lamp", center=[0.0, 3.0, 1.0], size=[0.3, 0.3, 1.0]),
        dict(id=5, label="window", center=[0.0, 1.5, 1.5], size=[0.1, 1.0, 1.0]),
    ])


def cfg(**kw):
    base = dict(base_url="http://scripted.invalid/v1", model="scripted-model", backoff_base=0.0,
                max_agent_steps=4, max_retries=1)
    base.update(kw)
    return LLMConfig(**base)


def free_port() -> int:
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def Server(replies, repeat_last=False):  # noqa: N802 - reads as the class it builds
    """The shared scripted endpoint (``llm_support``); an exhausted script answers 500 with ``{}``."""
    return ScriptedServer(replies, repeat_last=repeat_last, exhausted=(500, "application/json", {}))


def completion(content="OK"):
    return (200, "application/json", {
        "id": "x", "object": "chat.completion", "created": 0, "model": "m",
        "choices": [{"index": 0, "message": {"role": "assistant", "content": content}, "finish_reason": "stop"}],
        "usage": {"prompt_tokens": 5, "completion_tokens": 1, "total_tokens": 6}})


def err(status, msg):
    return (status, "application/json", {"error": {"message": msg}})


def http_provider(url, **kw):
    pytest.importorskip("openai")
    base = dict(base_url=url, model="m", backoff_base=0, max_retries=0, timeout=10)
    base.update(kw)
    return OpenAIProvider(LLMConfig(**base))


# ------------------------------------------------------------------ §1 provider errors and preflight
@pytest.mark.parametrize("status,reason", [(401, "auth"), (403, "auth"), (404, "not_found")])
def test_preflight_refused_key_or_wrong_url_ends_at_once(status, reason):
    with Server([err(status, "nope")]) as srv:
        with pytest.raises(PreflightError) as ei:
            http_provider(srv.url, max_retries=3).preflight()
    assert ei.value.reason == reason and len(srv.bodies) == 1  # not retried
    assert srv.bodies[0]["max_tokens"] == 1  # a cheap request


def test_preflight_connection_refused_and_missing_key(monkeypatch):
    with pytest.raises(PreflightError) as ei:
        http_provider(f"http://127.0.0.1:{free_port()}/v1").preflight()
    assert ei.value.reason == "connection"
    monkeypatch.delenv("NO_SUCH_KEY_VAR", raising=False)
    p = OpenAIProvider(LLMConfig(model="gpt-4o", api_key_env="NO_SUCH_KEY_VAR"))  # hosted: a key is needed
    with pytest.raises(PreflightError, match="NO_SUCH_KEY_VAR") as ei:
        p.preflight()
    assert ei.value.reason == "config"


def test_preflight_passes_when_the_server_only_dislikes_the_tiny_request():
    with Server([err(400, "max_tokens too small")]) as srv:
        http_provider(srv.url).preflight()
    with Server([completion()]) as srv:
        http_provider(srv.url).preflight()


@pytest.mark.parametrize("body,ctype,what", [
    (b"<html><body>It works!</body></html>", "text/html", "It works"),
    ({"status": "ok"}, "application/json", "no 'choices'"),
])
def test_a_200_that_is_not_a_chat_completion_is_an_invalid_reply(scene, body, ctype, what):
    with Server([(200, ctype, body)], repeat_last=True) as srv:
        p = http_provider(srv.url, filter="labels")
        with pytest.raises(ProviderError) as ei:
            p.chat([{"role": "user", "content": "hi"}])
        assert ei.value.reason == "invalid_reply" and what in str(ei.value)
        run = ground_llm(scene, "the chair closest to the door", provider=p)
    assert run.program is None and run.fallback_reason == "invalid_reply"
    assert "not an OpenAI chat completion" in run.fallback_detail


def test_every_fallback_record_keeps_its_reason(scene):
    cases = {
        "timeout": [TransientError("timeout after 60 s", reason="timeout")] * 2,
        "connection": [TransientError("cannot connect", reason="connection")] * 2,
        "auth": [ProviderError("HTTP 401", 401)],
        "server_error": [TransientError("HTTP 503", 503)] * 2,
        "step_limit": FILTER_OK + [("tool", "notepad", {"thoughts": "hmm"})] * 4,
    }
    for reason, script in cases.items():
        run = ground_llm(scene, "the chair closest to the door", provider=ScriptedProvider(script, config=cfg()))
        assert run.program is None and run.fallback_reason == reason, reason
        r = ground(scene, "the chair closest to the door", engine="llm",
                   llm_config=ScriptedProvider(list(script), config=cfg()))
        assert r.to_dict()["fallback"] is True and r.to_dict()["llm"]["fallback_reason"] == reason
        assert r.to_dict()["llm"]["fallback_engine"] == "offline compiler" and r.target_id in (1, 2)


def test_a_key_where_the_variable_name_belongs_is_never_echoed(tmp_path, monkeypatch):
    with pytest.raises(LLMConfigError) as ei:
        load_config(overrides={"api_key_env": SECRET})
    assert "api_key_env" in str(ei.value) and SECRET not in str(ei.value)
    monkeypatch.setenv("SORT3D_LLM_API_KEY_ENV", SECRET)
    with pytest.raises(LLMConfigError) as ei:
        load_config()
    assert SECRET not in str(ei.value) and "SORT3D_LLM_API_KEY_ENV" in str(ei.value)
    monkeypatch.delenv("SORT3D_LLM_API_KEY_ENV")
    scene_file = tmp_path / "s.json"
    scene_file.write_text(json.dumps({"scene_id": "s", "objects": [
        {"id": 1, "label": "chair", "center": [0, 0, 0.4], "size": [0.5, 0.5, 0.8]}]}))
    res = CliRunner().invoke(app, ["ground", "the chair", "--scene", str(scene_file), "--engine", "llm",
                                   "--llm-api-key-env", SECRET])
    assert res.exit_code == 2 and SECRET not in res.output and "api_key_env" in res.output


def test_the_key_is_redacted_from_server_messages(monkeypatch):
    monkeypatch.setenv("MY_TEST_KEY", SECRET)
    with Server([err(401, f"Incorrect API key provided: {SECRET}")]) as srv:
        p = http_provider(srv.url, api_key_env="MY_TEST_KEY")
        with pytest.raises(ProviderError) as ei:
            p.chat([{"role": "user", "content": "hi"}])
    assert SECRET not in str(ei.value) and "***" in str(ei.value) and ei.value.reason == "auth"


def test_missing_key_is_a_configuration_error_not_a_statement_failure(scene, monkeypatch):
    monkeypatch.delenv("NO_SUCH_KEY_VAR", raising=False)
    c = LLMConfig(model="gpt-4o", api_key_env="NO_SUCH_KEY_VAR")
    with pytest.raises(GroundingError, match="NO_SUCH_KEY_VAR"):
        ground(scene, "the chair closest to the door", engine="llm", llm_config=c)


# ------------------------------------------------------------------ §1 the benchmark report
def _sr3d(tmp_path, n=12):
    cols = ["scan_id", "target_id", "distractor_ids", "utterance", "stimulus_id", "coarse_reference_type",
            "reference_type", "instance_type", "anchors_types", "anchor_ids", "tokens", "dataset",
            "mentions_target_class", "correct_guess", "is_train"]
    scenes = tmp_path / "scenes"
    scenes.mkdir()
    objs = [{"id": 1, "label": "chair", "center": [1, 1, 0.45], "size": [0.5, 0.5, 0.9]},
            {"id": 2, "label": "chair", "center": [3, 1, 0.45], "size": [0.5, 0.5, 0.9]},
            {"id": 3, "label": "door", "center": [3.5, 0, 1], "size": [1, 0.1, 2]}]
    (scenes / "scene0001_00.json").write_text(json.dumps({"scene_id": "scene0001_00", "objects": objs}))
    path = tmp_path / "sr3d.csv"
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        for k in range(n):
            w.writerow(["scene0001_00", 2, "[1]", f"the chair closest to the door {k}",
                        f"scene0001_00-chair-2-2-1-{k}", "horizontal", "closest", "chair", "['door']", "[3]",
                        "['the']", "sr3d", "True", "True", "False"])
    return path, scenes


def llm_like(script_for):
    """A grounder returning LLM-engine-shaped dicts; ``script_for(k)`` -> (correct, fallback reason|None,
    filter ran)."""
    count = {"k": 0}
    lock = threading.Lock()

    def grounder(scene, st):
        with lock:
            k = count["k"]
            count["k"] += 1
        correct, reason, ran = script_for(k)
        return {"target_id": st.target_id if correct else 1, "fallback": reason is not None,
                "fallback_reason": reason, "filtered_ids": [1, 2, 3] if ran else None,
                "usage": {"prompt_tokens": 100 * (k + 1), "completion_tokens": 10}, "cost_usd": None,
                "llm": {"model": "m", "fallback_detail": f"detail {reason}" if reason else None}}

    return grounder


def test_summary_separates_model_and_fallback_answers(tmp_path):
    path, scenes = _sr3d(tmp_path)
    # 6 model answers (3 right), 4 step-limit fallbacks (right, offline), 2 timeouts before the filter ran
    plan = [(k % 2 == 0, None, True) for k in range(6)] + [(True, "step_limit", True)] * 4 + \
        [(True, "timeout", False)] * 2
    s = run_ground_bench(path, scenes, tmp_path / "out", llm_like(lambda k: plan[k]), engine_name="llm",
                         progress=False)
    assert s["n"] == 12 and s["accuracy"] == pytest.approx(100 * 9 / 12)
    assert s["n_model"] == 6 and s["accuracy_model"] == pytest.approx(50.0)
    assert s["fallbacks"] == 6 and s["fallbacks_by_reason"] == {"step_limit": 4, "timeout": 2}
    assert s["provider_failures"] == 2
    assert s["filter_n"] == 10 and s["filter_recall"] == 100.0  # the two timeouts are not counted
    assert s["tokens_per_statement"]["mean"] == pytest.approx(sum(100 * (k + 1) + 10 for k in range(12)) / 12)
    recs = read_results(tmp_path / "out" / "results.jsonl")
    assert {r["fallback_reason"] for r in recs if r.get("fallback")} == {"step_limit", "timeout"}
    assert all(r.get("fallback_detail") for r in recs if r.get("fallback"))
    md = (tmp_path / "out" / "summary.md").read_text()
    assert "accuracy_model" in md and "step_limit 4" in md and "tokens per statement" in md


def test_provider_failures_count_toward_the_abort(tmp_path):
    path, scenes = _sr3d(tmp_path)
    g = llm_like(lambda k: (True, "connection", False))
    with pytest.raises(BenchError, match=r"first 10 statements all failed.*--resume --retry-errors --retry-fallbacks"):
        run_ground_bench(path, scenes, tmp_path / "out", g, engine_name="llm", progress=False)
    # model-side fallbacks (the model answered badly) are not a setup problem: no abort
    s = run_ground_bench(path, scenes, tmp_path / "out2", llm_like(lambda k: (True, "step_limit", True)),
                         engine_name="llm", progress=False)
    assert s["n"] == 12 and s["provider_failures"] == 0


def test_retry_fallbacks_reruns_exactly_those(tmp_path):
    path, scenes = _sr3d(tmp_path)
    out = tmp_path / "out"
    run_ground_bench(path, scenes, out, llm_like(lambda k: (True, "timeout" if k in (2, 5) else None, True)),
                     engine_name="llm", progress=False)
    seen = []

    def again(scene, st):
        seen.append(st.id)
        return {"target_id": st.target_id, "fallback": False, "filtered_ids": [1, 2, 3]}

    s = run_ground_bench(path, scenes, out, again, engine_name="llm", progress=False, resume=True,
                         retry_fallbacks=True)
    assert len(seen) == 2 and s["fallbacks"] == 0 and s["n"] == 12
    assert len((out / "results.jsonl").read_text().splitlines()) == 12


def test_resume_with_other_llm_settings_is_refused(tmp_path):
    path, scenes = _sr3d(tmp_path)
    out = tmp_path / "out"
    a = cfg(model="model-a").answer_settings()
    run_ground_bench(path, scenes, out, llm_like(lambda k: (True, None, True)), engine_name="llm",
                     progress=False, limit=3, engine_settings=a)
    for changed in (cfg(model="model-b"), cfg(model="model-a", tool_mode="json_object"),
                    cfg(model="model-a", tools=["find_near"])):
        with pytest.raises(BenchError, match="configuration changed.*engine_settings"):
            run_ground_bench(path, scenes, out, llm_like(lambda k: (True, None, True)), engine_name="llm",
                             progress=False, resume=True, limit=3, engine_settings=changed.answer_settings())
    s = run_ground_bench(path, scenes, out, llm_like(lambda k: (True, None, True)), engine_name="llm",
                         progress=False, resume=True, limit=3,
                         engine_settings=cfg(model="model-a", timeout=5).answer_settings())
    assert s["n"] == 3 and s["resumed"] == 3  # the timeout does not change answers
    assert "prompt_version" in a and a["prompt_version"].startswith("p")


def test_ctrl_c_stops_promptly_and_keeps_finished_results(tmp_path):
    path, scenes = _sr3d(tmp_path, n=20)
    release = threading.Event()
    started = []
    lock = threading.Lock()

    def slow(scene, st):
        with lock:
            k = len(started)
            started.append(st.id)
        if k < 3:
            return {"target_id": st.target_id}
        if k == 3:
            time.sleep(0.3)  # let the three fast ones be recorded
            raise KeyboardInterrupt
        release.wait(60)  # a request stuck on a slow server
        return {"target_id": st.target_id}

    t0 = time.monotonic()
    with pytest.raises(KeyboardInterrupt):
        run_ground_bench(path, scenes, tmp_path / "out", slow, engine_name="llm", progress=False, concurrency=4,
                         interrupt_grace_s=0.5)
    elapsed = time.monotonic() - t0
    release.set()
    assert elapsed < 5.0
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["n"] == 3 and summary["complete"] is False
    assert len(started) <= 4 + 3  # no new statements after the interrupt


# ------------------------------------------------------------------ §1 CLI: preflight and exit codes
def test_cli_bench_ends_at_once_when_the_server_is_down(tmp_path):
    path, scenes = _sr3d(tmp_path)
    t0 = time.monotonic()
    res = CliRunner().invoke(app, ["bench", "ground", "--statements", str(path), "--scenes", str(scenes),
                                   "--out", str(tmp_path / "out"), "--engine", "llm", "--no-progress",
                                   "--llm-base-url", f"http://127.0.0.1:{free_port()}/v1", "--llm-model", "m"])
    assert res.exit_code == 2 and "connection" in res.output and time.monotonic() - t0 < 20
    assert not (tmp_path / "out" / "results.jsonl").exists()


def test_cli_bench_refused_key_and_missing_key(tmp_path, monkeypatch):
    path, scenes = _sr3d(tmp_path)
    with Server([err(401, "invalid key")]) as srv:
        res = CliRunner().invoke(app, ["bench", "ground", "--statements", str(path), "--scenes", str(scenes),
                                       "--out", str(tmp_path / "out"), "--engine", "llm", "--no-progress",
                                       "--llm-base-url", srv.url, "--llm-model", "m"])
    assert res.exit_code == 2 and "auth" in res.output and len(srv.bodies) == 1
    monkeypatch.delenv("NO_SUCH_KEY_VAR", raising=False)
    res = CliRunner().invoke(app, ["bench", "ground", "--statements", str(path), "--scenes", str(scenes),
                                   "--out", str(tmp_path / "out2"), "--engine", "llm", "--no-progress",
                                   "--llm-api-key-env", "NO_SUCH_KEY_VAR"])
    assert res.exit_code == 2 and "NO_SUCH_KEY_VAR" in res.output
    assert not (tmp_path / "out2" / "results.jsonl").exists()


def test_cli_exits_non_zero_when_most_statements_fell_back_for_the_provider(tmp_path):
    path, scenes = _sr3d(tmp_path, n=4)
    # the preflight succeeds, then the server fails every request (500: retried, then a fallback)
    with Server([completion()] + [err(503, "overloaded")], repeat_last=True) as srv:
        res = CliRunner().invoke(app, ["bench", "ground", "--statements", str(path), "--scenes", str(scenes),
                                       "--out", str(tmp_path / "out"), "--engine", "llm", "--no-progress",
                                       "--llm-base-url", srv.url, "--llm-model", "m", "--llm-max-retries", "0",
                                       "--llm-filter", "labels"])
    assert res.exit_code == 3, res.output
    assert "accuracy_model" in res.output and "server_error 4" in res.output and "tokens" in res.output
    s = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert s["provider_failures"] == 4 and s["n_model"] == 0 and s["accuracy_model"] is None


def test_cli_retry_flags_need_resume(tmp_path):
    path, scenes = _sr3d(tmp_path)
    res = CliRunner().invoke(app, ["bench", "ground", "--statements", str(path), "--scenes", str(scenes),
                                   "--out", str(tmp_path / "out"), "--retry-fallbacks"])
    assert res.exit_code == 2 and "--resume" in res.output


# ------------------------------------------------------------------ §3 defaults and validation
def test_loopback_servers_get_one_request_at_a_time_and_a_long_timeout():
    for url in ("http://127.0.0.1:8080/v1", "http://localhost:11434/v1", "http://[::1]:1234/v1"):
        assert is_loopback_url(url)
        c = load_config(overrides={"base_url": url}, environ={})
        assert c.concurrency == 1 and c.timeout == 600.0
    c = load_config(overrides={"base_url": "http://127.0.0.1:8080/v1", "concurrency": 3, "timeout": 9},
                    environ={})
    assert c.concurrency == 3 and c.timeout == 9  # explicit settings win
    for url in (None, "https://api.mistral.ai/v1", "http://10.0.0.5:8000/v1"):
        c = load_config(overrides={"base_url": url}, environ={})
        assert c.concurrency == 4 and c.timeout == 60.0


def test_tools_setting_is_validated_when_settings_load():
    with pytest.raises(LLMConfigError, match=r"tools: .*unknown tool\(s\) \['teleport'\].*from command-line"):
        load_config(overrides={"tools": ["find_near", "teleport"]}, environ={})
    with pytest.raises(LLMConfigError, match="SORT3D_LLM_TOOLS"):
        load_config(environ={"SORT3D_LLM_TOOLS": "find_near,nope"})
    assert load_config(overrides={"tools": ["find_near"]}, environ={}).tools == ["find_near"]


def test_auto_mode_steps_down_when_tools_are_accepted_but_the_reply_is_empty(scene):
    p = ScriptedProvider(FILTER_OK + [("text", ""), ("text", '{"tool": "pick_object", "arguments": {"object_id": 2}}')],
                         config=cfg(tool_mode="auto"))
    run = ground_llm(scene, "the chair closest to the door", provider=p)
    assert run.program is not None and run.tool_mode == "json_schema" and p.tool_mode == "json_schema"
    assert "tools" in p.requests[2] and "tools" not in p.requests[3]
    assert any("empty" in e for e in run.tool_errors)
    # a fixed native mode does not step down: the empty reply is just a turn without a call
    p = ScriptedProvider(FILTER_OK + [("text", ""), ("tool", "pick_object", {"object_id": 2})],
                         config=cfg(tool_mode="native"))
    run = ground_llm(scene, "the chair closest to the door", provider=p)
    assert run.program is not None and run.tool_mode == "native"


def test_negotiated_mode_is_provider_state_set_under_its_lock():
    p = ScriptedProvider([], config=cfg(tool_mode="auto"))
    assert p.tool_mode == "native"
    assert p.step_down("native") == "json_schema" and p.tool_mode == "json_schema"
    assert p.step_down("json_schema") == "json_object"
    # a statement that started in native before the others stepped down does not raise the mode again
    assert p.step_down("native") == "json_object" and p.tool_mode == "json_object"
    assert p.step_down("json_object") is None and p.tool_mode == "json_object"
    with pytest.raises(AttributeError):
        p.tool_mode = "native"  # read-only: no statement assigns it
    fixed = ScriptedProvider([], config=cfg(tool_mode="json_schema"))
    assert fixed.step_down("json_schema") is None and fixed.tool_mode == "json_schema"


@pytest.mark.parametrize("bad", [["4"], [4.0], "[4]"])
def test_ids_are_checked_after_type_coercion(scene, bad):
    # 4 (lamp) exists but was filtered out; "4" / 4.0 must not slip past the object-list check
    args = {"target": bad, "anchor": "door"} if bad != "[4]" else '{"target": ["4"], "anchor": "door"}'
    p = ScriptedProvider(FILTER_OK + [("tool", "order_by_distance", args), ("tool", "pick_object", {"object_id": 1})],
                         config=cfg())
    run = ground_llm(scene, "the chair closest to the door", provider=p)
    assert any("[4]" in e and "not in the object list" in e for e in run.tool_errors)
    assert not [s for s in run.program.steps if getattr(s, "tool", None)]


# ------------------------------------------------------------------ §4 lean prompts
def test_compact_schemas_are_valid_and_much_smaller():
    from sort3d.llm.pricing import count_text_tokens

    full = tool_definitions("pick_object", "full")
    compact = tool_definitions("pick_object", "compact")
    assert [t["function"]["name"] for t in full] == [t["function"]["name"] for t in compact]
    n_full = count_text_tokens(json.dumps(full, separators=(",", ":")))
    n_compact = count_text_tokens(json.dumps(compact, separators=(",", ":")))
    assert n_compact < 0.65 * n_full
    near = next(t for t in compact if t["function"]["name"] == "find_near")["function"]
    assert near["parameters"]["properties"]["target"] == {"type": ["string", "array"], "items": {"type": "integer"}}
    assert near["parameters"]["required"] == ["target", "anchor"]
    # descriptions are cut at a sentence end, not after "e.g."
    assert not any(t["function"]["description"].endswith("e.g.") for t in compact)


def test_per_request_tool_subset_comes_from_the_engine_hint(scene):
    p = ScriptedProvider(FILTER_OK + [("tool", "find_near", {"target": "chair", "anchor": "door"}),
                                      ("tool", "pick_object", {"object_id": 2})], config=cfg())
    run = ground_llm(scene, "the chair next to the door", provider=p, tool_hint=lambda sc, u: ["find_near"])
    names = [t["function"]["name"] for t in p.requests[2]["tools"]]
    assert names == ["find_near", "order_by_distance", "notepad", "report_not_found", "ask_question", "pick_object"]
    assert run.tools_offered == ["find_near", "order_by_distance"] and run.program is not None
    # through the engine: the offline parser's relations name the tools
    p = ScriptedProvider(FILTER_OK + [("tool", "pick_object", {"object_id": 2})], config=cfg())
    ground(scene, "the chair closest to the door", engine="llm", llm_config=p)
    offered = {t["function"]["name"] for t in p.requests[2]["tools"]}
    assert "order_by_distance" in offered and len(offered) <= 8


def test_rows_object_list_is_compact_and_complete(scene):
    from sort3d.llm.agent import object_array_rows, render_objects

    rows = object_array_rows(scene, [1, 3])
    assert rows[0] == [1, "chair", 1, 1, 0.45, 0.5, 0.5, 0.9]
    assert len(render_objects(scene, [1, 2, 3, 4, 5], "rows")) < 0.6 * len(render_objects(scene, [1, 2, 3, 4, 5]))


# ------------------------------------------------------------------ §5 hybrid
def test_hybrid_answers_confident_statements_offline(scene):
    p = ScriptedProvider([], config=cfg())
    r = ground(scene, "the lamp", engine="hybrid", llm_config=p)
    assert r.target_id == 4 and r.to_dict()["hybrid"] == {"escalated": False} and p.requests == []
    assert "llm" not in r.to_dict()


def test_hybrid_escalates_with_the_offline_draft(scene):
    p = ScriptedProvider([("tool", "pick_object", {"object_id": 1})], config=cfg())
    r = ground(scene, "the chair by the flibbertigibbet", engine="hybrid", llm_config=p)
    assert r.to_dict()["hybrid"]["escalated"] is True and "flibbertigibbet" in r.to_dict()["hybrid"]["why"]
    assert len(p.requests) == 1  # no filter queries, no worked example: one small request
    user = p.requests[0]["messages"][-1]["content"]
    assert "Draft from the offline parser" in user and "answer:" in user
    assert [m["role"] for m in p.requests[0]["messages"]] == ["system", "user"]
    assert r.target_id == 1 and r.to_dict()["fallback"] is False and r.engine == "hybrid"


def test_hybrid_escalation_that_fails_falls_back_to_the_offline_answer(scene):
    p = ScriptedProvider([ProviderError("HTTP 401", 401)], config=cfg())
    r = ground(scene, "the chair by the flibbertigibbet", engine="hybrid", llm_config=p)
    assert r.to_dict()["fallback"] is True and r.to_dict()["llm"]["fallback_reason"] == "auth" and r.target_id in (1, 2)


def test_server_script_cleans_up_when_start_fails(tmp_path):
    import subprocess

    script = Path(__file__).resolve().parents[1] / "scripts" / "llm_server.sh"
    env = {"PATH": "/usr/bin:/bin", "SORT3D_LLM_SERVER_DIR": str(tmp_path), "PYTHON": "false",
           "SORT3D_LLM_SERVER_WAIT": "3"}
    res = subprocess.run(["bash", str(script), "start", str(free_port())], env=env, capture_output=True, text=True,
                         timeout=30)
    assert res.returncode == 1 and "exited" in res.stderr
    assert not (tmp_path / "pid").exists()
    res = subprocess.run(["bash", str(script), "status"], env=env, capture_output=True, text=True, timeout=10)
    assert res.returncode == 1 and "not running" in res.stdout


def test_prompt_size_command_reports_old_and_new(tmp_path):
    path, scenes = _sr3d(tmp_path, n=4)
    res = CliRunner().invoke(app, ["bench", "prompt-size", "--statements", str(path), "--scenes", str(scenes),
                                   "--n", "3", "--out", str(tmp_path / "ps.json")])
    assert res.exit_code == 0, res.output
    d = json.loads((tmp_path / "ps.json").read_text())
    fr = d["first_request"]
    assert d["statements"] == 3
    assert fr["new"]["mean"] < fr["old"]["mean"] <= fr["reference"]["mean"]
    assert d["new_vs_reference_pct"] == pytest.approx(100 * fr["new"]["mean"] / fr["reference"]["mean"], abs=0.1)
    assert fr["old"]["total"] == pytest.approx(3 * fr["old"]["mean"], abs=2)


def test_cli_ground_hybrid_answers_offline_without_a_server(tmp_path):
    scene_file = tmp_path / "s.json"
    scene_file.write_text(json.dumps({"scene_id": "s", "objects": [
        {"id": 1, "label": "chair", "center": [0, 0, 0.4], "size": [0.5, 0.5, 0.8]},
        {"id": 2, "label": "lamp", "center": [2, 0, 0.8], "size": [0.3, 0.3, 1.6]}]}))
    res = CliRunner().invoke(app, ["ground", "the lamp", "--scene", str(scene_file), "--engine", "hybrid",
                                   "--llm-base-url", f"http://127.0.0.1:{free_port()}/v1", "--llm-model", "m"])
    assert res.exit_code == 0, res.output
    d = json.loads(res.stdout)
    assert d["target_id"] == 2 and d["engine"] == "hybrid" and d["hybrid"] == {"escalated": False}
