"""Scene loading: one entry point, ``load_scene(path)``, for every supported format.

Supported inputs
- a native scene JSON file (the format of ``shared/data/scannet/scenes/*.json``, extended with optional
  fields; see ``docs/formats.md``), or a dict of that format via ``scene_from_dict``;
- an IRef-VLA scene folder (``<scene>_object_result.csv``, optional ``<scene>_free_space_pc_result.ply``
  and ``<scene>_region_result.csv``), or the object csv itself.

Every problem in an input raises ``SceneFormatError`` (a ``ValueError``) whose message names the file and
the offending field (with the object index / id), never a bare traceback.

Free space: taken from the file when present (``free_space_source == "file"``); otherwise estimated from
the objects (``sort3d.scene.freespace.estimate_free_space``, ``free_space_source == "estimated"``) unless
``estimate_free=False``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..errors import Sort3DError
from .model import Scene


class SceneFormatError(Sort3DError):
    """A scene file or dict is malformed; the message names the source and the field."""


def scene_from_dict(d: Any, source: str = "<dict>", estimate_free: bool = True) -> Scene:
    """Build a Scene from a native-format dict (e.g. from the HTTP service or a robot mapper)."""
    from .io_native import scene_from_dict as _from_dict

    return _from_dict(d, source=source, estimate_free=estimate_free)


def scene_to_dict(scene: Scene, include_free_space: bool = True) -> dict[str, Any]:
    """Serialise a Scene to the native JSON format (``scene_from_dict`` reads it back)."""
    from .io_native import scene_to_dict as _to_dict

    return _to_dict(scene, include_free_space=include_free_space)


def save_scene(scene: Scene, path: str | Path, include_free_space: bool = True) -> Path:
    """Write a Scene as native JSON."""
    from .io_native import save_native

    return save_native(scene, path, include_free_space=include_free_space)


def detect_format(path: str | Path) -> str:
    """'native' or 'irefvla' for a path; SceneFormatError naming the path otherwise."""
    p = Path(path)
    if not p.exists():
        raise SceneFormatError(f"{p}: no such file or directory")
    if p.is_dir():
        if any(p.glob("*_object_result.csv")):
            return "irefvla"
        if any(p.glob("*.json")) and len(list(p.glob("*.json"))) == 1:
            return "native"
        raise SceneFormatError(
            f"{p}: unknown scene folder (expected an IRef-VLA folder with a *_object_result.csv file)"
        )
    name = p.name.lower()
    if name.endswith("_object_result.csv"):
        return "irefvla"
    if name.endswith(".json"):
        return "native"
    raise SceneFormatError(
        f"{p}: unknown scene format (expected a native scene .json file or an IRef-VLA scene folder / "
        f"*_object_result.csv)"
    )


def load_scene(path: str | Path | dict[str, Any], estimate_free: bool = True) -> Scene:
    """Load a scene from a native JSON file or an IRef-VLA folder (format detected from the path).

    A dict is read as the native format (``scene_from_dict``).
    """
    if isinstance(path, dict):
        return scene_from_dict(path, estimate_free=estimate_free)
    if not isinstance(path, str | Path):
        raise SceneFormatError(f"load_scene needs a file / folder path or a dict, got {type(path).__name__}")
    p = Path(path)
    fmt = detect_format(p)
    if fmt == "irefvla":
        from .io_irefvla import load_irefvla

        return load_irefvla(p, estimate_free=estimate_free)
    from .io_native import load_native

    if p.is_dir():
        p = next(iter(p.glob("*.json")))
    return load_native(p, estimate_free=estimate_free)


# sentences the demo scene answers: referring expressions, then navigation commands
DEMO_SENTENCES = (
    "the chair closest to the closet door",
    "facing the bed, the lamp on the left",
    "the pillow on the couch next to the window",
    "the largest plant",
    "the second chair from the left, facing the desk",
    "the trash can that is not near the desk",
)
DEMO_ROUTES = (
    "go to the table next to the bookshelf, then to the chair next to the plant",
    "go between the sofa and the tv",
)


def load_demo_scene(estimate_free: bool = True) -> Scene:
    """The bundled demo living room / office (``sort3d/data/demo/demo_scene.json``)."""
    from importlib import resources

    from .io_native import scene_from_json_text

    ref = resources.files("sort3d").joinpath("data/demo/demo_scene.json")
    try:
        text = ref.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SceneFormatError(
            "the bundled demo scene sort3d/data/demo/demo_scene.json is missing; "
            "regenerate it with `python -m sort3d.data.demo.make_demo`"
        ) from None
    return scene_from_json_text(text, source="demo_scene.json", estimate_free=estimate_free)


__all__ = [
    "DEMO_ROUTES",
    "DEMO_SENTENCES",
    "SceneFormatError",
    "detect_format",
    "load_demo_scene",
    "load_scene",
    "save_scene",
    "scene_from_dict",
    "scene_to_dict",
]
