"""Chat-completion providers: an OpenAI-compatible HTTP client and the shared retry / cache / usage layer.

``Provider.chat(...)`` is the one interface the filter and the agent use. Subclasses implement
``_complete(request) -> ChatResponse`` and signal failures with ``TransientError`` (timeouts, 429, 5xx,
connection errors: retried with exponential backoff), ``UnsupportedFeature`` (the server rejects a
request feature such as ``response_format: json_schema`` or ``tools``: not retried, the caller
switches tool mode) or ``ProviderError`` (anything else: not retried).

Tests use a scripted subclass at this interface; no network is needed.
"""

from __future__ import annotations

import copy
import threading
import time
from dataclasses import asdict, dataclass, field
from typing import Any

from pydantic import BaseModel

from .cache import RequestCache, request_key
from .config import LLMConfig
from .pricing import count_message_tokens, count_text_tokens, estimate_cost

INSTALL_HINT = "the LLM engine needs the openai package: pip install 'sort3d[llm]'  (or: pip install openai)"


# Why a request failed, as recorded in fallback records and counted in bench summaries.
REASONS = ("timeout", "connection", "auth", "not_found", "rate_limit", "server_error", "invalid_reply",
           "bad_request", "unsupported", "config", "cancelled")
# reasons that mean "the provider is misconfigured or down", not "the model answered badly"
PROVIDER_REASONS = frozenset(REASONS) - {"unsupported"}


class ProviderError(RuntimeError):
    """The model could not be queried (bad request, auth, or retries exhausted).

    ``reason`` is one of ``REASONS``; ``status`` the HTTP status when there was one.
    """

    def __init__(self, message: str, status: int | None = None, reason: str | None = None):
        super().__init__(message)
        self.status = status
        self.reason = reason or _reason_for_status(status)


class TransientError(ProviderError):
    """Timeout, rate limit, connection or server error: worth retrying."""


class UnsupportedFeature(ProviderError):
    """The server rejected a request feature (tools, tool_choice, response_format type)."""

    def __init__(self, message: str, feature: str, status: int | None = None):
        super().__init__(message, status, reason="unsupported")
        self.feature = feature


class PreflightError(ProviderError):
    """The configured server cannot be used at all (no key, wrong key, wrong URL or model, not running)."""


def _reason_for_status(status: int | None) -> str:
    if status in (401, 403):
        return "auth"
    if status == 404:
        return "not_found"
    if status == 429:
        return "rate_limit"
    if status == 408:
        return "timeout"
    if status is not None and status >= 500:
        return "server_error"
    if status is not None:
        return "bad_request"
    return "invalid_reply"


@dataclass
class ToolCall:
    id: str
    name: str
    arguments: str  # the raw JSON text the model produced


@dataclass
class ChatResponse:
    content: str | None = None
    tool_calls: list[ToolCall] = field(default_factory=list)
    prompt_tokens: int = 0
    completion_tokens: int = 0
    usage_estimated: bool = False
    finish_reason: str | None = None
    cached: bool = False
    latency_s: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d.pop("cached", None)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ChatResponse:
        d = dict(d)
        d["tool_calls"] = [ToolCall(**tc) for tc in d.get("tool_calls") or []]
        return cls(**d)


@dataclass
class Usage:
    requests: int = 0
    cached_requests: int = 0
    prompt_tokens: int = 0
    completion_tokens: int = 0
    estimated: bool = False
    retries: int = 0

    def add(self, r: ChatResponse) -> None:
        self.requests += 1
        self.cached_requests += int(r.cached)
        self.prompt_tokens += r.prompt_tokens
        self.completion_tokens += r.completion_tokens
        self.estimated = self.estimated or r.usage_estimated

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


class Provider:
    """Base class: caching, retries with backoff, usage accounting. Thread-safe."""

    def __init__(self, config: LLMConfig | None = None, cache: RequestCache | None = None, sleep=time.sleep):
        self.config = config or LLMConfig()
        self.model = self.config.model
        if cache is None and self.config.cache_path:
            cache = RequestCache(self.config.cache_path)
        self.cache = cache
        self._sleep = sleep
        self._lock = threading.Lock()
        self.usage = Usage()
        # the negotiated tool protocol: "auto" starts native and is stepped down (under the lock, by
        # ``step_down``) when the server rejects a feature; statements read it once, never assign it
        self._tool_mode: str = "native" if self.config.tool_mode == "auto" else self.config.tool_mode

    @property
    def tool_mode(self) -> str:
        """The tool protocol later statements start with (the provider's negotiated state)."""
        with self._lock:
            return self._tool_mode

    def step_down(self, failed: str) -> str | None:
        """Record that the server rejected tool mode ``failed``; return the mode to use instead.

        Compare-and-set under the lock: when another statement already stepped down past ``failed``
        the provider keeps its (lower) mode and that mode is returned; None when nothing is left or the
        configured mode is fixed (not "auto").
        """
        if self.config.tool_mode != "auto":
            return None
        with self._lock:
            if _MODE_RANK[self._tool_mode] > _MODE_RANK[failed]:
                return self._tool_mode
            nxt = NEXT_MODE.get(failed)
            if nxt is not None:
                self._tool_mode = nxt
            return nxt

    def redact(self, text: str) -> str:
        """``text`` with the API key (if any) replaced by ***."""
        key = self.config.api_key_value()
        return text.replace(key, "***") if key and len(key) >= 6 else text

    # -- to implement -------------------------------------------------------------------------
    def _complete(self, request: dict[str, Any]) -> ChatResponse:  # pragma: no cover - abstract
        raise NotImplementedError

    # -- public -------------------------------------------------------------------------------
    def chat(
        self,
        messages: list[dict[str, Any]],
        tools: list[dict] | None = None,
        tool_choice: Any = None,
        response_format: dict | None = None,
        usage: Usage | None = None,
    ) -> ChatResponse:
        """One chat completion (cached, retried). ``usage`` (per statement) is updated as well."""
        request: dict[str, Any] = {"model": self.model, "messages": copy.deepcopy(messages),
                                   **self.config.sampling()}
        if request.get("seed") is None:
            request.pop("seed")
        if tools:
            request["tools"] = tools
            if tool_choice is not None:
                request["tool_choice"] = tool_choice
        if response_format is not None:
            request["response_format"] = response_format
        key = request_key(request)
        if self.cache is not None:
            hit = self.cache.get(key)
            if hit is not None:
                resp = ChatResponse.from_dict(hit)
                resp.cached = True
                self._account(resp, usage)
                return resp
        resp = self._with_retries(request, usage)
        if not resp.prompt_tokens and not resp.completion_tokens:
            resp.prompt_tokens = count_message_tokens(messages, tools, self.model)
            resp.completion_tokens = count_text_tokens(
                (resp.content or "") + "".join(tc.name + tc.arguments for tc in resp.tool_calls), self.model
            )
            resp.usage_estimated = True
        if self.cache is not None:
            self.cache.put(key, resp.to_dict())
        self._account(resp, usage)
        return resp

    def cost_usd(self, u: Usage | None = None) -> float | None:
        u = u or self.usage
        return estimate_cost(self.model, u.prompt_tokens, u.completion_tokens, self.config.prices)

    # -- internals ----------------------------------------------------------------------------
    def _account(self, resp: ChatResponse, usage: Usage | None) -> None:
        with self._lock:
            self.usage.add(resp)
        if usage is not None:
            usage.add(resp)

    def _with_retries(self, request: dict[str, Any], usage: Usage | None = None) -> ChatResponse:
        attempts = self.config.max_retries + 1
        last: TransientError | None = None
        for k in range(attempts):
            t0 = time.monotonic()
            try:
                resp = self._complete(request)
                resp.latency_s = round(time.monotonic() - t0, 3)
                return resp
            except TransientError as e:
                last = e
                with self._lock:
                    self.usage.retries += 1
                if usage is not None:
                    usage.retries += 1
                if k + 1 < attempts:
                    self._sleep(self.config.backoff_base * (2**k))
            except UnsupportedFeature:
                raise
            except ProviderError as e:
                raise ProviderError(self.redact(str(e)), e.status, e.reason) from None
        assert last is not None
        raise ProviderError(self.redact(f"model request failed after {attempts} attempt(s): {last}"),
                            last.status, last.reason)

    def preflight(self) -> None:
        """One cheap uncached request (a 1-token completion) to check the key, URL, model and server.

        Raises ``PreflightError`` (with ``reason``: config, auth, not_found, connection, invalid_reply,
        timeout, server_error...) when the run cannot work; a server that merely rejects the tiny request
        (HTTP 400/422) passes, since real requests differ.
        """
        try:
            self.config.api_key()
        except ValueError as e:
            raise PreflightError(str(e), reason="config") from None
        request = {"model": self.model, "messages": [{"role": "user", "content": "Reply with OK."}],
                   "max_tokens": 1, "temperature": 0.0}
        try:
            self._complete(request)
        except UnsupportedFeature:
            return
        except ProviderError as e:
            if e.reason == "bad_request":
                return
            where = self.config.base_url or "the OpenAI API"
            raise PreflightError(self.redact(f"preflight request to {where} (model {self.model!r}) failed: {e}"),
                                 e.status, e.reason) from None


class OpenAIProvider(Provider):
    """Any OpenAI-compatible /v1/chat/completions endpoint (OpenAI, Mistral, vLLM, Ollama, LM Studio,
    llama.cpp / llama-cpp-python servers)."""

    def __init__(self, config: LLMConfig | None = None, cache: RequestCache | None = None, sleep=time.sleep):
        super().__init__(config, cache, sleep)
        self._client = None
        self._client_lock = threading.Lock()

    def _get_client(self):
        with self._client_lock:
            if self._client is None:
                try:
                    import openai
                except ImportError:
                    raise ProviderError(INSTALL_HINT) from None
                self._openai = openai
                self._client = openai.OpenAI(
                    base_url=self.config.base_url, api_key=self.config.api_key(),
                    timeout=self.config.timeout, max_retries=0,
                )
            return self._client

    def _complete(self, request: dict[str, Any]) -> ChatResponse:
        client = self._get_client()
        openai = self._openai
        req = dict(request)
        extra_body = None
        rf = req.get("response_format")
        if rf is not None and rf.get("type") == "json_object" and "schema" in rf:
            # llama-cpp-python's extension: a schema inside json_object; the SDK passes it through
            extra_body = {"response_format": rf}
            req.pop("response_format")
        try:
            r = client.chat.completions.create(**req, **({"extra_body": extra_body} if extra_body else {}))
        except openai.APITimeoutError as e:
            raise TransientError(f"timeout after {self.config.timeout:g} s ({e})", reason="timeout") from None
        except openai.APIConnectionError as e:
            raise TransientError(f"cannot connect to {self.config.base_url or 'the OpenAI API'} ({e})",
                                 reason="connection") from None
        except openai.RateLimitError as e:
            raise TransientError(f"rate limited (HTTP 429): {_short(e)}", 429) from None
        except openai.APIStatusError as e:
            status = e.status_code
            text = _short(e)
            feature = _unsupported_feature(text, request)
            if feature and status in (400, 404, 415, 422, 500, 501):
                raise UnsupportedFeature(f"server rejected {feature} (HTTP {status}): {text}", feature, status) from None
            if status in (401, 403):
                raise ProviderError(f"the server refused the API key (HTTP {status}): {text}; check the key in "
                                    f"the variable {self.config.api_key_env}", status) from None
            if status == 404:
                raise ProviderError(f"not found (HTTP 404): {text}; check the base URL "
                                    f"({self.config.base_url or 'OpenAI default'}) and the model name "
                                    f"{self.model!r}", status) from None
            if status >= 500 and "validation error" in text.lower():
                # llama-cpp-python reports request validation failures as HTTP 500: not transient
                raise ProviderError(f"request rejected by the server (HTTP {status}): {text}", status,
                                    reason="bad_request") from None
            if status >= 500 or status == 408:
                raise TransientError(f"server error HTTP {status}: {text}", status) from None
            raise ProviderError(f"request rejected, HTTP {status}: {text}", status) from None
        except openai.APIResponseValidationError as e:
            raise ProviderError(f"the reply is not an OpenAI chat completion: {_short(e)}",
                                reason="invalid_reply") from None
        return _parse_completion(r)


def _parse_completion(r: Any) -> ChatResponse:
    """A ChatResponse from the SDK's object; a reply that is not a chat completion (an HTML page, JSON
    without ``choices``) raises ProviderError(reason="invalid_reply") with what was received."""
    choices = getattr(r, "choices", None)
    if not isinstance(choices, list) or not choices:
        if isinstance(r, str | bytes):
            what = "text: " + " ".join((r.decode("utf-8", "replace") if isinstance(r, bytes) else r).split())[:120]
        elif isinstance(r, BaseModel | dict):
            d = r.model_dump() if isinstance(r, BaseModel) else r
            keys = [k for k, v in d.items() if v is not None]
            what = f"JSON with keys {keys[:8]} and no 'choices'"
        else:
            what = type(r).__name__
        raise ProviderError(f"the server's reply is not an OpenAI chat completion ({what}); is the base URL the "
                            "/v1 endpoint of an OpenAI-compatible server?", reason="invalid_reply")
    try:
        ch = choices[0]
        msg = ch.message
        calls = []
        for k, tc in enumerate(msg.tool_calls or []):
            fn = getattr(tc, "function", None)
            if fn is None:
                continue
            calls.append(ToolCall(id=tc.id or f"call_{k}", name=str(fn.name or ""), arguments=str(fn.arguments or "")))
        content = msg.content
        if content is not None and not isinstance(content, str):
            content = str(content)
        u = getattr(r, "usage", None)
        return ChatResponse(
            content=content,
            tool_calls=calls,
            prompt_tokens=int(getattr(u, "prompt_tokens", 0) or 0) if u else 0,
            completion_tokens=int(getattr(u, "completion_tokens", 0) or 0) if u else 0,
            finish_reason=getattr(ch, "finish_reason", None),
        )
    except (AttributeError, TypeError, ValueError) as e:
        raise ProviderError(f"the server's reply is not a well-formed chat completion ({e})",
                            reason="invalid_reply") from None


NEXT_MODE = {"native": "json_schema", "json_schema": "json_object", "json_object": None}
_MODE_RANK = {"native": 0, "json_schema": 1, "json_object": 2}


def _short(e: Exception, n: int = 300) -> str:
    s = " ".join(str(e).split())
    return s[:n]


def _unsupported_feature(text: str, request: dict[str, Any]) -> str | None:
    t = text.lower()
    rf = request.get("response_format") or {}
    if rf and ("response_format" in t or "json_schema" in t or "json_object" in t):
        return f"response_format {rf.get('type')}"
    if "tool_choice" in t and "tool_choice" in request:
        return "tool_choice"
    if "tools" in request and ("tool" in t or "function" in t) and ("support" in t or "not allowed" in t
                                                                    or "unexpected" in t or "extra" in t):
        return "tools"
    return None


def make_provider(config: LLMConfig) -> Provider:
    return OpenAIProvider(config)
