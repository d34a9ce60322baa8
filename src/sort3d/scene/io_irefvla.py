"""IRef-VLA / VLA-3D scene folders: ``<scene>_object_result.csv`` (+ optional free-space PLY, region csv).

Mapping (docs/formats.md): yaw boxes from ``object_bbox_c*/[xyz]length/heading`` (AABB from the rotated
corners), ``raw_label`` as label (``nyu_label`` kept), colour = ``object_color_r1/g1/b1``, colour names =
the scheme names whose point share is > 0.25 (in order), front = ``object_front_heading`` (``_`` =
unknown), ``region_id``; free space from ``<scene>_free_space_pc_result.ply`` (x, y, z, region_id);
regions from ``<scene>_region_result.csv``.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Any

import numpy as np

from . import limits
from .conventions import IREFVLA
from .io import SceneFormatError
from .model import Region, Scene

OBJECT_SUFFIX = "_object_result.csv"
REGION_SUFFIX = "_region_result.csv"
FREE_SUFFIX = "_free_space_pc_result.ply"

REQUIRED = [
    "object_id",
    "raw_label",
    "object_bbox_cx",
    "object_bbox_cy",
    "object_bbox_cz",
    "object_bbox_xlength",
    "object_bbox_ylength",
    "object_bbox_zlength",
    "object_bbox_heading",
]
COLOR_SHARE_MIN = 0.25  # IRef-VLA statements use a colour only when its point share is > 0.25
_MISSING = {"", "_", "n/a", "na", "none", "nan"}


def _missing(v: str | None) -> bool:
    return v is None or v.strip().lower() in _MISSING


def _read_csv(path: Path) -> tuple[list[str], list[dict[str, Any]]]:
    problem = limits.check_regular_file(path)
    if problem is not None:
        raise SceneFormatError(f"{path}: {problem}")
    try:
        # utf-8-sig: a byte-order mark is not part of the first column's name
        with path.open(newline="", encoding="utf-8-sig") as f:
            reader = csv.DictReader(f)
            header = [h.strip() for h in (reader.fieldnames or [])]
            dup = sorted({h for h in header if header.count(h) > 1})
            if dup:
                raise SceneFormatError(f"{path}: duplicated column(s) {dup} in the header")
            reader.fieldnames = header
            rows = []
            for k, row in enumerate(reader):
                if k >= limits.MAX_OBJECTS:
                    raise SceneFormatError(f"{path}: more than {limits.MAX_OBJECTS} rows")
                rows.append(row)
    except FileNotFoundError:
        raise SceneFormatError(f"{path}: no such file") from None
    except (UnicodeDecodeError, csv.Error) as e:
        raise SceneFormatError(f"{path}: not a readable CSV file ({type(e).__name__}: {e})") from None
    except OSError as e:
        raise SceneFormatError(f"{path}: cannot read the file ({e.strerror})") from None
    return header, rows


def _float(path: Path, where: str, col: str, v: str | None) -> float:
    if _missing(v):
        what = "NaN" if v is not None and v.strip().lower() == "nan" else "missing value"
        raise SceneFormatError(f"{path}: {where}: {what} for {col}")
    try:
        x = float(v)  # type: ignore[arg-type]  # _missing(v) excluded None
    except ValueError:
        raise SceneFormatError(f"{path}: {where}: {col} must be a number, got {_cut(v)}") from None
    if not math.isfinite(x):
        raise SceneFormatError(f"{path}: {where}: {col} is not finite ({_cut(v)})")
    if abs(x) > limits.MAX_COORD_M:
        raise SceneFormatError(f"{path}: {where}: {col} is {x:g}, outside the accepted range ±{limits.MAX_COORD_M:g}")
    return x


def _cut(v: str | None, n: int = 40) -> str:
    r = repr(v)
    return r if len(r) <= n else r[: n - 3] + "..."


def _int(path: Path, where: str, col: str, v: str | None) -> int:
    if _missing(v):
        raise SceneFormatError(f"{path}: {where}: missing value for {col}")
    text = (v or "").strip()
    try:
        i = int(text)
    except ValueError:
        try:
            x = float(text)
        except ValueError:
            raise SceneFormatError(f"{path}: {where}: {col} must be an integer, got {_cut(v)}") from None
        if not math.isfinite(x) or not x.is_integer():
            raise SceneFormatError(f"{path}: {where}: {col} must be an integer, got {_cut(v)}") from None
        i = int(x)
    if not limits.id_in_range(i):
        raise SceneFormatError(f"{path}: {where}: {col} {_cut(v)} is outside the signed 64-bit integer range")
    return i


def find_files(folder: Path) -> tuple[Path, Path | None, Path | None]:
    """(object csv, region csv or None, free-space ply or None) of an IRef-VLA scene folder or object csv."""
    folder = Path(folder)
    if folder.is_file():
        obj = folder
        if not obj.name.endswith(OBJECT_SUFFIX):
            raise SceneFormatError(f"{obj}: not an IRef-VLA object file (expected *{OBJECT_SUFFIX})")
        folder = obj.parent
        stem = obj.name[: -len(OBJECT_SUFFIX)]
    else:
        cands = sorted(folder.glob(f"*{OBJECT_SUFFIX}"))
        if not cands:
            raise SceneFormatError(f"{folder}: no *{OBJECT_SUFFIX} file in this folder")
        if len(cands) > 1:
            raise SceneFormatError(
                f"{folder}: several *{OBJECT_SUFFIX} files ({', '.join(c.name for c in cands)}); pass one file"
            )
        obj = cands[0]
        stem = obj.name[: -len(OBJECT_SUFFIX)]
    reg = folder / f"{stem}{REGION_SUFFIX}"
    free = folder / f"{stem}{FREE_SUFFIX}"
    return obj, (reg if reg.exists() else None), (free if free.exists() else None)


def read_regions(path: Path) -> list[Region]:
    header, rows = _read_csv(path)
    need = ["region_id", "region_bbox_cx", "region_bbox_cy", "region_bbox_cz", "region_bbox_xlength",
            "region_bbox_ylength", "region_bbox_zlength"]
    missing = [c for c in need if c not in header]
    if missing:
        raise SceneFormatError(f"{path}: missing column(s) {missing}")
    out = []
    seen: set[int] = set()
    for k, r in enumerate(rows):
        where = f"row {k + 2}"
        rid = _int(path, where, "region_id", r.get("region_id"))
        if rid in seen:
            raise SceneFormatError(f"{path}: {where}: duplicate region_id {rid}")
        seen.add(rid)
        c = [_float(path, where, f"region_bbox_c{a}", r.get(f"region_bbox_c{a}")) for a in "xyz"]
        s = [_float(path, where, f"region_bbox_{a}length", r.get(f"region_bbox_{a}length")) for a in "xyz"]
        if min(s) < 0:
            raise SceneFormatError(f"{path}: {where} (region {rid}): negative region size {s}")
        h = 0.0 if _missing(r.get("region_bbox_heading")) else _float(
            path, where, "region_bbox_heading", r.get("region_bbox_heading")
        )
        label = (r.get("region_label") or "").strip()
        out.append(Region(id=rid, label=label, center=np.array(c), size=np.array(s), heading=h))
    return out


def load_irefvla(path: str | Path, estimate_free: bool = True) -> Scene:
    """Load an IRef-VLA scene folder (or its ``*_object_result.csv``)."""
    obj_path, reg_path, free_path = find_files(Path(path))
    header, rows = _read_csv(obj_path)
    missing = [c for c in REQUIRED if c not in header]
    if missing:
        raise SceneFormatError(f"{obj_path}: missing column(s) {missing}")
    n = len(rows)
    ids = np.empty(n, dtype=np.int64)
    centers = np.empty((n, 3))
    sizes = np.empty((n, 3))
    heads = np.empty(n)
    colors = np.full((n, 3), np.nan)
    fronts = np.full((n, 2), np.nan)
    region_ids = np.full(n, -1, dtype=np.int64)
    labels: list[str] = []
    nyu: list[str | None] = []
    names: list[list[str]] = []
    first: dict[int, int] = {}
    for k, r in enumerate(rows):
        where = f"row {k + 2}"
        oid = _int(obj_path, where, "object_id", r.get("object_id"))
        where = f"row {k + 2} (object {oid})"
        if oid in first:
            raise SceneFormatError(f"{obj_path}: {where}: duplicate object_id {oid} (also row {first[oid] + 2})")
        first[oid] = k
        ids[k] = oid
        centers[k] = [_float(obj_path, where, f"object_bbox_c{a}", r.get(f"object_bbox_c{a}")) for a in "xyz"]
        sizes[k] = [_float(obj_path, where, f"object_bbox_{a}length", r.get(f"object_bbox_{a}length")) for a in "xyz"]
        if sizes[k].max() > limits.MAX_SIZE_M:
            raise SceneFormatError(
                f"{obj_path}: {where}: box size {sizes[k].max():g} m is larger than the accepted {limits.MAX_SIZE_M:g} m"
            )
        if sizes[k].min() < 0:
            bad = int(np.argmin(sizes[k]))
            raise SceneFormatError(
                f"{obj_path}: {where}: object_bbox_{'xyz'[bad]}length is negative ({sizes[k][bad]:g})"
            )
        heads[k] = _float(obj_path, where, "object_bbox_heading", r.get("object_bbox_heading"))
        raw = (r.get("raw_label") or "").strip()
        nl = None if _missing(r.get("nyu_label")) else r["nyu_label"].strip()
        if not raw:
            if nl is None:
                raise SceneFormatError(f"{obj_path}: {where}: raw_label and nyu_label are both empty")
            raw = nl
        if len(raw) > limits.MAX_LABEL_CHARS or (nl is not None and len(nl) > limits.MAX_LABEL_CHARS):
            raise SceneFormatError(f"{obj_path}: {where}: label longer than {limits.MAX_LABEL_CHARS} characters")
        labels.append(raw)
        nyu.append(nl)
        if not _missing(r.get("region_id")):
            region_ids[k] = _int(obj_path, where, "region_id", r.get("region_id"))
        fh = r.get("object_front_heading")
        if not _missing(fh):
            a = _float(obj_path, where, "object_front_heading", fh)
            fronts[k] = [math.cos(a), math.sin(a)]
        rgb = [r.get(f"object_color_{c}1") for c in "rgb"]
        if not any(_missing(v) for v in rgb):
            colors[k] = [_float(obj_path, where, f"object_color_{c}1", v) for c, v in zip("rgb", rgb, strict=True)]
            if (colors[k] < 0).any() or (colors[k] > 255).any():
                raise SceneFormatError(f"{obj_path}: {where}: colour values must be in 0..255, got {colors[k].tolist()}")
        kept = []
        for j in (1, 2, 3):
            nm = r.get(f"object_color_scheme{j}")
            share = r.get(f"object_color_scheme_percentage{j}")
            if _missing(nm) or _missing(share):
                continue
            if _float(obj_path, where, f"object_color_scheme_percentage{j}", share) > COLOR_SHARE_MIN:
                kept.append(str(nm).strip().lower())
        names.append(kept)

    c, s = np.abs(np.cos(heads)), np.abs(np.sin(heads))
    half = np.stack([c * sizes[:, 0] / 2 + s * sizes[:, 1] / 2, s * sizes[:, 0] / 2 + c * sizes[:, 1] / 2,
                     sizes[:, 2] / 2], axis=1) if n else np.zeros((0, 3))
    scene_id = obj_path.name[: -len(OBJECT_SUFFIX)]
    scene = Scene(
        scene_id=scene_id,
        ids=ids,
        labels=labels,
        aabb_min=centers - half,
        aabb_max=centers + half,
        obb_center=centers,
        obb_size=sizes,
        obb_heading=heads,
        has_obb=np.ones(n, dtype=bool),
        colors=colors,
        fronts=fronts,
        captions=[None] * n,
        nyu_labels=nyu,
        color_names=names,
        region_ids=region_ids,
        regions=read_regions(reg_path) if reg_path is not None else [],
        dataset="irefvla",
        conventions=IREFVLA,
        source_path=str(obj_path.parent),
    )
    if free_path is not None:
        from .freespace import read_free_space_ply

        try:
            pts, reg = read_free_space_ply(free_path)
        except ValueError as e:
            raise SceneFormatError(str(e)) from None
        scene.free_space = pts
        scene.free_space_source = "file"
        scene.free_space_region_ids = reg
    elif estimate_free:
        from .freespace import attach_estimated_free_space

        attach_estimated_free_space(scene)
    return scene
