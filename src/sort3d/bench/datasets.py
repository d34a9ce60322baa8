"""Benchmark statement readers: ReferIt3D (Nr3D / Sr3D csv), IRef-VLA (referential statements JSON)
and ScanRefer (JSON list of descriptions).

Every reader yields uniform :class:`Statement` records. Readers only parse and validate; the
evaluation protocol (drops, easy/hard, view-dependence, sampling) lives in ``sort3d.bench.protocol``.

- ReferIt3D csv: one statement per data row. The statement id is ``"<dataset>:<line>"`` where
  ``line`` is the row's line number in the file (header = line 1, first data row = line 2, the
  indexing Transcrib3D uses), so ids are stable for a given file. List columns (``tokens``,
  ``distractor_ids``, ``anchor_ids``, ``anchors_types``) are Python/JSON list literals and are parsed
  with ``ast.literal_eval`` (never ``eval``).
- IRef-VLA: ``{"scene_name", "regions": {rid: {sentence: [entry, ...]}}}``. Only the first entry of
  each sentence key is used (as the IRef-VLA dataloader does). The id is
  ``"irefvla:<scene>:<region>:<k>"`` with ``k`` the 0-based position of the sentence in its region.
- ScanRefer: a JSON list of ``{"scene_id", "object_id", "object_name", "ann_id", "description",
  "token"}``. The id is ``"scanrefer:<scene>:<object>:<ann>"``; ``object_name`` uses underscores for
  spaces. Whether the target is ``unique`` (the only object of its class in the scene) or
  ``multiple`` needs the scene, so the bench runner decides it when it loads the scene.

All problems raise :class:`DatasetError` naming the file, the line / key and the column.
"""

from __future__ import annotations

import ast
import csv
import json
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, TextIO

from sort3d.scene.limits import check_regular_file, loads_json

from ..errors import Sort3DError

__all__ = [
    "DatasetError",
    "Statement",
    "detect_dataset",
    "load_statements",
    "read_irefvla_statements",
    "read_referit3d_csv",
    "read_scanrefer_json",
]

IREFVLA_SUFFIX = "_referential_statements.json"

NR3D_REQUIRED = ("scan_id", "target_id", "utterance", "stimulus_id", "instance_type", "tokens",
                 "correct_guess", "mentions_target_class")
SR3D_REQUIRED = ("scan_id", "target_id", "utterance", "stimulus_id", "instance_type", "tokens",
                 "reference_type", "anchor_ids", "distractor_ids")


class DatasetError(Sort3DError):
    """A statements file is missing, malformed or inconsistent (message names file and field)."""


@dataclass
class Statement:
    """One referential statement, dataset-independent."""

    id: str
    dataset: str  # "nr3d" | "sr3d" | "irefvla" | "scanrefer"
    scan_id: str
    utterance: str
    target_id: int
    target_label: str
    stimulus_id: str | None = None
    tokens: list[str] | None = None
    reference_type: str | None = None  # Sr3D reference_type / IRef-VLA relation; None for Nr3D
    coarse_reference_type: str | None = None  # Sr3D coarse type / IRef-VLA relation_type
    anchor_ids: list[int] = field(default_factory=list)
    anchor_labels: list[str] = field(default_factory=list)
    distractor_ids: list[int] = field(default_factory=list)
    scene_path: str | None = None  # IRef-VLA: the scene folder holding the statements file
    region_id: str | None = None
    correct_guess: bool | None = None
    mentions_target_class: bool | None = None
    target_color_used: str | None = None
    target_size_used: str | None = None
    anchor_colors_used: list[str | None] = field(default_factory=list)  # IRef-VLA, per anchor
    anchor_sizes_used: list[str | None] = field(default_factory=list)
    flags: dict[str, bool] = field(default_factory=dict)  # Nr3D uses_*_lang
    line: int | None = None
    # IRef-VLA false statements (``--false-statements``): the variant kind, and what the answer must be
    variant: str | None = None  # false_target_color | false_target_class | false_anchor_color | false_anchor_class
    expect: str = "found"  # "found" for true statements, "not_found" for false ones
    # filled by sort3d.bench.protocol.annotate
    n_same_class: int | None = None
    hard: bool | None = None
    view_dep: bool | None = None
    unique: bool | None = None  # ScanRefer: the target is the only object of its class (set by the runner)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @property
    def categories(self) -> list[str]:
        out = []
        if self.hard is not None:
            out.append("hard" if self.hard else "easy")
        if self.view_dep is not None:
            out.append("view_dep" if self.view_dep else "view_indep")
        if self.unique is not None:
            out.append("unique" if self.unique else "multiple")
        return out


# ------------------------------------------------------------------------------------ helpers
def _parse_bool(value: str, where: str, column: str) -> bool:
    v = value.strip().lower()
    if v in ("true", "1", "yes", "t"):
        return True
    if v in ("false", "0", "no", "f"):
        return False
    raise DatasetError(f"{where}: column '{column}' must be True/False, got {value!r}")


def _parse_int(value: str, where: str, column: str) -> int:
    try:
        return int(str(value).strip())
    except (TypeError, ValueError):
        raise DatasetError(f"{where}: column '{column}' must be an integer, got {value!r}") from None


def _parse_list(value: str, where: str, column: str) -> list:
    text = (value or "").strip()
    if text == "":
        return []
    try:
        obj = ast.literal_eval(text)
    except (ValueError, SyntaxError, MemoryError, RecursionError):
        try:
            obj = loads_json(text)
        except ValueError:
            raise DatasetError(
                f"{where}: column '{column}' is not a list literal: {text[:80]!r}"
            ) from None
    if isinstance(obj, tuple):
        obj = list(obj)
    if not isinstance(obj, list):
        raise DatasetError(f"{where}: column '{column}' must be a list, got {text[:80]!r}")
    return obj


def _int_list(value: str, where: str, column: str) -> list[int]:
    items = _parse_list(value, where, column)
    out = []
    for x in items:
        if isinstance(x, bool) or not isinstance(x, (int, str)):
            raise DatasetError(f"{where}: column '{column}' must hold integer ids, got {x!r}")
        out.append(_parse_int(str(x), where, column))
    return out


def _str_list(value: str, where: str, column: str) -> list[str]:
    return [str(x) for x in _parse_list(value, where, column)]


# ------------------------------------------------------------------------------------ detection
def _check_file(path: Path) -> None:
    problem = check_regular_file(path)
    if problem is not None:
        raise DatasetError(f"{path}: {problem}")


@contextmanager
def _csv_file(path: Path, part: str) -> Iterator[TextIO]:
    """``path`` opened for the csv module; a read error becomes a ``DatasetError`` naming the file
    (``part``: what was being read, "csv header" or "csv")."""
    try:
        # utf-8-sig: a byte-order mark is not part of the first column's name
        with path.open(newline="", encoding="utf-8-sig") as fh:
            yield fh
    except OSError as e:
        raise DatasetError(f"{path}: cannot read statements file ({e.strerror})") from None
    except UnicodeDecodeError:
        raise DatasetError(f"{path}: not a UTF-8 text csv file") from None
    except csv.Error as e:
        raise DatasetError(f"{path}: malformed {part} ({e})") from None


def _csv_header(path: Path) -> list[str]:
    _check_file(path)
    with _csv_file(path, "csv header") as fh:
        header = next(csv.reader(fh), None)
    if not header:
        raise DatasetError(f"{path}: empty csv file (no header row)")
    names = [h.strip() for h in header]
    dup = sorted({h for h in names if h and names.count(h) > 1})
    if dup:
        raise DatasetError(f"{path}: the header names column(s) {dup} more than once; which one is meant is ambiguous")
    return names


def _read_json(p: Path) -> Any:
    """A statements JSON file (IRef-VLA, ScanRefer): regular file, UTF-8 (BOM allowed), bounded nesting."""
    if p.exists():
        _check_file(p)
    try:
        return loads_json(p.read_text(encoding="utf-8-sig"))
    except FileNotFoundError:
        raise DatasetError(f"{p}: statements file not found") from None
    except (OSError, UnicodeDecodeError) as e:
        raise DatasetError(f"{p}: cannot read statements file ({e})") from None
    except json.JSONDecodeError as e:
        raise DatasetError(f"{p}: invalid JSON ({e.msg} at line {e.lineno})") from None
    except ValueError as e:  # nested too deeply, integer literal too long
        raise DatasetError(f"{p}: invalid JSON ({e})") from None


def _first_dataset_value(path: Path) -> str | None:
    try:
        with path.open(newline="", encoding="utf-8-sig") as fh:
            reader = csv.DictReader(fh)
            reader.fieldnames = [f.strip() for f in (reader.fieldnames or [])]
            for row in reader:
                v = (row.get("dataset") or "").strip().lower()
                return v or None
    except UnicodeDecodeError:
        raise DatasetError(f"{path}: not a UTF-8 text csv file") from None
    except csv.Error as e:
        raise DatasetError(f"{path}: malformed csv ({e})") from None
    return None


def _json_kind(path: Path) -> str:
    """``"scanrefer"`` for a JSON list, ``"irefvla"`` otherwise (the readers validate the details)."""
    try:
        with path.open(encoding="utf-8-sig") as fh:
            head = fh.read(4096)
    except (OSError, UnicodeDecodeError) as e:
        raise DatasetError(f"{path}: cannot read statements file ({e})") from None
    return "scanrefer" if head.lstrip().startswith("[") else "irefvla"


def detect_dataset(path: str | Path) -> str:
    """``"nr3d"``, ``"sr3d"``, ``"irefvla"`` or ``"scanrefer"`` from the file's content (not only its name).

    A directory is IRef-VLA (it must contain ``*_referential_statements.json`` files). A ``.json``
    file is ScanRefer when it holds a list, else IRef-VLA (an object with a ``regions`` mapping). A csv
    is Sr3D/Nr3D by its ``dataset`` column, else by the presence of Sr3D's ``reference_type`` /
    ``anchor_ids`` columns.
    """
    p = Path(path)
    if not p.exists():
        raise DatasetError(f"{p}: statements file not found")
    if p.is_dir():
        if not _irefvla_files(p):
            raise DatasetError(f"{p}: directory holds no '*{IREFVLA_SUFFIX}' file")
        return "irefvla"
    if p.suffix.lower() == ".json":
        return _json_kind(p)
    header = _csv_header(p)
    if "dataset" in header:
        v = _first_dataset_value(p)
        if v in ("nr3d", "sr3d"):
            return v
    if "reference_type" in header or "anchor_ids" in header:
        return "sr3d"
    if "utterance" in header and "stimulus_id" in header:
        return "nr3d"
    raise DatasetError(
        f"{p}: cannot tell the dataset: not IRef-VLA JSON and the csv header has no "
        f"'dataset' / 'reference_type' / 'utterance'+'stimulus_id' columns (header: {header[:8]})"
    )


# ------------------------------------------------------------------------------------ ReferIt3D
def read_referit3d_csv(path: str | Path, dataset: str | None = None) -> list[Statement]:
    """Read a ReferIt3D csv (Nr3D or Sr3D) into statements (all rows; protocol drops come later)."""
    p = Path(path)
    ds = dataset or detect_dataset(p)
    if ds not in ("nr3d", "sr3d"):
        raise DatasetError(f"{p}: dataset must be 'nr3d' or 'sr3d' for a csv, got {ds!r}")
    header = _csv_header(p)
    required = NR3D_REQUIRED if ds == "nr3d" else SR3D_REQUIRED
    missing = [c for c in required if c not in header]
    if missing:
        raise DatasetError(f"{p}: {ds} csv is missing required column(s) {missing}")
    out: list[Statement] = []
    with _csv_file(p, "csv") as fh:
        reader = csv.DictReader(fh)
        reader.fieldnames = [f.strip() for f in (reader.fieldnames or [])]
        for k, row in enumerate(reader):
            line = k + 2
            where = f"{p}, line {line}"
            if None in row:  # more fields than the header
                raise DatasetError(f"{where}: row has more fields than the header")
            if any(row.get(c) is None for c in required):
                raise DatasetError(f"{where}: row has fewer fields than the header")
            out.append(_referit_row(row, ds, where, line))
    if not out:
        raise DatasetError(f"{p}: csv has a header but no statements")
    return out


def _referit_row(row: dict, ds: str, where: str, line: int) -> Statement:
    scan_id = row["scan_id"].strip()
    if not scan_id:
        raise DatasetError(f"{where}: column 'scan_id' is empty")
    utterance = row["utterance"].strip()
    if not utterance:
        raise DatasetError(f"{where}: column 'utterance' is empty")
    st = Statement(
        id=f"{ds}:{line}",
        dataset=ds,
        scan_id=scan_id,
        utterance=utterance,
        target_id=_parse_int(row["target_id"], where, "target_id"),
        target_label=row["instance_type"].strip(),
        stimulus_id=row["stimulus_id"].strip() or None,
        tokens=[t.lower() for t in _str_list(row["tokens"], where, "tokens")],
        line=line,
    )
    for col in ("correct_guess", "mentions_target_class"):
        v = row.get(col)
        if v is not None and v.strip() != "":
            setattr(st, col, _parse_bool(v, where, col))
    if ds == "sr3d":
        st.reference_type = row["reference_type"].strip() or None
        st.coarse_reference_type = (row.get("coarse_reference_type") or "").strip() or None
        st.anchor_ids = _int_list(row["anchor_ids"], where, "anchor_ids")
        st.distractor_ids = _int_list(row["distractor_ids"], where, "distractor_ids")
        if row.get("anchors_types") is not None:
            st.anchor_labels = _str_list(row["anchors_types"], where, "anchors_types")
    else:
        for col in ("uses_object_lang", "uses_spatial_lang", "uses_color_lang", "uses_shape_lang"):
            v = row.get(col)
            if v is not None and v.strip() != "":
                st.flags[col] = _parse_bool(v, where, col)
        if row.get("distractor_ids") is not None:
            st.distractor_ids = _int_list(row["distractor_ids"], where, "distractor_ids")
    return st


# ------------------------------------------------------------------------------------ IRef-VLA
def _irefvla_files(root: Path) -> list[Path]:
    return sorted(root.rglob(f"*{IREFVLA_SUFFIX}"))


def _id_of(value: Any, where: str, field_name: str) -> int:
    if isinstance(value, bool):
        raise DatasetError(f"{where}: field '{field_name}' must be an object id, got {value!r}")
    try:
        return int(str(value).strip())
    except (TypeError, ValueError):
        raise DatasetError(f"{where}: field '{field_name}' must be an object id, got {value!r}") from None


FALSE_KINDS = ("false_target_color", "false_target_class", "false_anchor_color", "false_anchor_class")


def _false_variants(e: dict, where: str) -> list[tuple[str, str]]:
    """(kind, sentence) pairs of an entry's ``false_statements`` (empty texts skipped)."""
    fs = e.get("false_statements")
    if fs is None:
        return []
    if not isinstance(fs, dict):
        raise DatasetError(f"{where}: field 'false_statements' must be an object")
    out: list[tuple[str, str]] = []
    for kind in ("false_target_color", "false_target_class"):
        v = fs.get(kind)
        if isinstance(v, str) and v.strip():
            out.append((kind, v.strip()))
    anchors = fs.get("false_anchors") or {}
    if not isinstance(anchors, dict):
        raise DatasetError(f"{where}: field 'false_statements.false_anchors' must be an object")
    for name in sorted(anchors):
        a = anchors[name]
        if not isinstance(a, dict):
            raise DatasetError(f"{where}: false_anchors.{name} must be an object")
        for kind in ("false_anchor_color", "false_anchor_class"):
            v = a.get(kind)
            if isinstance(v, str) and v.strip():
                out.append((kind, v.strip()))
    return out


def read_irefvla_statements(path: str | Path, false_statements: bool = False) -> list[Statement]:
    """Read an IRef-VLA ``<scene>_referential_statements.json`` (or every such file under a folder).

    With ``false_statements`` each statement's false variants (wrong target colour / class, wrong
    anchor colour / class) follow it as extra statements with ``variant`` set and
    ``expect == "not_found"``: the right answer to them is "that is not here"."""
    p = Path(path)
    if p.is_dir():
        files = _irefvla_files(p)
        if not files:
            raise DatasetError(f"{p}: directory holds no '*{IREFVLA_SUFFIX}' file")
        out: list[Statement] = []
        for f in files:
            out.extend(read_irefvla_statements(f, false_statements))
        return out
    data = _read_json(p)
    if not isinstance(data, dict) or not isinstance(data.get("regions"), dict):
        raise DatasetError(f"{p}: IRef-VLA statements JSON must be an object with a 'regions' mapping")
    scene = str(data.get("scene_name") or "").strip()
    if not scene:
        name = p.name
        scene = name[: -len(IREFVLA_SUFFIX)] if name.endswith(IREFVLA_SUFFIX) else p.parent.name
    out = []
    for rid, sentences in data["regions"].items():
        if not isinstance(sentences, dict):
            raise DatasetError(f"{p}: region {rid!r} must map sentences to entry lists")
        for k, (sentence, entries) in enumerate(sentences.items()):
            where = f"{p}, region {rid!r}, statement {sentence[:60]!r}"
            if not isinstance(entries, list) or not entries:
                raise DatasetError(f"{where}: must hold a non-empty list of entries")
            entry = entries[0]  # the IRef-VLA dataloader keeps only the first entry per sentence
            if not isinstance(entry, dict):
                raise DatasetError(f"{where}: entry must be an object")
            for key in ("target_index", "target_class", "relation"):
                if key not in entry:
                    raise DatasetError(f"{where}: entry is missing field '{key}'")
            anchors = entry.get("anchors") or {}
            if not isinstance(anchors, dict):
                raise DatasetError(f"{where}: field 'anchors' must be an object")
            a_ids, a_labels, a_colors, a_sizes = [], [], [], []
            for name in sorted(anchors):
                a = anchors[name]
                if not isinstance(a, dict) or "index" not in a:
                    raise DatasetError(f"{where}: anchor {name!r} must be an object with 'index'")
                a_ids.append(_id_of(a["index"], where, f"anchors.{name}.index"))
                a_labels.append(str(a.get("class", "")))
                a_colors.append(str(a.get("color_used") or "") or None)
                a_sizes.append(str(a.get("size_used") or "") or None)
            distractors = entry.get("distractor_ids") or []
            if not isinstance(distractors, list):
                raise DatasetError(f"{where}: field 'distractor_ids' must be a list")
            base = dict(
                    id=f"irefvla:{scene}:{rid}:{k}",
                    dataset="irefvla",
                    scan_id=scene,
                    utterance=str(sentence).strip(),
                    target_id=_id_of(entry["target_index"], where, "target_index"),
                    target_label=str(entry["target_class"]),
                    reference_type=str(entry["relation"]),
                    coarse_reference_type=(str(entry["relation_type"]) if entry.get("relation_type") else None),
                    anchor_ids=a_ids,
                    anchor_labels=a_labels,
                    distractor_ids=[_id_of(d, where, "distractor_ids") for d in distractors],
                    scene_path=str(p.parent),
                    region_id=str(rid),
                    target_color_used=str(entry.get("target_color_used") or "") or None,
                    target_size_used=str(entry.get("target_size_used") or "") or None,
                    anchor_colors_used=a_colors,
                    anchor_sizes_used=a_sizes,
            )
            out.append(Statement(**base))  # type: ignore[arg-type]
            if false_statements:
                seen_kinds: dict[str, int] = {}
                for kind, text in _false_variants(entry, where):
                    j = seen_kinds[kind] = seen_kinds.get(kind, 0) + 1
                    out.append(Statement(**{**base, "id": f"{base['id']}:{kind}:{j}", "utterance": text,
                                            "variant": kind, "expect": "not_found"}))  # type: ignore[arg-type]
    if not out:
        raise DatasetError(f"{p}: no statements in any region")
    return out


# ------------------------------------------------------------------------------------ ScanRefer
SCANREFER_REQUIRED = ("scene_id", "object_id", "description")


def read_scanrefer_json(path: str | Path) -> list[Statement]:
    """Read a ScanRefer JSON list (``ScanRefer_filtered_*.json``) into statements."""
    p = Path(path)
    data = _read_json(p)
    if not isinstance(data, list):
        raise DatasetError(f"{p}: ScanRefer JSON must be a list of descriptions")
    out: list[Statement] = []
    seen: set[str] = set()
    for k, e in enumerate(data):
        where = f"{p}, entry {k}"
        if not isinstance(e, dict):
            raise DatasetError(f"{where}: must be an object")
        for key in SCANREFER_REQUIRED:
            if key not in e:
                raise DatasetError(f"{where}: missing field '{key}'")
        scene = str(e["scene_id"]).strip()
        if not scene:
            raise DatasetError(f"{where}: field 'scene_id' is empty")
        desc = e["description"]
        if not isinstance(desc, str) or not desc.strip():
            raise DatasetError(f"{where}: field 'description' must be a non-empty string")
        obj = _id_of(e["object_id"], where, "object_id")
        ann = str(e.get("ann_id", k)).strip()
        sid = f"scanrefer:{scene}:{obj}:{ann}"
        if sid in seen:
            sid = f"{sid}:{k}"
        seen.add(sid)
        tokens = e.get("token")
        if tokens is not None and not (isinstance(tokens, list) and all(isinstance(t, str) for t in tokens)):
            raise DatasetError(f"{where}: field 'token' must be a list of strings")
        out.append(Statement(
            id=sid,
            dataset="scanrefer",
            scan_id=scene,
            utterance=" ".join(desc.split()),
            target_id=obj,
            target_label=str(e.get("object_name") or "").replace("_", " ").strip(),
            tokens=[t.lower() for t in tokens] if tokens else desc.lower().split(),
            line=k,
        ))
    if not out:
        raise DatasetError(f"{p}: no descriptions")
    return out


# ------------------------------------------------------------------------------------ dispatch
def load_statements(path: str | Path, dataset: str | None = None, false_statements: bool = False) -> list[Statement]:
    """Read any supported statements file (auto-detected unless ``dataset`` is given).
    ``false_statements`` adds IRef-VLA's false variants (an error for other datasets)."""
    ds = dataset or detect_dataset(path)
    if false_statements and ds != "irefvla":
        raise DatasetError(f"{path}: false statements exist only in IRef-VLA statement files, not {ds}")
    if ds == "irefvla":
        return read_irefvla_statements(path, false_statements)
    if ds == "scanrefer":
        return read_scanrefer_json(path)
    if ds in ("nr3d", "sr3d"):
        return read_referit3d_csv(path, ds)
    raise DatasetError(f"{path}: unknown dataset {ds!r} (expected nr3d, sr3d, irefvla or scanrefer)")
