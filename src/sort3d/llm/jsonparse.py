"""Parse JSON out of model text: strict ``json.loads`` first, then the first decodable JSON value.

Model output is data, never code: nothing here evaluates it.
"""

from __future__ import annotations

import json
import re
from typing import Any

from ..errors import Sort3DError

_FENCE = re.compile(r"^\s*```(?:json|JSON)?\s*(.*?)\s*```\s*$", re.S)


class JSONReplyError(Sort3DError):
    pass


def parse_json_reply(text: str | None, want: type | tuple[type, ...] = (dict, list)) -> Any:
    """Return the first JSON value of type ``want`` found in ``text``; JSONReplyError when there is none."""
    if text is None or not str(text).strip():
        raise JSONReplyError("the reply is empty")
    s = str(text).strip()
    m = _FENCE.match(s)
    if m:
        s = m.group(1)
    try:
        v = json.loads(s)
        if isinstance(v, want):
            return v
    except json.JSONDecodeError:
        pass
    dec = json.JSONDecoder()
    for k, ch in enumerate(s):
        if ch in "{[":
            try:
                v, _ = dec.raw_decode(s, k)
            except json.JSONDecodeError:
                continue
            if isinstance(v, want):
                return v
    names = want.__name__ if isinstance(want, type) else " or ".join(t.__name__ for t in want)
    raise JSONReplyError(f"no JSON {names} found in the reply: {s[:120]!r}")
