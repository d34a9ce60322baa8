"""A version stamp of everything the model is shown besides the scene: prompt files and tool schemas.

A benchmark run records it, and ``--resume`` refuses to continue a run made with other prompts.
"""

from __future__ import annotations

import hashlib
import json
from functools import lru_cache
from importlib import resources

PROMPT_PROTOCOL = 2  # bump when the way messages are assembled changes


@lru_cache(maxsize=1)
def prompt_version() -> str:
    h = hashlib.sha256(str(PROMPT_PROTOCOL).encode())
    folder = resources.files("sort3d.llm").joinpath("prompts")
    for item in sorted(folder.iterdir(), key=lambda p: p.name):
        if item.name.endswith(".md"):
            h.update(item.name.encode())
            h.update(item.read_bytes())
    from ..toolbox.registry import all_tools

    for _name, spec in sorted(all_tools().items()):
        h.update(json.dumps(spec.openai_tool(), sort_keys=True).encode())
    return f"p{PROMPT_PROTOCOL}-{h.hexdigest()[:12]}"
