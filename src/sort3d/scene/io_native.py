"""The native scene JSON format: reading (with validation), writing, round trip.

The format is the one of ``shared/data/scannet/scenes/*.json`` extended with optional fields; the full
schema is in ``docs/formats.md``. Every error names the source and the field, e.g.
``scene0000_00.json: objects[3] (id 7): size has a negative value -0.2``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from . import limits
from .io import SceneFormatError
from .model import Region, Scene

FORMAT_VERSION = 1


def _is_num(x: Any) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool)


def _is_int(x: Any) -> bool:
    if isinstance(x, bool):
        return False
    if isinstance(x, int):
        return True
    return isinstance(x, float) and math.isfinite(x) and x.is_integer()


def _type_name(x: Any) -> str:
    return "null" if x is None else type(x).__name__


def _short(x: Any, n: int = 40) -> str:
    """``repr`` of a value, cut to ``n`` characters (a 1 MB string never reaches an error message)."""
    if isinstance(x, int) and not isinstance(x, bool) and abs(x) >= 10**30:
        digits = len(str(abs(x))) if abs(x) < 10**4000 else None
        return f"an integer of {digits} digits" if digits else "an integer of more than 4000 digits"
    r = repr(x)
    return r if len(r) <= n else r[: n - 3] + "..."


# what is wrong with a value that should be a finite number: not a number, too large, not finite
_NUMBER_PROBLEMS = ("must be a number, got {type} {short}", "is too large ({short})", "is not finite ({raw})")
_ELEMENT_PROBLEMS = ("must contain numbers, got {type} {short}", "contains a number too large for a float ({short})",
                     "contains a non-finite value ({raw})")


class _Ctx:
    """Error helper bound to one source name."""

    def __init__(self, source: str):
        self.source = source

    def fail(self, where: str, msg: str) -> SceneFormatError:
        return SceneFormatError(f"{self.source}: {where}: {msg}" if where else f"{self.source}: {msg}")

    def vec(self, v: Any, n: int, where: str, field: str) -> list[float]:
        if not isinstance(v, list | tuple):
            raise self.fail(where, f"{field} must be a list of {n} numbers, got {_type_name(v)}")
        if len(v) != n:
            raise self.fail(where, f"{field} must have {n} values, got {len(v)}")
        out = [self._float(x, where, field, _ELEMENT_PROBLEMS) for x in v]
        bad = limits.coord_problem(out)
        if bad is not None:
            raise self.fail(where, f"{field} {bad}")
        return out

    def _float(self, v: Any, where: str, field: str, problems: tuple[str, str, str]) -> float:
        """``v`` as a finite float; else the error of ``problems`` (not a number, too large for a float,
        not finite; templates over ``{type}``, ``{short}`` and ``{raw}``)."""
        if not _is_num(v):
            problem = problems[0]
        else:
            try:
                x = float(v)
            except OverflowError:
                problem = problems[1]
            else:
                if math.isfinite(x):
                    return x
                problem = problems[2]
        raise self.fail(where, f"{field} " + problem.format(type=_type_name(v), short=_short(v), raw=v))

    def num(self, v: Any, where: str, field: str) -> float:
        x = self._float(v, where, field, _NUMBER_PROBLEMS)
        if abs(x) > limits.MAX_COORD_M:
            raise self.fail(where, f"{field} is {x:g}, outside the accepted range ±{limits.MAX_COORD_M:g}")
        return x

    def ident(self, v: Any, where: str, field: str) -> int:
        if not _is_int(v):
            raise self.fail(where, f"{field} must be an integer, got {_type_name(v)} {_short(v)}")
        i = int(v)
        if not limits.id_in_range(i):
            raise self.fail(where, f"{field} {_short(v)} is outside the signed 64-bit integer range")
        return i

    def nonneg(self, vals: list[float], where: str, field: str) -> list[float]:
        for x in vals:
            if x < 0:
                raise self.fail(where, f"{field} has a negative value {x}")
            if x > limits.MAX_SIZE_M:
                raise self.fail(where, f"{field} has {x:g}, larger than the accepted {limits.MAX_SIZE_M:g} m")
        return vals

    def opt_str(self, v: Any, where: str, field: str, max_chars: int = limits.MAX_CAPTION_CHARS) -> str | None:
        if v is None:
            return None
        if not isinstance(v, str):
            raise self.fail(where, f"{field} must be a string or null, got {_type_name(v)}")
        if len(v) > max_chars:
            raise self.fail(where, f"{field} has {len(v)} characters, more than the {max_chars} accepted")
        return v


def _box_half_extent(size: np.ndarray, heading: np.ndarray) -> np.ndarray:
    c, s = np.abs(np.cos(heading)), np.abs(np.sin(heading))
    return np.stack(
        [c * size[..., 0] / 2 + s * size[..., 1] / 2, s * size[..., 0] / 2 + c * size[..., 1] / 2, size[..., 2] / 2],
        axis=-1,
    )


def _parse_object(o: Any, k: int, ctx: _Ctx) -> dict[str, Any]:
    if not isinstance(o, dict):
        raise ctx.fail(f"objects[{k}]", f"each object must be a JSON object, got {_type_name(o)}")
    if "id" not in o:
        raise ctx.fail(f"objects[{k}]", "missing field 'id'")
    oid = ctx.ident(o["id"], f"objects[{k}]", "id")
    where = f"objects[{k}] (id {oid})"
    if "label" not in o:
        raise ctx.fail(where, "missing field 'label'")
    label = o["label"]
    if not isinstance(label, str):
        raise ctx.fail(where, f"label must be a string, got {_type_name(label)}")
    if not label.strip():
        raise ctx.fail(where, "label is empty")
    if len(label.strip()) > limits.MAX_LABEL_CHARS:
        raise ctx.fail(where, f"label has {len(label.strip())} characters, more than the {limits.MAX_LABEL_CHARS} accepted")

    obb = o.get("obb")
    if obb is None and o.get("heading") is not None and "center" in o and "size" in o:
        # extension: center / size / heading describe an oriented box (the make_scene convention)
        ctx.num(o["heading"], where, "heading")
        obb = {"center": o["center"], "size": o["size"], "heading": o["heading"]}
        if "aabb_min" not in o and "aabb_max" not in o:
            o = {k: v for k, v in o.items() if k not in ("center", "size")}
    if obb is not None:
        if not isinstance(obb, dict):
            raise ctx.fail(where, f"obb must be an object with center/size/heading, got {_type_name(obb)}")
        for f in ("center", "size", "heading"):
            if f not in obb:
                raise ctx.fail(where, f"obb is missing field '{f}'")
        ob_c = ctx.vec(obb["center"], 3, where, "obb.center")
        ob_s = ctx.nonneg(ctx.vec(obb["size"], 3, where, "obb.size"), where, "obb.size")
        ob_h = ctx.num(obb["heading"], where, "obb.heading")
    if "aabb_min" in o or "aabb_max" in o:
        if "aabb_min" not in o or "aabb_max" not in o:
            missing = "aabb_max" if "aabb_min" in o else "aabb_min"
            raise ctx.fail(where, f"missing field '{missing}' (aabb_min and aabb_max go together)")
        lo = ctx.vec(o["aabb_min"], 3, where, "aabb_min")
        hi = ctx.vec(o["aabb_max"], 3, where, "aabb_max")
        for a, b, ax in zip(lo, hi, "xyz", strict=True):
            if b < a:
                raise ctx.fail(where, f"aabb_max.{ax} ({b}) is below aabb_min.{ax} ({a})")
    elif "center" in o or "size" in o:
        if "center" not in o or "size" not in o:
            missing = "size" if "center" in o else "center"
            raise ctx.fail(where, f"missing field '{missing}' (center and size go together)")
        c = ctx.vec(o["center"], 3, where, "center")
        s = ctx.nonneg(ctx.vec(o["size"], 3, where, "size"), where, "size")
        lo = [c[i] - s[i] / 2 for i in range(3)]
        hi = [c[i] + s[i] / 2 for i in range(3)]
    elif obb is not None:
        half = _box_half_extent(np.array(ob_s), np.array(ob_h))
        lo = [ob_c[i] - float(half[i]) for i in range(3)]
        hi = [ob_c[i] + float(half[i]) for i in range(3)]
    else:
        raise ctx.fail(where, "missing box: give aabb_min/aabb_max, center/size or obb")
    if "size" in o and ("aabb_min" in o):
        # validate the redundant size too when present
        ctx.nonneg(ctx.vec(o["size"], 3, where, "size"), where, "size")
    if "center" in o and ("aabb_min" in o):
        ctx.vec(o["center"], 3, where, "center")

    if obb is None:
        ob_c = [(lo[i] + hi[i]) / 2 for i in range(3)]
        ob_s = [hi[i] - lo[i] for i in range(3)]
        ob_h = 0.0

    color = o.get("color_rgb")
    if color is not None:
        color = ctx.vec(color, 3, where, "color_rgb")
        for x in color:
            if not 0 <= x <= 255:
                raise ctx.fail(where, f"color_rgb values must be in 0..255, got {x}")
    front = [math.nan, math.nan]
    if o.get("front") is not None:
        fv = o["front"]
        if not isinstance(fv, list | tuple) or len(fv) not in (2, 3):
            raise ctx.fail(where, "front must be a list of 2 (or 3) numbers (an xy direction)")
        fv = ctx.vec(fv, len(fv), where, "front")
        front = fv[:2]
    elif o.get("front_heading") is not None:
        fh = ctx.num(o["front_heading"], where, "front_heading")
        front = [math.cos(fh), math.sin(fh)]
    elif o.get("front_point") is not None:
        fp = ctx.vec(o["front_point"], 3, where, "front_point")
        front = [fp[0] - ob_c[0], fp[1] - ob_c[1]]
        if math.hypot(front[0], front[1]) < 1e-6 and obb is not None:
            # a zero-depth box puts the front point on the centre: the front is then the
            # local -x axis, i.e. heading + pi (Scan2CAD convention, see docs/formats.md)
            front = [-math.cos(ob_h), -math.sin(ob_h)]
    nf = math.hypot(front[0], front[1]) if not math.isnan(front[0]) else 0.0
    front = [front[0] / nf, front[1] / nf] if nf > 1e-9 else [math.nan, math.nan]

    names = o.get("color_names")
    if names is None:
        names = []
    elif not isinstance(names, list) or not all(isinstance(x, str) for x in names):
        raise ctx.fail(where, "color_names must be a list of strings")
    elif len(names) > 16 or any(len(x) > limits.MAX_LABEL_CHARS for x in names):
        raise ctx.fail(where, f"color_names must be at most 16 names of at most {limits.MAX_LABEL_CHARS} characters")
    region = o.get("region_id", -1)
    if region is None:
        region = -1
    region = ctx.ident(region, where, "region_id")
    return {
        "id": oid,
        "label": label.strip(),
        "lo": lo,
        "hi": hi,
        "obb_c": ob_c,
        "obb_s": ob_s,
        "obb_h": ob_h,
        "has_obb": obb is not None,
        "color": color if color is not None else [math.nan] * 3,
        "front": front,
        "caption": ctx.opt_str(o.get("caption"), where, "caption"),
        "nyu_label": ctx.opt_str(o.get("nyu_label"), where, "nyu_label", limits.MAX_LABEL_CHARS),
        "color_names": list(names),
        "region_id": int(region),
        "has_region": "region_id" in o,
    }


def _parse_points(v: Any, ctx: _Ctx, field: str) -> np.ndarray:
    if isinstance(v, dict):
        raise ctx.fail("", f"{field} must be a list of [x, y, z] points, got an object")
    if not isinstance(v, list):
        raise ctx.fail("", f"{field} must be a list of [x, y, z] points, got {_type_name(v)}")
    if len(v) == 0:
        return np.zeros((0, 3))
    if len(v) > limits.MAX_FREE_POINTS:
        raise ctx.fail("", f"{field} has {len(v)} points, more than the {limits.MAX_FREE_POINTS} accepted")
    try:
        arr = np.asarray(v)
    except (ValueError, OverflowError):
        raise ctx.fail("", f"{field} must be a list of [x, y, z] points (rows have different lengths)") from None
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ctx.fail("", f"{field} must be a list of [x, y, z] points, got shape {list(arr.shape)}")
    if arr.dtype.kind not in "iuf":
        raise ctx.fail("", f"{field} must contain numbers only")
    arr = arr.astype(float)
    bad = ~np.isfinite(arr).all(axis=1)
    if bad.any():
        raise ctx.fail("", f"{field}[{int(np.flatnonzero(bad)[0])}] contains a non-finite value")
    far = (np.abs(arr) > limits.MAX_COORD_M).any(axis=1)
    if far.any():
        k = int(np.flatnonzero(far)[0])
        raise ctx.fail("", f"{field}[{k}] is outside the accepted coordinate range ±{limits.MAX_COORD_M:g} m")
    return arr


def _parse_regions(v: Any, ctx: _Ctx) -> list[Region]:
    if v is None:
        return []
    if not isinstance(v, list):
        raise ctx.fail("", f"regions must be a list, got {_type_name(v)}")
    out = []
    seen: set[int] = set()
    for k, r in enumerate(v):
        where = f"regions[{k}]"
        if not isinstance(r, dict):
            raise ctx.fail(where, f"each region must be an object, got {_type_name(r)}")
        for f in ("id", "center", "size"):
            if f not in r:
                raise ctx.fail(where, f"missing field '{f}'")
        rid = ctx.ident(r["id"], where, "id")
        if rid in seen:
            raise ctx.fail(where, f"duplicate region id {rid}")
        seen.add(rid)
        label = r.get("label", "")
        if not isinstance(label, str):
            raise ctx.fail(where, "label must be a string")
        if len(label) > limits.MAX_LABEL_CHARS:
            raise ctx.fail(where, f"label has {len(label)} characters, more than the {limits.MAX_LABEL_CHARS} accepted")
        center = np.array(ctx.vec(r["center"], 3, where, "center"))
        size = np.array(ctx.nonneg(ctx.vec(r["size"], 3, where, "size"), where, "size"))
        heading = ctx.num(r.get("heading", 0.0), where, "heading")
        out.append(Region(id=rid, label=label, center=center, size=size, heading=heading))
    return out


def scene_from_dict(d: Any, source: str = "<dict>", estimate_free: bool = True) -> Scene:
    """Validate a native-format dict and build the Scene (see docs/formats.md for the schema)."""
    ctx = _Ctx(source)
    if not isinstance(d, dict):
        raise ctx.fail("", f"a scene must be a JSON object, got {_type_name(d)}")
    if "objects" not in d:
        raise ctx.fail("", "missing field 'objects'")
    objs = d["objects"]
    if not isinstance(objs, list):
        raise ctx.fail("", f"objects must be a list, got {_type_name(objs)}")
    if len(objs) > limits.MAX_OBJECTS:
        raise ctx.fail("", f"objects has {len(objs)} entries, more than the {limits.MAX_OBJECTS} accepted")
    scene_id = d.get("scene_id")
    if scene_id is None:
        scene_id = Path(source).stem if source and not source.startswith("<") else "scene"
    if not isinstance(scene_id, str | int) or isinstance(scene_id, bool):
        raise ctx.fail("", f"scene_id must be a string, got {_type_name(scene_id)}")
    if len(str(scene_id)) > limits.MAX_LABEL_CHARS:
        raise ctx.fail("", f"scene_id has {len(str(scene_id))} characters, more than the {limits.MAX_LABEL_CHARS} accepted")
    dataset = d.get("dataset", "native")
    if not isinstance(dataset, str):
        raise ctx.fail("", f"dataset must be a string, got {_type_name(dataset)}")
    if len(dataset) > limits.MAX_LABEL_CHARS:
        raise ctx.fail("", f"dataset has {len(dataset)} characters, more than the {limits.MAX_LABEL_CHARS} accepted")

    parsed = [_parse_object(o, k, ctx) for k, o in enumerate(objs)]
    first: dict[int, int] = {}
    for k, p in enumerate(parsed):
        if p["id"] in first:
            raise ctx.fail(
                f"objects[{k}] (id {p['id']})", f"duplicate object id {p['id']} (also objects[{first[p['id']]}])"
            )
        first[p["id"]] = k

    n = len(parsed)

    def arr(key: str, width: int | None = 3) -> np.ndarray:
        a = np.array([p[key] for p in parsed], dtype=float)
        return a.reshape(n, width) if width else a.reshape(n)

    regions = _parse_regions(d.get("regions"), ctx)
    has_region = any(p["has_region"] for p in parsed) or bool(regions)
    free = None
    fs_source = "none"
    if d.get("free_space") is not None:
        free = _parse_points(d["free_space"], ctx, "free_space")
        fs_source = d.get("free_space_source", "file")
        if fs_source not in ("file", "estimated"):
            raise ctx.fail("", f"free_space_source must be 'file' or 'estimated', got {fs_source!r}")
    scene = Scene(
        scene_id=str(scene_id),
        ids=np.array([p["id"] for p in parsed], dtype=np.int64).reshape(n),
        labels=[p["label"] for p in parsed],
        aabb_min=arr("lo"),
        aabb_max=arr("hi"),
        obb_center=arr("obb_c"),
        obb_size=arr("obb_s"),
        obb_heading=arr("obb_h", None),
        has_obb=np.array([p["has_obb"] for p in parsed], dtype=bool).reshape(n),
        colors=arr("color"),
        fronts=arr("front", 2),
        captions=[p["caption"] for p in parsed],
        nyu_labels=[p["nyu_label"] for p in parsed],
        color_names=[p["color_names"] for p in parsed],
        region_ids=np.array([p["region_id"] for p in parsed], dtype=np.int64).reshape(n) if has_region else None,
        regions=regions,
        free_space=free,
        free_space_source=fs_source,
        dataset=dataset,
        source_path=None if source.startswith("<") else source,
    )
    if free is None and estimate_free:
        from .freespace import attach_estimated_free_space

        attach_estimated_free_space(scene)
    return scene


def scene_from_json_text(text: str, source: str, estimate_free: bool = True) -> Scene:
    try:
        d = limits.loads_json(text)
    except json.JSONDecodeError as e:
        raise SceneFormatError(f"{source}: not valid JSON ({e.msg} at line {e.lineno} column {e.colno})") from None
    except ValueError as e:  # nested too deeply
        raise SceneFormatError(f"{source}: {e}") from None
    return scene_from_dict(d, source=source, estimate_free=estimate_free)


def load_native(path: str | Path, estimate_free: bool = True) -> Scene:
    p = Path(path)
    problem = limits.check_regular_file(p)
    if problem is not None:
        raise SceneFormatError(f"{p}: {problem}")
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SceneFormatError(f"{p}: no such file") from None
    except (UnicodeDecodeError, IsADirectoryError, PermissionError, OSError) as e:
        raise SceneFormatError(f"{p}: cannot read the file as UTF-8 text ({type(e).__name__})") from None
    return scene_from_json_text(text, source=str(p), estimate_free=estimate_free)


def _r(v: Any, nd: int = 5) -> list[float]:
    return [round(float(x), nd) for x in v]


def scene_to_dict(scene: Scene, include_free_space: bool = True) -> dict[str, Any]:
    """The native JSON dict of a scene (``scene_from_dict(scene_to_dict(s))`` reproduces ``s``)."""
    objects = []
    for k in range(scene.n):
        lo, hi = scene.aabb_min[k], scene.aabb_max[k]
        o: dict[str, Any] = {
            "id": int(scene.ids[k]),
            "label": scene.labels[k],
            "center": _r((lo + hi) / 2),
            "size": _r(hi - lo),
            "aabb_min": _r(lo),
            "aabb_max": _r(hi),
        }
        if bool(scene.has_obb[k]):
            o["obb"] = {
                "center": _r(scene.obb_center[k]),
                "size": _r(scene.obb_size[k]),
                "heading": round(float(scene.obb_heading[k]), 6),
            }
        if not np.isnan(scene.colors[k]).any():
            o["color_rgb"] = _r(scene.colors[k], 3)
        if not np.isnan(scene.fronts[k]).any():
            o["front"] = _r(scene.fronts[k], 6)
        if scene.captions and scene.captions[k]:
            o["caption"] = scene.captions[k]
        if scene.nyu_labels and scene.nyu_labels[k]:
            o["nyu_label"] = scene.nyu_labels[k]
        if scene.color_names and scene.color_names[k]:
            o["color_names"] = list(scene.color_names[k])
        if scene.region_ids is not None:
            o["region_id"] = int(scene.region_ids[k])
        objects.append(o)
    d: dict[str, Any] = {
        "scene_id": scene.scene_id,
        "dataset": scene.dataset,
        "format_version": FORMAT_VERSION,
        "frame": "metres, z up",
        "objects": objects,
    }
    if scene.regions:
        d["regions"] = [
            {
                "id": int(r.id),
                "label": r.label,
                "center": _r(r.center),
                "size": _r(r.size),
                "heading": round(float(r.heading), 6),
            }
            for r in scene.regions
        ]
    if include_free_space and scene.free_space is not None:
        d["free_space"] = [_r(p, 4) for p in scene.free_space]
        d["free_space_source"] = scene.free_space_source if scene.free_space_source != "none" else "file"
    return d


def save_native(scene: Scene, path: str | Path, include_free_space: bool = True) -> Path:
    p = Path(path)
    p.write_text(json.dumps(scene_to_dict(scene, include_free_space), separators=(",", ":")), encoding="utf-8")
    return p
