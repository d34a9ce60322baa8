"""Start and stop local server processes on loopback: a ``sort3d serve`` subprocess and a throw-away
``redis-server`` (used by ``sort3d bench serve`` and by the tests). Both bind 127.0.0.1 on a free port
and are always stopped by the caller (context managers)."""

from __future__ import annotations

import contextlib
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path


class ProcessError(RuntimeError):
    """A helper server could not be started (the message says which and why)."""


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _wait_port(port: int, proc: subprocess.Popen, timeout: float, what: str, log: Path | None) -> None:
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        if proc.poll() is not None:
            tail = log.read_text(errors="replace")[-2000:] if log and log.exists() else ""
            raise ProcessError(f"{what} exited with code {proc.returncode} before listening:\n{tail}")
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
            s.settimeout(0.2)
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.05)
    raise ProcessError(f"{what} did not listen on 127.0.0.1:{port} within {timeout:.0f} s")


def _stop(proc: subprocess.Popen, grace: float = 10.0) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=grace)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=5)


@dataclass
class RunningServer:
    url: str
    port: int
    pid: int
    log: Path


@contextlib.contextmanager
def redis_server(workdir: str | Path | None = None) -> Iterator[RunningServer]:
    """A real ``redis-server`` on a free loopback port, data in a temp folder; stopped on exit."""
    exe = shutil.which("redis-server")
    if exe is None:
        raise ProcessError("redis-server is not installed (Debian: apt-get install -y redis-server)")
    with tempfile.TemporaryDirectory(prefix="sort3d-redis-", dir=workdir) as d:
        port = free_port()
        log = Path(d) / "redis.log"
        args = [exe, "--port", str(port), "--bind", "127.0.0.1", "--dir", d, "--save", "", "--appendonly", "no",
                "--protected-mode", "yes", "--logfile", str(log), "--daemonize", "no"]
        proc = subprocess.Popen(args, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            _wait_port(port, proc, 20.0, "redis-server", log)
            yield RunningServer(url=f"redis://127.0.0.1:{port}/0", port=port, pid=proc.pid, log=log)
        finally:
            _stop(proc)


def package_root() -> str:
    """The folder holding the ``sort3d`` package in use (put on the child's PYTHONPATH)."""
    import sort3d

    return str(Path(sort3d.__file__).resolve().parents[1])


@contextlib.contextmanager
def sort3d_server(args: list[str] | None = None, env: dict[str, str] | None = None,
                  timeout: float = 60.0, logdir: str | Path | None = None) -> Iterator[RunningServer]:
    """``python -m sort3d serve --host 127.0.0.1 --port <free> ARGS`` as a subprocess; stopped on exit.

    Its output goes to ``serve-<port>.log`` in ``logdir`` (kept), or in a temp folder (removed)."""
    port = free_port()
    child_env = dict(os.environ)
    child_env.update(env or {})
    child_env["PYTHONPATH"] = package_root() + os.pathsep + child_env.get("PYTHONPATH", "")
    with contextlib.ExitStack() as stack:
        folder = Path(logdir) if logdir is not None else Path(stack.enter_context(
            tempfile.TemporaryDirectory(prefix="sort3d-serve-")))
        log = folder / f"serve-{port}.log"
        cmd = [sys.executable, "-m", "sort3d", "serve", "--host", "127.0.0.1", "--port", str(port), *(args or [])]
        fh = stack.enter_context(open(log, "wb"))
        proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=fh, stderr=subprocess.STDOUT, env=child_env)
        try:
            _wait_port(port, proc, timeout, "sort3d serve", log)
            yield RunningServer(url=f"http://127.0.0.1:{port}", port=port, pid=proc.pid, log=log)
        finally:
            _stop(proc)
