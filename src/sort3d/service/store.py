"""Scene stores: where the service keeps scene documents and their revisions.

One interface, ``SceneStore``, three backends:

- ``MemoryStore``: a dict behind a lock (one process; lost on restart);
- ``SqliteStore``: one sqlite file in WAL mode (``sort3d serve --store PATH``): survives a restart and
  is shared by the workers of one machine;
- ``RedisStore``: a Redis server (``sort3d serve --redis URL``): shared by every instance behind a load
  balancer.

Every change swaps the whole document together with its revision in one atomic step, so a reader
sees one revision, never half an update. Revisions are positive integers that grow with every change
of a scene and are never reused for the same scene id, not even after a delete (a worker's cache
keyed by (scene_id, revision) can therefore never serve a stale scene). ``expected`` arguments give
optimistic concurrency: the change happens only if the scene's current revision is ``expected``
(``0`` means "the scene must not exist"), otherwise ``RevisionConflict``.

The store also keeps the conversations of the ground endpoints' ``session_id``: per (scene id, session
id) the previous answer (a JSON object), so a follow-up that lands on another worker or instance reads
the same conversation. Sessions are bounded: at most ``SceneStore.max_sessions`` (1,000; the least
recently written go first) and each one expires ``SceneStore.session_ttl_s`` (1 hour) after its last
turn. Deleting a scene drops its sessions. A damaged or foreign stored value reads as no session.
"""

from __future__ import annotations

import json
import sqlite3
import threading
import time
from abc import ABC, abstractmethod
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any


@dataclass(frozen=True)
class StoredScene:
    scene_id: str
    revision: int
    n_objects: int
    doc: dict[str, Any]


@dataclass(frozen=True)
class SceneInfo:
    scene_id: str
    revision: int
    n_objects: int


class StoreError(RuntimeError):
    """The store cannot be opened or reached (bad path, Redis down)."""


class SceneNotFound(KeyError):
    def __init__(self, scene_id: str):
        super().__init__(scene_id)
        self.scene_id = scene_id

    def __str__(self) -> str:
        return f"no scene {self.scene_id!r}"


class RevisionConflict(Exception):
    def __init__(self, scene_id: str, expected: int, actual: int | None):
        super().__init__(scene_id, expected, actual)
        self.scene_id, self.expected, self.actual = scene_id, expected, actual

    def __str__(self) -> str:
        now = "does not exist" if self.actual is None else f"is at revision {self.actual}"
        want = "not to exist" if self.expected == 0 else f"revision {self.expected}"
        return f"scene {self.scene_id!r} {now}, the request expected {want}"


def _dump(doc: dict[str, Any]) -> str:
    return json.dumps(doc, separators=(",", ":"), allow_nan=False)


def _n_objects(doc: dict[str, Any]) -> int:
    objs = doc.get("objects")
    return len(objs) if isinstance(objs, list) else 0


def _check(scene_id: str, expected: int | None, actual: int | None) -> None:
    if expected is None:
        return
    if expected == 0 and actual is None:
        return
    if actual != expected:
        raise RevisionConflict(scene_id, expected, actual)


def _load_session(text: Any) -> dict[str, Any] | None:
    """A stored session value, or None when it is not a JSON object (damaged or written by something else)."""
    if not isinstance(text, (str, bytes)):
        return None
    try:
        value = json.loads(text)
    except (ValueError, RecursionError):
        return None
    return value if isinstance(value, dict) else None


Updater = Callable[[dict[str, Any]], dict[str, Any]]


class SceneStore(ABC):
    """The store interface (all methods are thread-safe)."""

    kind: str = "abstract"

    @abstractmethod
    def revision(self, scene_id: str) -> int | None:
        """The current revision, or None when the scene does not exist (cheap: no document read)."""

    @abstractmethod
    def get(self, scene_id: str) -> StoredScene | None:
        """The document and the revision it belongs to, read together."""

    @abstractmethod
    def put(self, scene_id: str, doc: dict[str, Any], expected: int | None = None) -> StoredScene:
        """Create or replace a scene; returns the stored scene with its new revision."""

    @abstractmethod
    def update(self, scene_id: str, fn: Updater, expected: int | None = None) -> StoredScene:
        """Atomically replace the document by ``fn(current document)``; ``SceneNotFound`` if missing.

        Exceptions raised by ``fn`` propagate and leave the scene unchanged."""

    @abstractmethod
    def delete(self, scene_id: str, expected: int | None = None) -> int:
        """Delete a scene; returns the revision it had; ``SceneNotFound`` if missing."""

    @abstractmethod
    def list(self) -> list[SceneInfo]:
        """Every scene (sorted by id) with its revision and object count."""

    @abstractmethod
    def get_session(self, scene_id: str, session_id: str) -> dict[str, Any] | None:
        """The session's previous answer; None when there is none, it expired or its value is damaged."""

    @abstractmethod
    def put_session(self, scene_id: str, session_id: str, value: dict[str, Any]) -> None:
        """Store the session's latest answer (restarts its time to live; prunes beyond ``max_sessions``)."""

    max_sessions: int = 1000
    session_ttl_s: float = 3600.0

    def close(self) -> None:  # noqa: B027 - optional hook
        """Release connections."""

    def describe(self) -> str:
        return self.kind


# ----------------------------------------------------------------------------------------------- memory
class MemoryStore(SceneStore):
    kind = "memory"

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._scenes: dict[str, tuple[int, int, str]] = {}  # id -> (revision, n_objects, json text)
        self._last: dict[str, int] = {}  # id -> last revision ever used
        # (scene id, session id) -> (expiry time, json text): an LRU, oldest first
        self._sessions: OrderedDict[tuple[str, str], tuple[float, str]] = OrderedDict()

    def revision(self, scene_id: str) -> int | None:
        entry = self._scenes.get(scene_id)
        return None if entry is None else entry[0]

    def get(self, scene_id: str) -> StoredScene | None:
        entry = self._scenes.get(scene_id)  # one tuple: revision and text belong together
        if entry is None:
            return None
        return StoredScene(scene_id, entry[0], entry[1], json.loads(entry[2]))

    def _write(self, scene_id: str, doc: dict[str, Any]) -> StoredScene:
        rev = self._last.get(scene_id, 0) + 1
        text = _dump(doc)
        n = _n_objects(doc)
        self._scenes[scene_id] = (rev, n, text)
        self._last[scene_id] = rev
        return StoredScene(scene_id, rev, n, json.loads(text))

    def put(self, scene_id: str, doc: dict[str, Any], expected: int | None = None) -> StoredScene:
        with self._lock:
            _check(scene_id, expected, self.revision(scene_id))
            return self._write(scene_id, doc)

    def update(self, scene_id: str, fn: Updater, expected: int | None = None) -> StoredScene:
        with self._lock:
            cur = self.get(scene_id)
            if cur is None:
                raise SceneNotFound(scene_id)
            _check(scene_id, expected, cur.revision)
            return self._write(scene_id, fn(cur.doc))

    def delete(self, scene_id: str, expected: int | None = None) -> int:
        with self._lock:
            rev = self.revision(scene_id)
            if rev is None:
                raise SceneNotFound(scene_id)
            _check(scene_id, expected, rev)
            del self._scenes[scene_id]
            for key in [k for k in self._sessions if k[0] == scene_id]:
                del self._sessions[key]
            return rev

    def list(self) -> list[SceneInfo]:
        items = list(self._scenes.items())
        return [SceneInfo(k, v[0], v[1]) for k, v in sorted(items)]

    def get_session(self, scene_id: str, session_id: str) -> dict[str, Any] | None:
        with self._lock:
            entry = self._sessions.get((scene_id, session_id))
        if entry is None or entry[0] < time.time():
            return None
        return _load_session(entry[1])

    def put_session(self, scene_id: str, session_id: str, value: dict[str, Any]) -> None:
        text = _dump(value)
        now = time.time()
        with self._lock:
            key = (scene_id, session_id)
            self._sessions[key] = (now + self.session_ttl_s, text)
            self._sessions.move_to_end(key)
            while len(self._sessions) > self.max_sessions:
                self._sessions.popitem(last=False)
            while self._sessions:  # expired ones are the oldest (every write moves to the end)
                first = next(iter(self._sessions))
                if self._sessions[first][0] >= now:
                    break
                del self._sessions[first]


# ----------------------------------------------------------------------------------------------- sqlite
_SQLITE_SCHEMA = """
CREATE TABLE IF NOT EXISTS scenes (
    scene_id TEXT PRIMARY KEY,
    revision INTEGER NOT NULL,
    n_objects INTEGER NOT NULL,
    doc TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS revisions (
    scene_id TEXT PRIMARY KEY,
    last_revision INTEGER NOT NULL
);
CREATE TABLE IF NOT EXISTS sessions (
    scene_id TEXT NOT NULL,
    session_id TEXT NOT NULL,
    expires REAL NOT NULL,
    value TEXT NOT NULL,
    PRIMARY KEY (scene_id, session_id)
);
CREATE INDEX IF NOT EXISTS sessions_by_expiry ON sessions(expires);
"""


class SqliteStore(SceneStore):
    """sqlite in WAL mode: readers never block the writer; one connection per thread."""

    kind = "sqlite"

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        if self.path.is_dir():
            raise StoreError(f"--store {self.path} is a folder; give a file path such as {self.path / 'scenes.db'}")
        if not self.path.parent.exists():
            raise StoreError(f"--store {self.path}: the folder {self.path.parent} does not exist")
        self._local = threading.local()
        self._all: list[sqlite3.Connection] = []
        self._all_lock = threading.Lock()
        con = self._con()
        try:
            con.execute("PRAGMA journal_mode=WAL")
            con.executescript(_SQLITE_SCHEMA)
        except sqlite3.DatabaseError as e:
            raise StoreError(f"--store {self.path}: not a usable sqlite database ({e})") from None

    def _con(self) -> sqlite3.Connection:
        con = getattr(self._local, "con", None)
        if con is None:
            try:
                con = sqlite3.connect(self.path, timeout=30.0, isolation_level=None, check_same_thread=False)
                con.execute("PRAGMA synchronous=NORMAL")
                con.execute("PRAGMA busy_timeout=30000")
            except sqlite3.DatabaseError as e:
                raise StoreError(f"--store {self.path}: not a usable sqlite database ({e})") from None
            except sqlite3.Error as e:
                raise StoreError(f"--store {self.path}: cannot open ({e})") from None
            self._local.con = con
            with self._all_lock:
                self._all.append(con)
        return con

    def revision(self, scene_id: str) -> int | None:
        row = self._con().execute("SELECT revision FROM scenes WHERE scene_id=?", (scene_id,)).fetchone()
        return None if row is None else int(row[0])

    def get(self, scene_id: str) -> StoredScene | None:
        row = self._con().execute(
            "SELECT revision, n_objects, doc FROM scenes WHERE scene_id=?", (scene_id,)
        ).fetchone()
        if row is None:
            return None
        return StoredScene(scene_id, int(row[0]), int(row[1]), json.loads(row[2]))

    def _txn(self, scene_id: str, body: Callable[[sqlite3.Connection], Any]) -> Any:
        con = self._con()
        con.execute("BEGIN IMMEDIATE")  # takes the write lock now: read-modify-write is atomic
        try:
            out = body(con)
        except BaseException:
            con.execute("ROLLBACK")
            raise
        con.execute("COMMIT")
        return out

    @staticmethod
    def _write(con: sqlite3.Connection, scene_id: str, doc: dict[str, Any]) -> StoredScene:
        row = con.execute("SELECT last_revision FROM revisions WHERE scene_id=?", (scene_id,)).fetchone()
        rev = (int(row[0]) if row else 0) + 1
        text = _dump(doc)
        n = _n_objects(doc)
        con.execute(
            "INSERT INTO scenes(scene_id, revision, n_objects, doc) VALUES(?,?,?,?) "
            "ON CONFLICT(scene_id) DO UPDATE SET revision=excluded.revision, n_objects=excluded.n_objects, "
            "doc=excluded.doc",
            (scene_id, rev, n, text),
        )
        con.execute(
            "INSERT INTO revisions(scene_id, last_revision) VALUES(?,?) "
            "ON CONFLICT(scene_id) DO UPDATE SET last_revision=excluded.last_revision",
            (scene_id, rev),
        )
        return StoredScene(scene_id, rev, n, json.loads(text))

    def _current(self, con: sqlite3.Connection, scene_id: str) -> tuple[int, dict[str, Any]] | None:
        row = con.execute("SELECT revision, doc FROM scenes WHERE scene_id=?", (scene_id,)).fetchone()
        return None if row is None else (int(row[0]), json.loads(row[1]))

    def put(self, scene_id: str, doc: dict[str, Any], expected: int | None = None) -> StoredScene:
        def body(con: sqlite3.Connection) -> StoredScene:
            if expected is not None:
                row = con.execute("SELECT revision FROM scenes WHERE scene_id=?", (scene_id,)).fetchone()
                _check(scene_id, expected, None if row is None else int(row[0]))
            return self._write(con, scene_id, doc)

        return self._txn(scene_id, body)

    def update(self, scene_id: str, fn: Updater, expected: int | None = None) -> StoredScene:
        def body(con: sqlite3.Connection) -> StoredScene:
            cur = self._current(con, scene_id)
            if cur is None:
                raise SceneNotFound(scene_id)
            _check(scene_id, expected, cur[0])
            return self._write(con, scene_id, fn(cur[1]))

        return self._txn(scene_id, body)

    def delete(self, scene_id: str, expected: int | None = None) -> int:
        def body(con: sqlite3.Connection) -> int:
            row = con.execute("SELECT revision FROM scenes WHERE scene_id=?", (scene_id,)).fetchone()
            if row is None:
                raise SceneNotFound(scene_id)
            _check(scene_id, expected, int(row[0]))
            con.execute("DELETE FROM scenes WHERE scene_id=?", (scene_id,))
            con.execute("DELETE FROM sessions WHERE scene_id=?", (scene_id,))
            return int(row[0])

        return self._txn(scene_id, body)

    def list(self) -> list[SceneInfo]:
        rows = self._con().execute("SELECT scene_id, revision, n_objects FROM scenes ORDER BY scene_id").fetchall()
        return [SceneInfo(str(r[0]), int(r[1]), int(r[2])) for r in rows]

    def get_session(self, scene_id: str, session_id: str) -> dict[str, Any] | None:
        row = self._con().execute(
            "SELECT value FROM sessions WHERE scene_id=? AND session_id=? AND expires>=?",
            (scene_id, session_id, time.time()),
        ).fetchone()
        return None if row is None else _load_session(row[0])

    def put_session(self, scene_id: str, session_id: str, value: dict[str, Any]) -> None:
        text = _dump(value)

        def body(con: sqlite3.Connection) -> None:
            now = time.time()
            con.execute(
                "INSERT INTO sessions(scene_id, session_id, expires, value) VALUES(?,?,?,?) "
                "ON CONFLICT(scene_id, session_id) DO UPDATE SET expires=excluded.expires, value=excluded.value",
                (scene_id, session_id, now + self.session_ttl_s, text),
            )
            con.execute("DELETE FROM sessions WHERE expires<?", (now,))
            con.execute(  # beyond the bound: the least recently written go (every write restarts the expiry)
                "DELETE FROM sessions WHERE rowid IN (SELECT rowid FROM sessions ORDER BY expires DESC "
                "LIMIT -1 OFFSET ?)", (self.max_sessions,),
            )

        self._txn(scene_id, body)

    def close(self) -> None:
        with self._all_lock:
            for con in self._all:
                try:
                    con.close()
                except sqlite3.Error:
                    pass
            self._all.clear()
        self._local = threading.local()

    def describe(self) -> str:
        return f"sqlite ({self.path})"


# ------------------------------------------------------------------------------------------------ redis
class RedisStore(SceneStore):
    """Redis (redis-py): a hash per scene {revision, n_objects, doc}, a never-reset revision counter
    per scene, a set of scene ids; changes are WATCH / MULTI / EXEC transactions (retried on a race).

    A session is a string key with a TTL (``session_ttl_s``), indexed in a sorted set by expiry (to
    prune beyond ``max_sessions``) and in a per-scene set (dropped with the scene)."""

    kind = "redis"
    MAX_RETRIES = 50

    def __init__(self, url: str, prefix: str = "sort3d:") -> None:
        try:
            import redis
        except ImportError:
            raise StoreError("the Redis store needs redis-py: pip install 'sort3d[service]'") from None
        self._redis_mod = redis
        self.url = url
        self.prefix = prefix
        try:
            self.r = redis.Redis.from_url(url, decode_responses=True, socket_timeout=10, socket_connect_timeout=5)
            self.r.ping()
        except ValueError as e:
            raise StoreError(f"--redis {_safe_url(url)}: bad URL ({e})") from None
        except redis.exceptions.RedisError as e:
            raise StoreError(f"--redis {_safe_url(url)}: cannot reach the Redis server ({type(e).__name__})") from None

    def _k(self, scene_id: str) -> str:
        return f"{self.prefix}scene:{scene_id}"

    def _rk(self, scene_id: str) -> str:
        return f"{self.prefix}rev:{scene_id}"

    @property
    def _ids(self) -> str:
        return f"{self.prefix}scenes"

    def _err(self, e: Exception) -> StoreError:
        return StoreError(f"the Redis store failed ({type(e).__name__})")

    def revision(self, scene_id: str) -> int | None:
        try:
            v = self.r.hget(self._k(scene_id), "revision")
        except self._redis_mod.exceptions.RedisError as e:
            raise self._err(e) from None
        return None if v is None else int(v)

    def get(self, scene_id: str) -> StoredScene | None:
        try:
            rev, n, text = self.r.hmget(self._k(scene_id), ["revision", "n_objects", "doc"])
        except self._redis_mod.exceptions.RedisError as e:
            raise self._err(e) from None
        if rev is None or text is None:
            return None
        return StoredScene(scene_id, int(rev), int(n or 0), json.loads(text))

    def _transact(self, scene_id: str, decide: Callable[[Any], tuple[str, Any]]) -> Any:
        """Run ``decide(pipe)`` under WATCH of the scene's keys; it returns ("write", doc) or
        ("delete", rev); retried when another client changed the keys in between."""
        redis = self._redis_mod
        key, rkey = self._k(scene_id), self._rk(scene_id)
        for _ in range(self.MAX_RETRIES):
            try:
                with self.r.pipeline(transaction=True) as pipe:
                    try:
                        pipe.watch(key, rkey)
                        action, value = decide(pipe)
                        if action == "delete":
                            pipe.multi()
                            pipe.delete(key)
                            pipe.srem(self._ids, scene_id)
                            pipe.execute()
                            return value
                        last = pipe.get(rkey)
                        rev = (int(last) if last else 0) + 1
                        text = _dump(value)
                        n = _n_objects(value)
                        pipe.multi()
                        pipe.hset(key, mapping={"revision": rev, "n_objects": n, "doc": text})
                        pipe.set(rkey, rev)
                        pipe.sadd(self._ids, scene_id)
                        pipe.execute()
                        return StoredScene(scene_id, rev, n, json.loads(text))
                    except redis.exceptions.WatchError:
                        continue
            except redis.exceptions.RedisError as e:
                raise self._err(e) from None
        raise StoreError(f"scene {scene_id!r}: too many concurrent writers, gave up after {self.MAX_RETRIES} tries")

    def _current(self, pipe: Any, scene_id: str) -> tuple[int, str] | None:
        rev, text = pipe.hmget(self._k(scene_id), ["revision", "doc"])
        return None if rev is None or text is None else (int(rev), text)

    def put(self, scene_id: str, doc: dict[str, Any], expected: int | None = None) -> StoredScene:
        def decide(pipe: Any) -> tuple[str, Any]:
            if expected is not None:
                cur = pipe.hget(self._k(scene_id), "revision")
                _check(scene_id, expected, None if cur is None else int(cur))
            return "write", doc

        return self._transact(scene_id, decide)

    def update(self, scene_id: str, fn: Updater, expected: int | None = None) -> StoredScene:
        def decide(pipe: Any) -> tuple[str, Any]:
            cur = self._current(pipe, scene_id)
            if cur is None:
                raise SceneNotFound(scene_id)
            _check(scene_id, expected, cur[0])
            return "write", fn(json.loads(cur[1]))

        return self._transact(scene_id, decide)

    def delete(self, scene_id: str, expected: int | None = None) -> int:
        def decide(pipe: Any) -> tuple[str, Any]:
            cur = pipe.hget(self._k(scene_id), "revision")
            if cur is None:
                raise SceneNotFound(scene_id)
            _check(scene_id, expected, int(cur))
            return "delete", int(cur)

        rev = self._transact(scene_id, decide)
        try:
            members = [str(m) for m in self.r.smembers(self._ssk(scene_id))]
            self._drop_sessions(members)
            self.r.delete(self._ssk(scene_id))
        except self._redis_mod.exceptions.RedisError as e:
            raise self._err(e) from None
        return int(rev)

    # sessions: member = JSON [scene id, session id] (unambiguous whatever the ids contain); keys:
    # session:<member> (the value, with a TTL), scene-sessions:<scene id> (a set), sessions (by expiry)
    def _sk(self, member: str) -> str:
        return f"{self.prefix}session:{member}"

    def _ssk(self, scene_id: str) -> str:
        return f"{self.prefix}scene-sessions:{scene_id}"

    def _drop_sessions(self, members: list[str]) -> None:
        if not members:
            return
        pipe = self.r.pipeline(transaction=False)
        for m in members:
            pipe.delete(self._sk(m))
            pipe.zrem(f"{self.prefix}sessions", m)
            try:
                scene_id = json.loads(m)[0]
            except (ValueError, IndexError, KeyError, TypeError):
                continue
            if isinstance(scene_id, str):
                pipe.srem(self._ssk(scene_id), m)
        pipe.execute()

    def get_session(self, scene_id: str, session_id: str) -> dict[str, Any] | None:
        try:
            text = self.r.get(self._sk(json.dumps([scene_id, session_id])))
        except self._redis_mod.exceptions.RedisError as e:
            raise self._err(e) from None
        return _load_session(text)

    def put_session(self, scene_id: str, session_id: str, value: dict[str, Any]) -> None:
        text = _dump(value)
        member = json.dumps([scene_id, session_id])
        ttl_ms = max(1, int(self.session_ttl_s * 1000))
        now = time.time()
        idx = f"{self.prefix}sessions"
        try:
            pipe = self.r.pipeline(transaction=True)
            pipe.set(self._sk(member), text, px=ttl_ms)
            pipe.zadd(idx, {member: now + self.session_ttl_s})
            pipe.sadd(self._ssk(scene_id), member)
            pipe.pexpire(self._ssk(scene_id), ttl_ms)
            pipe.execute()
            stale = [str(m) for m in self.r.zrangebyscore(idx, "-inf", now)]
            if self.r.zcard(idx) > self.max_sessions:
                stale += [str(m) for m in self.r.zrange(idx, 0, -(self.max_sessions + 1))]
            self._drop_sessions(list(dict.fromkeys(stale)))
        except self._redis_mod.exceptions.RedisError as e:
            raise self._err(e) from None

    def list(self) -> list[SceneInfo]:
        try:
            ids = sorted(str(x) for x in self.r.smembers(self._ids))
            if not ids:
                return []
            pipe = self.r.pipeline(transaction=False)
            for sid in ids:
                pipe.hmget(self._k(sid), ["revision", "n_objects"])
            rows = pipe.execute()
        except self._redis_mod.exceptions.RedisError as e:
            raise self._err(e) from None
        return [SceneInfo(sid, int(r[0]), int(r[1] or 0)) for sid, r in zip(ids, rows, strict=True) if r[0] is not None]

    def close(self) -> None:
        try:
            self.r.close()
        except Exception:  # noqa: BLE001 - closing a dead connection
            pass

    def describe(self) -> str:
        return f"redis ({_safe_url(self.url)})"


def _safe_url(url: str) -> str:
    """A Redis URL without its password (redis://user:secret@host -> redis://user:***@host)."""
    if "@" not in url or "://" not in url:
        return url
    scheme, rest = url.split("://", 1)
    cred, host = rest.rsplit("@", 1)
    user = cred.split(":", 1)[0] if ":" in cred else ""
    return f"{scheme}://{user}:***@{host}"


def open_store(store: str | Path | None = None, redis_url: str | None = None) -> SceneStore:
    """The store for ``sort3d serve``'s ``--store`` / ``--redis`` options (memory when neither)."""
    if store is not None and redis_url is not None:
        raise StoreError("give either --store PATH (sqlite) or --redis URL, not both")
    if redis_url is not None:
        return RedisStore(redis_url)
    if store is not None:
        return SqliteStore(store)
    return MemoryStore()
