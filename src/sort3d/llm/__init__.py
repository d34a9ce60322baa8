"""The LLM engine (the SORT3D method): object filter + tool-calling agent over our toolbox.

Entry point: ``sort3d.llm.agent.ground_llm(scene, utterance, config) -> LLMGrounding``. The ``openai``
package is only imported when a request is actually sent (install with ``pip install 'sort3d[llm]'``).
"""

from .config import LLMConfig, LLMConfigError, load_config

__all__ = ["LLMConfig", "LLMConfigError", "load_config", "ground_llm", "LLMGrounding", "LLMRun"]


def __getattr__(name: str) -> object:
    if name in ("ground_llm", "LLMGrounding", "LLMRun"):
        from . import agent

        return getattr(agent, name)
    raise AttributeError(name)
