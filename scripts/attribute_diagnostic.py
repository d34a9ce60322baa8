"""How well the target's own attribute words tell it from the other objects of its class (docs/language.md).

    python3 scripts/attribute_diagnostic.py SCENES_DIR OUT_DIR [OUT_DIR ...]

Each OUT_DIR is a `--out` folder of `sort3d bench ground` on a ScanNet set (its `results.jsonl` is read;
SCENES_DIR holds the scenes, `<scan>.json`). For every statement whose gold object has 2+ objects of its
(normalised) class in the scene and whose parsed target carries a colour, lightness, size or shape word,
each such word is scored alone (`attribute_score`) on the objects of the gold's class: top-1 is the share
of words for which the gold object scores best (ties share the credit), chance the mean 1 / class size,
and rank the gold's mean rank percentile among its class (0 = best, 0.5 = chance). The answer of the
run is not used, only its statements.
"""

from __future__ import annotations

import json
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

from sort3d.language.compiler import compile_debug
from sort3d.scene import attributes as A
from sort3d.scene.io import load_scene

CATEGORIES = ("colour", "lightness", "size", "shape")


def category(atoms: list[str]) -> str | None:
    if any(a in A.COLOR_WORDS or a in A.COLOR_BASES for a in atoms):
        return "colour"
    if any(a in A.LIGHTNESS_WORDS for a in atoms):
        return "lightness"
    if any(a in A.SIZE_WORDS for a in atoms):
        return "size"
    if any(a in A.SHAPE_WORDS for a in atoms):
        return "shape"
    return None


def diagnose(scenes: Path, out_dir: Path) -> dict[str, tuple[int, float, float, float]]:
    agg: dict[str, list[float]] = defaultdict(lambda: [0, 0.0, 0.0, 0.0])
    cache: dict[str, object] = {}
    for line in (out_dir / "results.jsonl").open():
        r = json.loads(line)
        scan = r.get("scan_id")
        if scan not in cache:
            if len(cache) > 40:
                cache.clear()
            cache[scan] = load_scene(scenes / f"{scan}.json")
        sc = cache[scan]
        ids = sc.ids.tolist()
        if r.get("target_id") not in ids:
            continue
        g = ids.index(r["target_id"])
        norm = sc.cache.norm_labels
        rows = np.array([k for k in range(sc.n) if norm[k] == norm[g]])
        if len(rows) < 2:
            continue
        try:
            _, parse, _ = compile_debug(r["utterance"], sc)
        except Exception:  # a sentence the compiler cannot read says nothing here
            continue
        if parse is None or parse.target is None:
            continue
        gi = int(np.flatnonzero(rows == g)[0])
        for w in parse.target.attrs:
            atoms = A.parse_attribute(w)
            cat = category(atoms) if atoms else None
            if cat is None:
                continue
            s = A.attribute_score(sc, rows, w)
            top = np.isclose(s, s.max())
            better = float((s > s[gi] + 1e-12).sum())
            ties = float(np.isclose(s, s[gi]).sum() - 1)
            for key in (cat, "all"):
                a = agg[key]
                a[0] += 1
                a[1] += (1.0 / top.sum()) if top[gi] else 0.0
                a[2] += 1.0 / len(rows)
                a[3] += (better + ties / 2) / (len(rows) - 1)
    return {k: (int(v[0]), 100 * v[1] / v[0], 100 * v[2] / v[0], v[3] / v[0]) for k, v in agg.items()}


def main(argv: list[str]) -> int:
    if len(argv) < 2:
        print(__doc__)
        return 2
    scenes = Path(argv[0])
    print("| run | words | n | top-1 % | chance % | mean rank (0.5 = chance) |")
    print("|---|---|---|---|---|---|")
    for d in argv[1:]:
        res = diagnose(scenes, Path(d))
        for k in ("all", *CATEGORIES):
            if k in res:
                n, t1, ch, pct = res[k]
                print(f"| {Path(d).name} | {k} | {n} | {t1:.1f} | {ch:.1f} | {pct:.3f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
