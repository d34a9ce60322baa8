"""The deterministic offline compiler: English referring expressions and navigation commands -> Program.

``compile_utterance(utterance, scene)`` is the entry point; see ``compiler.py`` and docs/language.md.
"""

from .compiler import compile_utterance, explain_parse

__all__ = ["compile_utterance", "explain_parse"]
