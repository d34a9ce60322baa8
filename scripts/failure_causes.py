"""Failure table by cause for `sort3d bench ground` runs (docs/language.md, "Error analysis by cause").

    python3 scripts/failure_causes.py OUT_DIR [OUT_DIR ...]

Each OUT_DIR is a `--out` folder of `sort3d bench ground`; its `results.jsonl` is read and every
statement is put in the first matching cause, decided from the record alone: correct; no answer;
wrong class (label variant when the predicted and gold labels share a word or are listed as synonyms
in the lexicon, else another noun); right class with a program that only selects (no usable
constraint); with ignored words (words not understood: missing anchors, parts, unknown words);
view-dependent; several constraints; one constraint. One column per folder.
"""

from __future__ import annotations

import json
import sys
from collections import Counter
from pathlib import Path

from sort3d.language.lexicon import NOUN_SYNONYMS
from sort3d.scene.labels import normalize

CAUSES = {
    "correct": "correct",
    "words": "right class, words not understood (missing anchors, parts, unknown words)",
    "view": "right class, view-dependent: observer / side reading",
    "select": "right class, no usable constraint (select only)",
    "several": "right class, several constraints combined",
    "one": "right class, one constraint: toolbox ranking or attribute",
    "variant": "wrong class: label variant",
    "noun": "wrong class: another noun taken as the target",
    "none": "no answer (target class not in the scene or nothing understood)",
}


def _variant(a: str, b: str) -> bool:
    a, b = normalize(a), normalize(b)
    if set(a.split()) & set(b.split()):
        return True
    return any((a == k and b in v) or (b == k and a in v) for k, v in NOUN_SYNONYMS.items())


def cause(rec: dict) -> str:
    """The cause of one bench record (see the module docstring)."""
    if rec.get("correct"):
        return "correct"
    if rec.get("prediction") is None:
        return "none"
    if rec.get("label") != rec.get("target_label"):
        return "variant" if _variant(rec.get("label") or "", rec.get("target_label") or "") else "noun"
    prog = rec.get("program") or {}
    calls = [s for s in prog.get("steps", []) if s.get("op") == "call" and s.get("tool") not in ("select", "intersect")]
    if not calls:
        return "select"
    if prog.get("ignored_words"):
        return "words"
    if rec.get("view_dep"):
        return "view"
    return "several" if len(calls) > 1 else "one"


def main(folders: list[str]) -> int:
    if not folders:
        print(__doc__)
        return 2
    tables = []
    for f in folders:
        path = Path(f) / "results.jsonl"
        if not path.is_file():
            print(f"error: {path} not found (a `sort3d bench ground --out` folder is needed)", file=sys.stderr)
            return 2
        with path.open(encoding="utf-8") as fh:
            tables.append(Counter(cause(json.loads(line)) for line in fh if line.strip()))
    print("| cause | " + " | ".join(Path(f).name for f in folders) + " |")
    print("|---|" + "---|" * len(folders))
    for key, text in CAUSES.items():
        print(f"| {text} | " + " | ".join(str(t[key]) for t in tables) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
