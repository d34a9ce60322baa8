"""The 3D web viewer: scenes, grounding answers, program traces and routes, in a browser.

It renders from plain JSON only — a native scene document (``sort3d.scene.io.scene_to_dict``) and
result dicts (``result.to_dict()``) — so it imports nothing above ``sort3d.scene``. Three uses:

- ``standalone_html(scene_doc, results)`` / ``write_standalone(path, ...)``: one self-contained HTML
  file (three.js, the viewer and the data inlined; no network, no server) — ``sort3d view``;
- ``served_index_html()`` and ``static_dir()``: the page ``sort3d serve`` serves at ``/`` (it talks to
  ``GET /scenes``, ``GET /scenes/{id}``, ``POST /scenes/{id}/ground``);
- ``bench_summary_html(summary, records, links)``: the ``summary.html`` of a benchmark run (inline SVG
  charts, failures linked to viewer files).

See docs/viewer.md.
"""

from __future__ import annotations

from .page import (
    MAX_FREE_POINTS,
    ViewerError,
    check_scene_doc,
    copy_assets,
    served_index_html,
    standalone_html,
    static_dir,
    thin_scene_doc,
    write_standalone,
)
from .report import bench_summary_html

__all__ = [
    "MAX_FREE_POINTS",
    "ViewerError",
    "bench_summary_html",
    "check_scene_doc",
    "copy_assets",
    "served_index_html",
    "standalone_html",
    "static_dir",
    "thin_scene_doc",
    "write_standalone",
]
