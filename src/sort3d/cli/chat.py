"""``sort3d chat``: a conversation with the grounding engine in the terminal."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated, Any

import typer

from .base import _load_scene, _parse_robot, app, console
from .text import safe


def _render(d: dict[str, Any]) -> str:
    """One answer, its verdict and the question when one is asked, as rich markup (user text escaped)."""
    status = d.get("status") or ("found" if d.get("target_id") is not None else "not_found")
    colour = {"found": "green", "ambiguous": "yellow", "not_found": "red"}.get(status, "white")
    lines = []
    if d.get("steps"):
        for k, s in enumerate(d["steps"], 1):
            wp = s.get("waypoint") or {}
            where = (f" → waypoint ({wp['x']:.2f}, {wp['y']:.2f}), yaw {wp['yaw']:.2f}"
                     if isinstance(wp.get("x"), (int, float)) else "")
            labels = ", ".join(safe(x) for x in s.get("labels") or []) or ", ".join(str(i) for i in s.get("ids") or [])
            lines.append(f"  {k}. {safe(s.get('command'))} {labels}{where} {safe('[' + str(s.get('status')) + ']')}")
    elif d.get("target_id") is not None:
        lines.append(f"  → {safe(d.get('label'))} {d['target_id']}")
    lines.insert(0, f"[bold {colour}]{status}[/]")
    for m in d.get("mismatches") or []:
        lines.append(f"  ✗ {safe(m.get('role'))} {safe(m.get('kind'))}: {safe(m.get('detail'))}")
    if status == "not_found" and d.get("alternatives"):
        lines.append("  closest matches: " + "; ".join(safe(a["description"]) for a in d["alternatives"][:3]))
    if status == "ambiguous" and d.get("question"):
        lines.append(f"  [bold]?[/] {safe(d['question'])}")
    if d.get("intent"):
        it = d["intent"]
        lines.append(f"  (need: {safe(it.get('need'))} → {safe(it.get('object_class'))}: {safe(it.get('why'))})")
    for e in d.get("errors") or []:
        lines.append(f"  [dim]{safe(e)}[/]")
    return "\n".join(lines)


@app.command()
def chat(
    scene: Annotated[Path, typer.Option("--scene", help="A native scene JSON file or an IRef-VLA scene folder.")],
    robot: Annotated[str | None, typer.Option("--robot", help="Robot position 'x,y' (nearest instance for needs; reachability).")] = None,
    json_out: Annotated[bool, typer.Option("--json", help="Print each answer as one JSON line instead.")] = False,
) -> None:
    """Talk to the engine: each line is a request or a follow-up ("no, the other one", "the one by the
    window", "yes", "and then go to the sofa"). Shows each answer, its verdict and the question when
    one is asked. 'new' starts over, 'quit' (or end of input) leaves."""
    from ..engine import GroundingError, ground

    sc = _load_scene(scene)
    robot_pos = _parse_robot(robot)
    if not json_out:
        console.print(f"[bold]sort3d chat[/] — scene {safe(sc.scene_id)}: {sc.n} objects. "
                      "Type a request; 'new' starts over, 'quit' leaves.")
    previous = None
    for raw in sys.stdin:
        line = raw.strip()
        if not line:
            continue
        if line.lower() in ("quit", "exit", "bye", "q"):
            break
        if line.lower() in ("new", "reset", "start over"):
            previous = None
            if not json_out:
                console.print("[dim](new conversation)[/]")
            continue
        try:
            res = ground(sc, line, robot_position=robot_pos, context=previous)
        except GroundingError as e:
            if json_out:
                sys.stdout.write(json.dumps({"utterance": line, "error": str(e)}) + "\n")
            else:
                console.print(f"[red]error:[/] {safe(e)}")
            continue
        d = res.to_dict()
        if json_out:
            d.pop("trace", None)
            sys.stdout.write(json.dumps(d) + "\n")
        else:
            console.print(f"[cyan]>[/] {safe(line)}")
            console.print(_render(d))
        previous = res
