"""``sort3d ros`` (the ROS 2 node) and ``sort3d bench ros`` (its round-trip benchmark)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer
from rich.table import Table

from ..ros import ROS_HINT
from .base import LLMOptions, _fail, app, bench_app, console, llm_options
from .caption import caption_config, captioner_options


@app.command(
    "ros",
    context_settings={"allow_extra_args": True, "ignore_unknown_options": True},
    epilog="ROS arguments go after --ros-args, e.g. `sort3d ros --ros-args -p engine:=llm -p frame_id:=odom "
    "-r /sort3d/query:=/speech/text -r /goal_pose:=/robot1/goal_pose`; they override the options above. Topics: "
    "subscribes /sort3d/scene_json, /sort3d/objects, /sort3d/query, /sort3d/robot_pose; publishes "
    "/sort3d/result, /goal_pose, /sort3d/route, /sort3d/markers (see docs/ros.md).",
)
@llm_options
@captioner_options
def ros(
    ctx: typer.Context,
    scene: Annotated[Path | None, typer.Option("--scene", help="Initial map: a native scene JSON or IRef-VLA folder (parameter scene_file).")] = None,
    engine: Annotated[str, typer.Option("--engine", help="Grounding engine: offline | llm (parameter engine).")] = "offline",
    frame_id: Annotated[str, typer.Option("--frame-id", help="Frame of the map, goals and markers (parameter frame_id).")] = "map",
    standoff_min: Annotated[float, typer.Option(help="Closest approach to a target, m (parameter standoff_min).")] = 0.4,
    standoff_max: Annotated[float, typer.Option(help="Farthest approach to a target, m (parameter standoff_max).")] = 0.8,
    non_yaw_rotation: Annotated[str, typer.Option(help="Tilted CUBE markers: flatten (keep yaw, warn) | reject.")] = "flatten",
    frames: Annotated[Path | None, typer.Option("--frames", help="Lazy captions: the robot's posed frames (color/, depth/, pose/, intrinsic/; docs/captions.md); each query captions, once, the objects it needs (parameter frames).")] = None,
    llm: LLMOptions = LLMOptions(),
    cap: dict | None = None,
) -> None:
    """Run the `sort3d` ROS 2 node: ground requests from a topic on the robot's live object map and
    publish the answer, a Nav2 goal pose, the route and RViz markers."""
    extra = list(ctx.args)
    if extra and extra[0] != "--ros-args":
        _fail(f"unexpected argument(s) {' '.join(extra)!r}; ROS arguments go after --ros-args")
    if scene is not None and not scene.exists():
        _fail(f"scene path {str(scene)!r} does not exist")
    caption_config(frames, cap or {})  # checks the options before ROS starts
    try:
        from ..ros.node import NodeSetupError, run
    except ImportError as e:
        _fail(f"{ROS_HINT} ({e})")
    defaults: dict[str, object] = {
        "engine": engine, "frame_id": frame_id, "standoff_min": float(standoff_min),
        "standoff_max": float(standoff_max), "non_yaw_rotation": non_yaw_rotation,
        "scene_file": str(scene) if scene else "", "llm_config": str(llm.config) if llm.config else "",
    }
    defaults.update({k: str(v) for k, v in llm.flags.items() if v is not None})
    if frames is not None:
        defaults.update({"frames": str(frames), **(cap or {})})
    try:
        code = run(extra, defaults=defaults)
    except NodeSetupError as e:
        _fail(str(e))
    except Exception as e:  # rclpy errors: bad --ros-args, a parameter of the wrong type, init failures
        _fail(f"ROS: {type(e).__name__}: {e}")
    raise typer.Exit(code)


@bench_app.command("ros")
def bench_ros(
    scene: Annotated[Path | None, typer.Option("--scene", help="Scene for the map (default: a ScanNet scene under ../shared/data, else the demo scene).")] = None,
    queries: Annotated[int, typer.Option("--queries", min=1, help="Timed queries.")] = 200,
    warmup: Annotated[int, typer.Option("--warmup", min=0, help="Untimed queries first.")] = 5,
    engine: Annotated[str, typer.Option("--engine", help="Engine of the node: offline | llm.")] = "offline",
    timeout: Annotated[float, typer.Option("--timeout", help="Seconds to wait for the node / an answer.")] = 30.0,
    out: Annotated[Path | None, typer.Option("--out", help="Write the figures as JSON here.")] = None,
    domain_id: Annotated[int | None, typer.Option("--domain-id", min=0, max=232, help="ROS_DOMAIN_ID of the run (default: a private one from the process id, 1-100).")] = None,
) -> None:
    """ROS 2 round trip: query published on /sort3d/query -> /goal_pose received (p50 / p95), against
    a `sort3d ros` node in its own process over loopback."""
    if scene is not None and not scene.exists():
        _fail(f"scene path {str(scene)!r} does not exist")
    try:
        from ..ros.bench import run_ros_bench
    except ImportError as e:
        _fail(f"{ROS_HINT} ({e})")
    try:
        res = run_ros_bench(str(scene) if scene else None, n_queries=queries, engine=engine, timeout=timeout,
                            warmup=warmup, domain_id=domain_id)
    except ImportError as e:  # rclpy is imported when the benchmark starts
        _fail(f"{ROS_HINT} ({e})")
    except (RuntimeError, ValueError, OSError) as e:
        _fail(str(e))
    t = Table(title=f"ROS 2 round trip — {res['scene_id']} ({res['n_objects']} objects), engine {res['engine']}, "
                    f"{res['queries']} queries")
    for col in ("measure", "p50 ms", "p95 ms"):
        t.add_column(col)
    t.add_row("query -> /goal_pose", str(res["goal_p50_ms"]), str(res["goal_p95_ms"]))
    t.add_row("query -> /sort3d/result", str(res["result_p50_ms"]), str(res["result_p95_ms"]))
    t.add_row("engine latency_ms", str(res["engine_p50_ms"]), str(res["engine_p95_ms"]))
    console.print(t)
    console.print(f"goals {res['goals']}, answers without a goal {res['no_goal']}, timeouts {res['timeouts']}; "
                  f"scene: {res['scene']}")
    if out:
        out.write_text(json.dumps(res, indent=2), encoding="utf-8")
        console.print(f"wrote {out}")
    if res["timeouts"]:
        raise typer.Exit(1)
