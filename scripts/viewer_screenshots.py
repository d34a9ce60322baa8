"""Make the viewer screenshots in docs/ (a refer answer and a two-step route on the demo scene).

    python3 scripts/viewer_screenshots.py [OUT_DIR]     # default: docs/

Needs the viz extra (playwright) and Debian's chromium.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

from playwright.sync_api import sync_playwright

from sort3d.engine import ground
from sort3d.scene.io import load_demo_scene, scene_to_dict
from sort3d.viewer import write_standalone
from sort3d.viewer.timing import launch_chromium

ROBOT = [1.0, 1.0]  # the route starts here
SHOTS = {
    "viewer_refer.png": "the chair closest to the closet door",
    "viewer_route.png": "go to the table next to the bookshelf, then to the chair next to the plant",
}


def main(out: Path) -> None:
    scene = load_demo_scene()
    answers = [ground(scene, u, robot_position=ROBOT).to_dict() for u in SHOTS.values()]
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp, sync_playwright() as p:
        page_file = write_standalone(Path(tmp) / "demo.html", scene_to_dict(scene), answers, robot_pose=ROBOT)
        browser = launch_chromium(p)
        try:
            for k, name in enumerate(SHOTS):
                page = browser.new_page(viewport={"width": 1400, "height": 820})
                page.goto(page_file.as_uri() + f"#answer={k}")
                page.wait_for_function("window.sort3dView && window.sort3dView.state().ready", timeout=60_000)
                page.screenshot(path=str(out / name))
                print(f"wrote {out / name}: {page.evaluate('sort3dView.state()')['highlighted']}")
                page.close()
        finally:
            browser.close()


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).resolve().parents[1] / "docs")
