"""Provider layer: config merging, cache, retries/backoff, usage/cost, and the OpenAI client against a
local fake HTTP server on 127.0.0.1 (status codes, tool calls, json_schema rejection)."""

from __future__ import annotations

import json
import threading

import pytest

from llm_support import ScriptedServer
from sort3d.llm.agent import ground_llm
from sort3d.llm.cache import RequestCache, request_key
from sort3d.llm.config import LLMConfig, LLMConfigError, load_config
from sort3d.llm.pricing import count_message_tokens, estimate_cost, price_for
from sort3d.llm.provider import (
    ChatResponse,
    OpenAIProvider,
    ProviderError,
    TransientError,
    UnsupportedFeature,
)
from sort3d.llm.testing import ScriptedProvider
from sort3d.scene.model import make_scene

MSGS = [{"role": "user", "content": "hello"}]


def _cfg(**kw):
    base = dict(base_url="http://scripted.invalid/v1", model="gpt-4o", backoff_base=0.5, max_retries=3)
    base.update(kw)
    return LLMConfig(**base)


# ------------------------------------------------------------------ config
def test_config_precedence_file_env_flags(tmp_path):
    f = tmp_path / "llm.toml"
    f.write_text('[llm]\nmodel = "from-file"\ntemperature = 0.3\nmax_agent_steps = 7\ntool_mode = "json_object"\n'
                 '[llm.prices]\n"from-file" = [1.0, 2.0]\n')
    env = {"SORT3D_LLM_MODEL": "from-env", "SORT3D_LLM_TOOLS": "find_near, order_by_distance"}
    c = load_config(f, overrides={"max_agent_steps": 9, "temperature": None}, environ=env)
    assert c.model == "from-env" and c.temperature == 0.3 and c.max_agent_steps == 9
    assert c.tool_mode == "json_object" and c.prices == {"from-file": (1.0, 2.0)}
    assert c.tools == ["find_near", "order_by_distance"]
    assert load_config(environ={}).temperature == 0.0  # deterministic default


def test_config_errors_name_the_setting(tmp_path):
    with pytest.raises(LLMConfigError, match=r"tool_mode.*environment variable SORT3D_LLM_TOOL_MODE"):
        load_config(environ={"SORT3D_LLM_TOOL_MODE": "telepathy"})
    with pytest.raises(LLMConfigError, match="not found"):
        load_config(tmp_path / "missing.toml", environ={})
    bad = tmp_path / "bad.toml"
    bad.write_text("model = [unclosed")
    with pytest.raises(LLMConfigError, match="not valid TOML"):
        load_config(bad, environ={})
    with pytest.raises(LLMConfigError, match="unknown_key"):
        load_config(overrides={"unknown_key": 1}, environ={})


def test_api_key_from_named_variable(monkeypatch):
    monkeypatch.setenv("MY_KEY_VAR", "sk-test")
    assert LLMConfig(api_key_env="MY_KEY_VAR").api_key() == "sk-test"
    monkeypatch.delenv("MY_KEY_VAR")
    with pytest.raises(LLMConfigError, match="MY_KEY_VAR"):
        LLMConfig(api_key_env="MY_KEY_VAR").api_key()
    assert LLMConfig(api_key_env="MY_KEY_VAR", base_url="http://127.0.0.1:1/v1").api_key() == "not-needed"


# ------------------------------------------------------------------ pricing
def test_prices_and_costs():
    assert estimate_cost("gpt-4o", 1_000_000, 0) == pytest.approx(2.5)
    assert price_for("gpt-4o-mini-2024-07-18") == price_for("gpt-4o-mini")  # longest prefix wins
    assert price_for("mistral-large-latest") == price_for("mistral-large")
    assert estimate_cost("qwen2.5-7b-instruct", 5000, 500) == 0.0  # local model
    assert estimate_cost("mystery-model", 10, 10) is None  # unknown is not "free"
    assert estimate_cost("mystery-model", 1_000_000, 1_000_000, {"mystery-model": (1.0, 3.0)}) == pytest.approx(4.0)
    assert count_message_tokens(MSGS) > count_message_tokens([{"role": "user", "content": ""}])


# ------------------------------------------------------------------ retries
def test_retry_backoff_is_exponential():
    sleeps = []
    p = ScriptedProvider([TransientError("503"), TransientError("429"), ("text", "ok")], config=_cfg())
    p._sleep = sleeps.append
    r = p.chat(MSGS)
    assert r.content == "ok" and sleeps == [0.5, 1.0] and p.usage.retries == 2


def test_retries_exhausted_raise_provider_error():
    p = ScriptedProvider([TransientError("timeout")] * 3, config=_cfg(max_retries=2, backoff_base=0))
    with pytest.raises(ProviderError, match="after 3 attempt"):
        p.chat(MSGS)


def test_usage_estimated_when_server_reports_none():
    p = ScriptedProvider([ChatResponse(content="a short answer")], config=_cfg())
    r = p.chat(MSGS)
    assert r.usage_estimated and r.prompt_tokens > 0 and r.completion_tokens > 0
    assert p.usage.estimated


# ------------------------------------------------------------------ cache
def test_cache_hit_miss_and_key(tmp_path):
    cache = RequestCache(tmp_path / "c.sqlite")
    p = ScriptedProvider([("text", "first"), ("text", "second")], config=_cfg(), cache=cache)
    a = p.chat(MSGS)
    b = p.chat(MSGS)
    assert a.content == b.content == "first" and b.cached and not a.cached
    assert len(p.requests) == 1 and cache.hits == 1 and cache.misses == 1
    c = p.chat(MSGS, tools=[{"type": "function", "function": {"name": "x", "parameters": {}}}])
    assert c.content == "second" and len(p.requests) == 2  # tools are part of the key
    assert p.usage.prompt_tokens == 300  # cached usage is replayed
    k1 = request_key({"model": "m", "messages": MSGS, "temperature": 0})
    assert k1 != request_key({"model": "m", "messages": MSGS, "temperature": 0.5})
    assert k1 != request_key({"model": "m2", "messages": MSGS, "temperature": 0})


def test_rerun_from_cache_makes_no_requests_and_same_numbers(tmp_path):
    scene = make_scene("t", [dict(id=1, label="chair", center=[1, 1, 0.4], size=[0.5, 0.5, 0.8]),
                             dict(id=2, label="chair", center=[3, 1, 0.4], size=[0.5, 0.5, 0.8]),
                             dict(id=3, label="door", center=[3.5, 0, 1], size=[1, 0.1, 2])])
    script = [("text", '{"objects": ["chair", "door"]}'), ("text", '{"ids": [1, 2, 3]}'),
              ("tool", "order_by_distance", {"target": "chair", "anchor": "door"}),
              ("tool", "pick_object", {"object_id": 2})]
    path = tmp_path / "cache.sqlite"
    p1 = ScriptedProvider(list(script), config=_cfg(), cache=RequestCache(path))
    g1 = ground_llm(scene, "the chair closest to the door", provider=p1)
    p2 = ScriptedProvider([], config=_cfg(), cache=RequestCache(path))  # no replies: any request would fail
    g2 = ground_llm(scene, "the chair closest to the door", provider=p2)
    assert p2.requests == [] and g2.meta["usage"]["cached_requests"] == 4
    assert g1.program == g2.program
    for k in ("prompt_tokens", "completion_tokens", "requests"):
        assert g1.meta["usage"][k] == g2.meta["usage"][k]
    assert g1.meta["cost_usd"] == g2.meta["cost_usd"] and g1.meta["cost_usd"] > 0


def test_cache_is_thread_safe(tmp_path):
    cache = RequestCache(tmp_path / "t.sqlite")
    errors = []

    def work(k):
        try:
            for j in range(20):
                cache.put(f"{k}-{j}", {"v": j})
                assert cache.get(f"{k}-{j}") == {"v": j}
        except Exception as e:  # collected and asserted below
            errors.append(e)

    threads = [threading.Thread(target=work, args=(k,)) for k in range(6)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors and len(cache) == 120


def test_cache_bad_path_is_a_clear_error(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(ValueError, match="cannot open the LLM cache"):
        RequestCache(blocker / "sub" / "c.sqlite")


# ------------------------------------------------------------------ the real OpenAI client, fake HTTP server
_FakeServer = ScriptedServer  # each reply: (status, json body)


def _completion(message, usage=(12, 3)):
    return {"id": "x", "object": "chat.completion", "created": 0, "model": "m",
            "choices": [{"index": 0, "message": {"role": "assistant", **message}, "finish_reason": "stop"}],
            "usage": {"prompt_tokens": usage[0], "completion_tokens": usage[1], "total_tokens": sum(usage)}}


def _openai(url, **kw):
    pytest.importorskip("openai")
    return OpenAIProvider(LLMConfig(base_url=url, model="local-test", backoff_base=0, max_retries=2,
                                    timeout=10, **kw))


def test_openai_client_tool_calls_and_retry_on_429_and_5xx():
    tool_msg = {"content": None, "tool_calls": [{"id": "c1", "type": "function",
                                                 "function": {"name": "pick_object", "arguments": '{"object_id": 3}'}}]}
    with _FakeServer([(429, {"error": {"message": "slow down"}}), (503, {"error": {"message": "busy"}}),
                      (200, _completion(tool_msg))]) as srv:
        p = _openai(srv.url)
        r = p.chat(MSGS, tools=[{"type": "function", "function": {"name": "pick_object", "parameters": {}}}],
                   tool_choice="auto")
    assert r.tool_calls[0].name == "pick_object" and json.loads(r.tool_calls[0].arguments) == {"object_id": 3}
    assert (r.prompt_tokens, r.completion_tokens) == (12, 3) and not r.usage_estimated
    assert p.usage.retries == 2 and len(srv.bodies) == 3
    body = srv.bodies[-1]
    assert body["temperature"] == 0 and body["seed"] == 0 and body["tools"][0]["function"]["name"] == "pick_object"


def test_openai_client_json_schema_rejection_is_unsupported_feature():
    err = {"error": {"message": "1 validation error: response_format.type Input should be 'text' or "
                                "'json_object', input json_schema"}}
    with _FakeServer([(500, err)]) as srv:
        p = _openai(srv.url)
        with pytest.raises(UnsupportedFeature) as ei:
            p.chat(MSGS, response_format={"type": "json_schema", "json_schema": {"name": "r", "schema": {}}})
    assert "json_schema" in ei.value.feature and len(srv.bodies) == 1  # not retried


def test_openai_client_json_object_schema_passes_through():
    with _FakeServer([(200, _completion({"content": '{"objects": []}'}))]) as srv:
        p = _openai(srv.url)
        p.chat(MSGS, response_format={"type": "json_object", "schema": {"type": "object"}})
    assert srv.bodies[0]["response_format"] == {"type": "json_object", "schema": {"type": "object"}}


def test_openai_client_bad_request_not_retried_and_connection_refused():
    with _FakeServer([(401, {"error": {"message": "invalid key"}})]) as srv:
        p = _openai(srv.url)
        with pytest.raises(ProviderError, match="HTTP 401"):
            p.chat(MSGS)
    assert len(srv.bodies) == 1
    import socket

    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    p = _openai(f"http://127.0.0.1:{port}/v1")
    with pytest.raises(ProviderError, match="after 3 attempt.*cannot connect"):
        p.chat(MSGS)
