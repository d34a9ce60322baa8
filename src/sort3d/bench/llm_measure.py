"""The LLM-only grounding run behind ``sort3d bench llm-only``.

    sort3d bench llm-only --statements sr3d_dev.csv --scenes scannet/scenes --out DIR \
        --llm-base-url http://127.0.0.1:8765/v1 --llm-model smollm2 [--sample 50] [--set key=value]

``llm_only_bench`` runs ``sort3d.bench.runner.run_ground_bench`` with the LLM engine and returns the
summary's LLM figures: the answers the model picked itself (``model_picks``), its own accuracy
(``llm_only_accuracy`` = the summary's ``accuracy_model``), fallbacks by reason, tokens and cost.
Prompt sizes are ``sort3d bench prompt-size`` (``sort3d.bench.prompt_size``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any


def llm_only_bench(statements: Path, scenes: Path, out_dir: Path, cfg: Any, *, sample: int | None = 50,
                   seed: int = 0, concurrency: int = 1) -> dict[str, Any]:
    """The grounding benchmark with the LLM engine; the LLM-only figures leave the fallback out."""
    from .runner import default_grounder, run_ground_bench

    s = run_ground_bench(Path(statements), Path(scenes), Path(out_dir), default_grounder("llm", cfg),
                         engine_name=f"llm:{cfg.model}", sample=sample, seed=seed, concurrency=concurrency,
                         progress=False, abort_after_errors=None, engine_settings=cfg.answer_settings())
    keys = ("n", "accuracy", "fallbacks", "fallbacks_by_reason", "provider_failures", "filter_recall", "tokens",
            "tokens_per_statement", "cost_usd", "wall_time_s")
    out = {k: s.get(k) for k in keys}
    out["llm_only_accuracy"] = s.get("accuracy_model")
    out["model_picks"] = s.get("n_model", 0)
    return out
