"""A scripted provider for tests and offline demos: replies come from a list, no network.

Each script item is one of
- ``ChatResponse``: returned as is;
- ``("tool", name, arguments)``: a native tool call (arguments: dict -> JSON text, str -> sent raw);
- ``("tools", [(name, arguments), ...])``: several calls in one turn;
- ``("text", content)``: a plain assistant message (JSON protocol replies are text too);
- an exception instance (``TransientError``, ``UnsupportedFeature``, ...): raised by ``_complete``;
- a callable ``fn(request) -> item``: computed from the request (e.g. to echo an id it contains).

Every request is recorded in ``requests``.
"""

from __future__ import annotations

import json
from typing import Any

from .config import LLMConfig
from .provider import ChatResponse, Provider, ToolCall


class ScriptedProvider(Provider):
    def __init__(self, script: list[Any], config: LLMConfig | None = None, cache=None, repeat_last: bool = False,
                 usage_tokens: tuple[int, int] = (100, 10)):
        cfg = config or LLMConfig(base_url="http://scripted.invalid/v1", model="scripted-model",
                                  backoff_base=0.0, cache_path=None)
        super().__init__(cfg, cache=cache, sleep=lambda s: None)
        self.script = list(script)
        self.repeat_last = repeat_last
        self.requests: list[dict[str, Any]] = []
        self.usage_tokens = usage_tokens
        self._n = 0

    def _complete(self, request: dict[str, Any]) -> ChatResponse:
        self.requests.append(request)
        if not self.script:
            raise AssertionError("the scripted provider ran out of replies")
        item = self.script[0] if (self.repeat_last and len(self.script) == 1) else self.script.pop(0)
        if callable(item) and not isinstance(item, BaseException):
            item = item(request)
        if isinstance(item, BaseException):
            raise item
        if isinstance(item, ChatResponse):
            return item
        kind = item[0]
        p, c = self.usage_tokens
        if kind == "text":
            return ChatResponse(content=item[1], prompt_tokens=p, completion_tokens=c, finish_reason="stop")
        if kind == "tool":
            calls = [(item[1], item[2])]
        elif kind == "tools":
            calls = list(item[1])
        else:
            raise ValueError(f"unknown script item {item!r}")
        tcs = []
        for name, args in calls:
            self._n += 1
            raw = args if isinstance(args, str) else json.dumps(args)
            tcs.append(ToolCall(id=f"call_{self._n}", name=name, arguments=raw))
        return ChatResponse(tool_calls=tcs, prompt_tokens=p, completion_tokens=c, finish_reason="tool_calls")
