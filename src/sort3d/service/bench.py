"""``sort3d bench serve``: the service against the in-process engine, in the same run, on the same scene
and statements; and a soak with live map updates.

Workload: the ScanNet scene with the most Nr3D dev statements (``<data>/scannet/scenes`` and
``<data>/referit3d/nr3d_dev.csv``), all its statements; the bundled demo scene and the demo sentences
when the data folder is absent.

1. In-process: ``sort3d.engine.ground`` on the parsed scene, single thread, ``requests`` calls cycling
   through the statements (after one warm-up pass). The answers are kept as the reference.
2. Service: a real ``sort3d serve`` subprocess (uvicorn, loopback, access log off), the scene PUT once,
   then for each concurrency level ``requests`` ``POST /scenes/{id}/ground`` calls from that many
   concurrent httpx clients. An error is any non-200 answer, a transport error, or an answer
   (``target_id``) that differs from the in-process one.
3. Soak (``--soak SECONDS``): ``soak_clients`` clients, each doing 90 % queries and 10 % object
   upserts (``PATCH /scenes/{id}/objects``, moving one of a fixed pool of marker objects, so the map
   changes without growing). Checked: no errors; every upsert visible to the same client's next query
   (its ``revision`` is at least the upsert's); no lost update (at the end every marker is where its
   last upsert put it); the server's resident memory growth from the end of the warm-up (20 % of the
   time) to the end.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import random
import statistics
import tempfile
import time
from collections import Counter
from collections.abc import Awaitable, Callable
from pathlib import Path
from typing import Any


class BenchServeError(ValueError):
    """The benchmark cannot run (missing server binary, the service did not start, bad arguments)."""


def _pct(xs: list[float], q: float) -> float:
    if not xs:
        return float("nan")
    s = sorted(xs)
    k = min(len(s) - 1, max(0, int(round(q / 100.0 * (len(s) - 1)))))
    return s[k]


def _lat(xs: list[float]) -> dict[str, float]:
    return {"p50_ms": round(_pct(xs, 50), 3), "p95_ms": round(_pct(xs, 95), 3), "p99_ms": round(_pct(xs, 99), 3),
            "mean_ms": round(statistics.fmean(xs), 3) if xs else float("nan")}


def pick_workload(data: Path, scene_id: str | None = None) -> dict[str, Any]:
    """The scene document, its id and the statements (see the module docstring)."""
    scenes = data / "scannet" / "scenes"
    nr3d = data / "referit3d" / "nr3d_dev.csv"
    if scenes.is_dir() and nr3d.is_file():
        from ..bench.datasets import load_statements

        sts = load_statements(nr3d)
        by_scene: dict[str, list[str]] = {}
        for s in sts:
            by_scene.setdefault(s.scan_id, []).append(s.utterance)
        if scene_id is None:
            counts = Counter({k: len(v) for k, v in by_scene.items() if (scenes / f"{k}.json").is_file()})
            if not counts:
                raise BenchServeError(f"no Nr3D dev scene of {nr3d} has a file in {scenes}")
            scene_id = counts.most_common(1)[0][0]
        path = scenes / f"{scene_id}.json"
        if not path.is_file():
            raise BenchServeError(f"no scene file {path}")
        utterances = by_scene.get(scene_id) or []
        if not utterances:
            raise BenchServeError(f"scene {scene_id} has no Nr3D dev statements")
        doc = json.loads(path.read_text(encoding="utf-8"))
        doc["scene_id"] = scene_id
        return {"scene_id": scene_id, "doc": doc, "utterances": utterances,
                "source": f"{path} + {len(utterances)} Nr3D dev statements of {nr3d}"}
    if scene_id is not None:
        raise BenchServeError(f"--scene {scene_id}: the data folder {data} (ScanNet scenes + Nr3D) is absent")
    from ..scene.io import DEMO_SENTENCES, load_demo_scene, scene_to_dict

    doc = scene_to_dict(load_demo_scene(), include_free_space=False)
    return {"scene_id": doc["scene_id"], "doc": doc, "utterances": list(DEMO_SENTENCES),
            "source": f"the bundled demo scene + {len(DEMO_SENTENCES)} demo sentences ({data} is absent)"}


class InProcess:
    """The in-process engine on the parsed scene: the reference answers and timed rounds."""

    def __init__(self, doc: dict[str, Any], utterances: list[str]):
        from ..engine import ground
        from ..scene.io_native import scene_from_dict

        self.ground = ground
        self.utterances = utterances
        self.scene = scene_from_dict(doc, source="bench", estimate_free=True)
        self.expected = [ground(self.scene, u).to_dict().get("target_id") for u in utterances]  # + warm-up
        self.lat: list[float] = []
        self.wall = 0.0
        self.cpu = 0.0
        self.n = 0

    def round(self, requests: int) -> float:
        """``requests`` calls, single thread; returns this round's throughput (calls/s)."""
        lat: list[float] = []
        c0, t0 = time.process_time(), time.perf_counter()
        for k in range(requests):
            t = time.perf_counter()
            self.ground(self.scene, self.utterances[(self.n + k) % len(self.utterances)])
            lat.append((time.perf_counter() - t) * 1000.0)
        wall = time.perf_counter() - t0
        self.cpu += time.process_time() - c0
        self.wall += wall
        self.n += requests
        self.lat.extend(lat)
        return requests / wall

    def summary(self) -> dict[str, Any]:
        return {"requests": self.n, "wall_s": round(self.wall, 3), "throughput_rps": round(self.n / self.wall, 1),
                "cpu_ms_per_req": round(1000 * self.cpu / max(1, self.n), 3), **_lat(self.lat)}


async def _load(url: str, scene_id: str, utterances: list[str], expected: list[Any], requests: int,
                conc: int, revision: int, pid: int) -> dict[str, Any]:
    import resource

    import httpx

    lat: list[float] = []
    errors: list[str] = []
    counter = iter(range(requests))
    # one single-connection client per concurrent caller (as N separate clients would be); one shared
    # pool of N connections costs httpx O(N) per request and makes the client the bottleneck
    clients = [httpx.AsyncClient(base_url=url, timeout=60.0,
                                 limits=httpx.Limits(max_connections=1, max_keepalive_connections=1))
               for _ in range(conc)]

    async def worker(client: httpx.AsyncClient) -> None:
        for k in counter:
            i = k % len(utterances)
            t = time.perf_counter()
            try:
                r = await client.post(f"/scenes/{scene_id}/ground", json={"utterance": utterances[i]})
            except httpx.HTTPError as e:
                errors.append(f"transport: {type(e).__name__}")
                continue
            lat.append((time.perf_counter() - t) * 1000.0)
            if r.status_code != 200:
                errors.append(f"HTTP {r.status_code}: {r.text[:200]}")
                continue
            body = r.json()
            if body.get("target_id") != expected[i] or body.get("revision") != revision:
                errors.append(f"answer differs for {utterances[i]!r}: {body.get('target_id')} vs {expected[i]}")

    try:
        for c in clients:  # connect first: the timed part is the requests
            await c.get("/health")
        t0 = time.perf_counter()
        cpu_srv0 = _cpu_s(pid)
        ru0 = resource.getrusage(resource.RUSAGE_SELF)
        await asyncio.gather(*(worker(c) for c in clients))
        wall = time.perf_counter() - t0
        ru1 = resource.getrusage(resource.RUSAGE_SELF)
        cpu_srv = _cpu_s(pid) - cpu_srv0
    finally:
        for c in clients:
            await c.aclose()
    cpu_cli = (ru1.ru_utime - ru0.ru_utime) + (ru1.ru_stime - ru0.ru_stime)
    return {"concurrency": conc, "requests": requests, "wall_s": round(wall, 3),
            "throughput_rps": round(requests / wall, 1), "errors": len(errors), "error_examples": errors[:5],
            "server_cpu_ms_per_req": round(1000 * cpu_srv / requests, 3),
            "client_cpu_ms_per_req": round(1000 * cpu_cli / requests, 3), **_lat(lat)}


def _tree(pid: int) -> set[int]:
    """``pid`` and its direct children (uvicorn's worker processes), from /proc."""
    pids = {pid}
    with contextlib.suppress(OSError):
        for p in Path("/proc").iterdir():
            if p.name.isdigit():
                with contextlib.suppress(OSError, IndexError, ValueError):
                    if int((p / "stat").read_text().rsplit(")", 1)[1].split()[1]) == pid:
                        pids.add(int(p.name))
    return pids


def _rss_kb(pid: int) -> int:
    """Resident memory of a process and its children (kB), from /proc."""
    total = 0
    for q in _tree(pid):
        with contextlib.suppress(OSError, ValueError):
            for line in Path(f"/proc/{q}/status").read_text().splitlines():
                if line.startswith("VmRSS:"):
                    total += int(line.split()[1])
    return total


def _cpu_s(pid: int) -> float:
    """User + system CPU seconds of a process and its children (the workers), from /proc."""
    import os

    tick = os.sysconf("SC_CLK_TCK")
    total = 0
    for q in _tree(pid):
        with contextlib.suppress(OSError, IndexError, ValueError):
            f = Path(f"/proc/{q}/stat").read_text().rsplit(")", 1)[1].split()
            total += int(f[11]) + int(f[12])
    return total / tick


def _bounds(doc: dict[str, Any]) -> tuple[list[float], list[float]]:
    from ..scene.io_native import scene_from_dict

    sc = scene_from_dict(doc, estimate_free=False)
    return [float(x) for x in sc.aabb_min.min(axis=0)], [float(x) for x in sc.aabb_max.max(axis=0)]


async def _soak(url: str, scene_id: str, doc: dict[str, Any], utterances: list[str], expected: list[Any],
                seconds: float, clients: int, pid: int, seed: int = 0) -> dict[str, Any]:
    import httpx

    lo, hi = _bounds(doc)
    pool = 8  # markers per client: the map changes, its size does not
    base_id = 1 + max(int(o["id"]) for o in doc["objects"]) if doc.get("objects") else 1
    base_id = max(base_id, 900_000)
    lat_q: list[float] = []
    lat_u: list[float] = []
    errors: list[str] = []
    stale = 0
    changed = 0
    last_pos: dict[int, list[float]] = {}
    rss: dict[str, int] = {"start": _rss_kb(pid)}
    t_start = time.perf_counter()
    t_end = t_start + seconds
    warm_until = t_start + 0.2 * seconds

    async def sampler() -> None:
        while time.perf_counter() < warm_until:
            await asyncio.sleep(0.05)
        rss["after_warmup"] = _rss_kb(pid)
        peak = rss["after_warmup"]
        while time.perf_counter() < t_end:
            await asyncio.sleep(1.0)
            peak = max(peak, _rss_kb(pid))
        rss["peak"] = peak

    async with httpx.AsyncClient(base_url=url, timeout=60.0,
                                 limits=httpx.Limits(max_connections=clients)) as client:

        async def timed(what: str, request: Awaitable[Any], lat: list[float]) -> Any:
            """Send one request, its latency into ``lat``; the response, or None (the error recorded)
            unless it is an HTTP 200."""
            t = time.perf_counter()
            try:
                r = await request
            except httpx.HTTPError as e:
                errors.append(f"{what} transport: {type(e).__name__}")
                return None
            lat.append((time.perf_counter() - t) * 1000.0)
            if r.status_code != 200:
                errors.append(f"{what} HTTP {r.status_code}: {r.text[:200]}")
                return None
            return r

        async def worker(c: int) -> None:
            nonlocal stale, changed
            rng = random.Random(seed * 1000 + c)
            must_see = 0
            k = 0
            while time.perf_counter() < t_end:
                k += 1
                if rng.random() < 0.10:
                    oid = base_id + c * pool + rng.randrange(pool)
                    pos = [round(rng.uniform(lo[i], hi[i]), 4) for i in range(2)] + [round(lo[2] + 0.05, 4)]
                    obj = {"id": oid, "label": "soak marker", "center": pos, "size": [0.1, 0.1, 0.1]}
                    r = await timed("upsert", client.patch(f"/scenes/{scene_id}/objects", json={"upsert": [obj]}),
                                    lat_u)
                    if r is None:
                        continue
                    must_see = max(must_see, int(r.json()["revision"]))
                    last_pos[oid] = pos
                    continue
                i = rng.randrange(len(utterances))
                r = await timed("query", client.post(f"/scenes/{scene_id}/ground", json={"utterance": utterances[i]}),
                                lat_q)
                if r is None:
                    continue
                body = r.json()
                if int(body.get("revision") or 0) < must_see:
                    stale += 1
                    errors.append(f"stale read: revision {body.get('revision')} after an upsert at {must_see}")
                if body.get("target_id") != expected[i]:
                    changed += 1

        await asyncio.gather(sampler(), *(worker(c) for c in range(clients)))
        wall = time.perf_counter() - t_start
        final = (await client.get(f"/scenes/{scene_id}")).json()
    objs = {int(o["id"]): o for o in final["scene"]["objects"]}
    lost = [oid for oid, pos in last_pos.items() if oid not in objs or objs[oid].get("center") != pos]
    if lost:
        errors.append(f"lost updates: markers {lost[:10]} are not where their last upsert put them")
    rss["end"] = _rss_kb(pid)
    growth = (rss["end"] - rss["after_warmup"]) / max(1, rss["after_warmup"]) * 100.0
    return {
        "seconds": round(wall, 1), "clients": clients, "queries": len(lat_q), "upserts": len(lat_u),
        "ops_per_s": round((len(lat_q) + len(lat_u)) / wall, 1), "errors": len(errors), "error_examples": errors[:5],
        "stale_reads": stale, "lost_updates": len(lost), "answers_changed": changed,
        "final_revision": final["revision"], "query": _lat(lat_q), "upsert": _lat(lat_u),
        "rss_kb": rss, "rss_growth_pct": round(growth, 2),
        "ok": not errors and growth <= 10.0,
    }


def run_bench_serve(data: Path, scene_id: str | None = None, requests: int = 2000, levels: list[int] | None = None,
                    store_kind: str = "memory", workers: int = 1, soak_seconds: float = 0.0, soak_clients: int = 4,
                    log: Callable[[str], None] = print) -> dict[str, Any]:
    """Run the benchmark (and the soak when ``soak_seconds > 0``); returns the results dict."""
    import httpx

    from .procs import ProcessError, redis_server, sort3d_server

    levels = [1, 8, 32] if levels is None else levels
    if workers > 1 and store_kind == "memory":
        raise BenchServeError("--workers > 1 needs --store sqlite or redis")
    wl = pick_workload(Path(data), scene_id)
    sid, doc, utts = wl["scene_id"], wl["doc"], wl["utterances"]
    log(f"workload: {wl['source']}")
    import os

    res: dict[str, Any] = {"scene_id": sid, "n_objects": len(doc.get("objects") or []), "statements": len(utts),
                           "source": wl["source"], "store": store_kind, "workers": workers, "requests": requests,
                           "cpus": os.cpu_count(), "loadavg_start": [round(x, 2) for x in os.getloadavg()]}
    log("in-process engine ...")
    ip = InProcess(doc, utts)
    expected = ip.expected
    ip_rates = [ip.round(max(1, requests // 2))]
    with contextlib.ExitStack() as stack:
        args = ["--no-access-log", "--log-level", "warning", "--workers", str(workers)]
        try:
            if store_kind == "redis":
                rs = stack.enter_context(redis_server())
                args += ["--redis", rs.url]
            elif store_kind == "sqlite":
                d = stack.enter_context(tempfile.TemporaryDirectory(prefix="sort3d-bench-"))
                args += ["--store", str(Path(d) / "scenes.db")]
            srv = stack.enter_context(sort3d_server(args))
        except ProcessError as e:
            raise BenchServeError(str(e)) from None
        with httpx.Client(base_url=srv.url, timeout=60.0) as c:
            t_h = time.monotonic() + 30
            while True:
                try:
                    if c.get("/health").status_code == 200:
                        break
                except httpx.HTTPError:
                    pass
                if time.monotonic() > t_h:
                    raise BenchServeError("the service did not answer /health within 30 s")
                time.sleep(0.1)
            r = c.put(f"/scenes/{sid}", json=doc)
            if r.status_code not in (200, 201):
                raise BenchServeError(f"PUT /scenes/{sid} failed: HTTP {r.status_code} {r.text[:300]}")
            revision = int(r.json()["revision"])
            for u in utts:  # warm-up: parse + caches in the server (every worker gets some)
                c.post(f"/scenes/{sid}/ground", json={"utterance": u})
        res["service"] = []
        # the in-process rounds are interleaved with the service levels: each level is compared with
        # the in-process rate measured just before and just after it (the machine's load drifts)
        for conc in levels:
            log(f"service, concurrency {conc} ...")
            row = asyncio.run(_load(srv.url, sid, utts, expected, requests, conc, revision, srv.pid))
            ip_rates.append(ip.round(max(1, requests // 2)))
            adjacent = (ip_rates[-2] + ip_rates[-1]) / 2.0
            row["in_process_adjacent_rps"] = round(adjacent, 1)
            row["vs_in_process_pct"] = round(100.0 * row["throughput_rps"] / adjacent, 1)
            res["service"].append(row)
        res["in_process"] = ip.summary()
        res["in_process"]["round_rps"] = [round(x, 1) for x in ip_rates]
        if soak_seconds > 0:
            log(f"soak, {soak_seconds:.0f} s, {soak_clients} clients ...")
            res["soak"] = asyncio.run(_soak(srv.url, sid, doc, utts, expected, soak_seconds, soak_clients, srv.pid))
    res["loadavg_end"] = [round(x, 2) for x in os.getloadavg()]
    res["errors_total"] = sum(r["errors"] for r in res.get("service", [])) + (res.get("soak") or {}).get("errors", 0)
    by_c = {r["concurrency"]: r for r in res.get("service", [])}
    if 8 in by_c:
        res["goals"] = {
            "throughput_ge_50pct_in_process": max(r["vs_in_process_pct"] for r in res["service"]) >= 50.0,
            "p95_le_25ms_at_c8": by_c[8]["p95_ms"] <= 25.0,
        }
    return res


def format_report(res: dict[str, Any]) -> str:
    """Markdown tables of a ``run_bench_serve`` result."""
    lines = [f"scene {res['scene_id']} ({res['n_objects']} objects), {res['statements']} statements; "
             f"store {res['store']}, {res['workers']} worker(s); {res['requests']} requests per row; "
             f"{res.get('cpus')} CPUs, load average {res.get('loadavg_start', ['?'])[0]} at the start, "
             f"{res.get('loadavg_end', ['?'])[0]} at the end", ""]
    ip = res["in_process"]
    lines += ["| mode | concurrency | throughput req/s | vs in-process (adjacent rounds) | p50 ms | p95 ms | p99 ms "
              "| errors | server / client CPU ms per req |",
              "|---|---|---|---|---|---|---|---|---|",
              f"| in-process engine | 1 | {ip['throughput_rps']:.1f} (rounds {', '.join(f'{x:.0f}' for x in ip.get('round_rps', []))}) "
              f"| 100 % | {ip['p50_ms']:.2f} | {ip['p95_ms']:.2f} | {ip['p99_ms']:.2f} | 0 | {ip['cpu_ms_per_req']:.2f} |"]
    for r in res.get("service", []):
        lines.append(f"| service (HTTP) | {r['concurrency']} | {r['throughput_rps']:.1f} | {r['vs_in_process_pct']:.0f} % "
                     f"(of {r['in_process_adjacent_rps']:.0f}) | {r['p50_ms']:.2f} | {r['p95_ms']:.2f} | {r['p99_ms']:.2f} "
                     f"| {r['errors']} | {r['server_cpu_ms_per_req']:.2f} / {r['client_cpu_ms_per_req']:.2f} |")
    if res.get("goals"):
        lines += ["", "goals: " + ", ".join(f"{k}: {'met' if v else 'MISSED'}" for k, v in res["goals"].items())]
    s = res.get("soak")
    if s:
        rss = s["rss_kb"]
        lines += ["", "| soak | value |", "|---|---|",
                  f"| duration / clients | {s['seconds']} s / {s['clients']} |",
                  f"| queries / upserts | {s['queries']} / {s['upserts']} ({s['ops_per_s']} ops/s) |",
                  f"| errors / stale reads / lost updates | {s['errors']} / {s['stale_reads']} / {s['lost_updates']} |",
                  f"| query p50 / p95 ms | {s['query']['p50_ms']:.2f} / {s['query']['p95_ms']:.2f} |",
                  f"| upsert p50 / p95 ms | {s['upsert']['p50_ms']:.2f} / {s['upsert']['p95_ms']:.2f} |",
                  f"| server RSS after warm-up → end (peak) | {rss.get('after_warmup', 0) / 1024:.1f} → "
                  f"{rss.get('end', 0) / 1024:.1f} MiB ({rss.get('peak', 0) / 1024:.1f}) : {s['rss_growth_pct']:+.1f} % |",
                  f"| answers that changed with the markers | {s['answers_changed']} |",
                  f"| verdict | {'ok' if s['ok'] else 'FAILED'} |"]
        if s["error_examples"]:
            lines.append("errors: " + "; ".join(s["error_examples"]))
    for r in res.get("service", []):
        if r["error_examples"]:
            lines.append(f"errors at concurrency {r['concurrency']}: " + "; ".join(r["error_examples"]))
    return "\n".join(lines)
