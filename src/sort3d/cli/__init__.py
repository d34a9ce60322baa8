"""The ``sort3d`` command line.

``base.py`` holds the typer apps and shared helpers; each command module registers its commands on
import: ``core.py`` (ground, demo, bench ground / toolbox / speed, tools, scene). A feature adds its
own module here and one import line below.
"""

from __future__ import annotations

from . import (
    caption,  # noqa: F401  (sort3d caption, sort3d bench caption)
    chat,  # noqa: F401  (sort3d chat)
    core,  # noqa: F401  (registers the core commands)
    fuzz,  # noqa: F401  (sort3d bench fuzz)
    indirect,  # noqa: F401  (sort3d bench indirect)
    llm,  # noqa: F401  (sort3d bench prompt-size; LLM helpers for bench ground)
    measure,  # noqa: F401  (sort3d bench llm-only)
    ros,  # noqa: F401  (sort3d ros, sort3d bench ros)
    scale,  # noqa: F401  (sort3d bench scale)
    serve,  # noqa: F401  (sort3d serve, sort3d bench serve)
    view,  # noqa: F401  (sort3d view, sort3d bench view)
)
from .base import app


def main() -> None:  # console-script entry point
    app()


__all__ = ["app", "main"]
