"""The HTTP grounding service (FastAPI): scenes kept in a store, queried by id, edited object by object.

``create_app(config, store)`` builds the ASGI app; ``sort3d serve`` runs it with uvicorn. Endpoints
(see ``docs/service.md``; OpenAPI at ``/docs``):

- ``GET /health``; ``GET /tools`` (the tool schemas, as ``sort3d tools --schema``);
- ``PUT / GET / DELETE /scenes/{scene_id}``, ``GET /scenes``;
- ``PATCH /scenes/{scene_id}/objects`` ``{"upsert": [...], "delete": [...]}`` (``sort3d.scene.edit``);
- ``GET /scenes/{scene_id}/captions``: with ``sort3d serve --frames DIR``, the scene's frames
  (``DIR/<scene_id>``) and the captions made so far; grounding then captions, once, the objects each
  request needs (``sort3d.service.captions``) and says which in the result's ``captions`` block;
- ``POST /scenes/{scene_id}/ground`` and the stateless ``POST /ground``: exactly
  ``sort3d.engine.ground(...).to_dict()`` (the JSON of ``sort3d ground``) plus ``revision``.

Scene documents are validated by the native loader (``sort3d.scene.io_native.scene_from_dict``), so
the service accepts exactly what ``sort3d ground --scene`` reads. Bad input gets a 4xx whose JSON
``detail`` names the problem; an unexpected failure is logged server-side and answered with a generic
500 (no traceback). Secrets (the bearer token, the LLM API key) are redacted from every response body
and every log line.
"""

import hmac
import json
import logging
import os
import re
import threading
from collections import OrderedDict
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Annotated, Any, Literal

from ..errors import Sort3DError
from .models import GroundRequest, ObjectPatch, RobotPose, StatelessGroundRequest
from .store import (
    MemoryStore,
    RevisionConflict,
    SceneNotFound,
    SceneStore,
    StoreError,
)

if TYPE_CHECKING:  # pragma: no cover
    from fastapi import FastAPI

    from ..scene.model import Scene

log = logging.getLogger("sort3d.service")

SCENE_ID_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.\-]{0,127}$")
OPEN_PATHS = ("/health", "/docs", "/docs/oauth2-redirect", "/openapi.json", "/redoc")


def _need_extra() -> None:
    try:
        import fastapi  # noqa: F401
        import uvicorn  # noqa: F401
    except ImportError as e:
        raise ImportError(f"the service needs the service extra: pip install 'sort3d[service]' ({e})") from None


@dataclass
class ServiceConfig:
    """Limits and settings of one service instance (the ``sort3d serve`` flags)."""

    max_body_bytes: int = 32 * 1024 * 1024
    max_utterance_chars: int = 2000
    max_objects: int = 10_000
    default_engine: str = "offline"
    cache_size: int = 32
    token: str | None = field(default=None, repr=False)
    llm_config: Any = field(default=None, repr=False)
    extra_secrets: tuple[str, ...] = field(default=(), repr=False)
    # lazy captions (sort3d.captions.CaptionerConfig or its dict; ``frames`` = the folder of per-scene
    # frames folders)
    captions: Any = field(default=None, repr=False)

    def __post_init__(self) -> None:
        if isinstance(self.captions, dict):
            from ..captions.config import CaptionerConfig

            self.captions = CaptionerConfig.from_dict(self.captions)

    def secrets(self) -> list[str]:
        """Every value that must never be shown: the token and the LLM API key (if set)."""
        out = [self.token or ""]
        key_envs = {"OPENAI_API_KEY"}
        env_name = getattr(self.llm_config, "api_key_env", None)
        if isinstance(env_name, str):
            key_envs.add(env_name)
        if os.environ.get("SORT3D_LLM_API_KEY_ENV"):
            key_envs.add(os.environ["SORT3D_LLM_API_KEY_ENV"])
        vlm_env = getattr(self.captions, "vlm_api_key_env", None)
        if isinstance(vlm_env, str):
            key_envs.add(vlm_env)
        out.extend(os.environ.get(n, "") for n in key_envs)
        out.extend(self.extra_secrets)
        return sorted({s for s in out if s and len(s) >= 4}, key=len, reverse=True)


class Redactor:
    """Replaces secret values by ``***`` in text (responses) and log records."""

    def __init__(self, secrets: list[str]):
        self.secrets = list(secrets)

    def __call__(self, text: str) -> str:
        for s in self.secrets:
            if s in text:
                text = text.replace(s, "***")
        return text


class RedactingFilter(logging.Filter):
    def __init__(self, redact: Redactor):
        super().__init__()
        self.redact = redact

    def filter(self, record: logging.LogRecord) -> bool:
        if self.redact.secrets:
            try:
                msg = record.getMessage()
            except Exception:  # noqa: BLE001 - a malformed record: leave it to logging
                return True
            clean = self.redact(msg)
            if record.exc_info and record.exc_info[1] is not None:
                clean_exc = self.redact(logging.Formatter().formatException(record.exc_info))
                clean = f"{clean}\n{clean_exc}"
                record.exc_info = None
                record.exc_text = None
            record.msg, record.args = clean, None
        return True


LOGGERS = ("sort3d", "sort3d.service", "uvicorn", "uvicorn.error", "uvicorn.access", "fastapi",
           "openai", "httpx", "httpcore")
_LOG_REDACTOR = Redactor([])  # one per process: the union of the secrets of every app built here


def install_log_redaction(redact: Redactor) -> None:
    """Redact ``redact``'s secrets from every record of the service's, uvicorn's and the LLM client's
    loggers, and from everything the root logger's handlers print."""
    _LOG_REDACTOR.secrets = sorted(set(_LOG_REDACTOR.secrets) | set(redact.secrets), key=len, reverse=True)
    filt = RedactingFilter(_LOG_REDACTOR)
    targets: list[logging.Filterer] = [logging.getLogger()]
    for name in LOGGERS:
        targets.append(logging.getLogger(name))
    handlers = [h for t in targets if isinstance(t, logging.Logger) for h in t.handlers]
    for t in [*targets, *handlers]:
        if not any(isinstance(f, RedactingFilter) for f in t.filters):
            t.addFilter(filt)


class SceneCache:
    """Parsed scenes keyed by (scene_id, revision); least recently used entries are dropped."""

    def __init__(self, size: int = 32):
        self.size = max(1, int(size))
        self._d: OrderedDict[tuple[str, int], Scene] = OrderedDict()
        self._lock = threading.Lock()
        self.hits = 0
        self.misses = 0

    def get(self, key: tuple[str, int]) -> "Scene | None":
        with self._lock:
            sc = self._d.get(key)
            if sc is not None:
                self._d.move_to_end(key)
                self.hits += 1
            else:
                self.misses += 1
            return sc

    def peek(self, key: tuple[str, int]) -> bool:
        """Whether ``key`` is cached (no hit / miss counted)."""
        return key in self._d

    def put(self, key: tuple[str, int], scene: "Scene") -> None:
        with self._lock:
            # older revisions of the same scene are never asked for again
            for k in [k for k in self._d if k[0] == key[0] and k[1] < key[1]]:
                del self._d[k]
            self._d[key] = scene
            self._d.move_to_end(key)
            while len(self._d) > self.size:
                self._d.popitem(last=False)

    def drop(self, scene_id: str) -> None:
        with self._lock:
            for k in [k for k in self._d if k[0] == scene_id]:
                del self._d[k]

    def __len__(self) -> int:
        return len(self._d)


class ApiError(Exception):
    """An error answered with ``status`` and ``{"detail": detail}``."""

    def __init__(self, status: int, detail: str, headers: dict[str, str] | None = None):
        super().__init__(detail)
        self.status, self.detail, self.headers = status, detail, headers or {}


def _parse_if_match(value: str | None) -> int | Literal["*"] | None:
    if value is None:
        return None
    v = value.strip()
    if v == "*":
        return "*"
    if v.startswith("W/"):
        v = v[2:]
    v = v.strip('"')
    if not v.isdigit() or len(v) > 18:
        raise ApiError(400, f"If-Match must be a scene revision such as \"3\" (or *), got {value[:40]!r}")
    return int(v)


def _check_scene_id(scene_id: str) -> None:
    if not SCENE_ID_RE.match(scene_id):
        raise ApiError(
            400,
            f"bad scene id {scene_id[:60]!r}: use 1-128 letters, digits, '_', '-' or '.', starting with a letter or digit",
        )


def _strict_json(doc: Any, what: str) -> None:
    try:
        json.dumps(doc, allow_nan=False)
    except ValueError:
        raise ApiError(422, f"{what} contains NaN or Infinity, which is not JSON") from None


def _plain_json(v: Any) -> Any:
    """``v`` as strict JSON values: non-finite floats become null, numpy scalars plain numbers."""
    import math

    if isinstance(v, dict):
        return {str(k): _plain_json(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_plain_json(x) for x in v]
    if hasattr(v, "item") and callable(v.item) and not isinstance(v, str | bytes):
        try:
            v = v.item()
        except (TypeError, ValueError):
            return str(v)
    if isinstance(v, float):
        return v if math.isfinite(v) else None
    if v is None or isinstance(v, bool | int | str):
        return v
    return str(v)


class BodyLimitMiddleware:
    """Pure ASGI: answers 413 when a request body is larger than ``max_bytes`` (Content-Length or
    streamed), before the body is parsed."""

    def __init__(self, app: Any, max_bytes: int):
        self.app = app
        self.max_bytes = max_bytes

    async def _reject(self, send: Any, size: str) -> None:
        body = json.dumps(
            {"detail": f"the request body is {size} bytes; the limit is {self.max_bytes} bytes (--max-body-bytes)"}
        ).encode()
        await send({"type": "http.response.start", "status": 413,
                    "headers": [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode()),
                                (b"connection", b"close")]})
        await send({"type": "http.response.body", "body": body})

    async def __call__(self, scope: Any, receive: Any, send: Any) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        length = None
        for k, v in scope.get("headers") or []:
            if k == b"content-length":
                try:
                    length = int(v)
                except ValueError:
                    length = None
        if length is not None and length > self.max_bytes:
            await self._reject(send, str(length))
            return
        if length is not None:
            await self.app(scope, receive, send)
            return
        # no Content-Length (chunked): read up to the limit, then replay
        chunks: list[bytes] = []
        total = 0
        more = True
        while more:
            msg = await receive()
            if msg["type"] != "http.request":
                chunks = []
                break
            body = msg.get("body", b"")
            total += len(body)
            if total > self.max_bytes:
                await self._reject(send, f"more than {self.max_bytes}")
                return
            chunks.append(body)
            more = msg.get("more_body", False)
        data = b"".join(chunks)
        sent = False

        async def replay() -> Any:
            nonlocal sent
            if not sent:
                sent = True
                return {"type": "http.request", "body": data, "more_body": False}
            return await receive()

        await self.app(scope, replay, send)


def create_app(config: "ServiceConfig | None" = None, store: SceneStore | None = None) -> "FastAPI":
    """The FastAPI application (see the module docstring for the endpoints)."""
    _need_extra()
    from fastapi import Body, Depends, FastAPI, Header, Request
    from fastapi.exceptions import RequestValidationError
    from fastapi.responses import Response
    from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
    from starlette.concurrency import run_in_threadpool
    from starlette.exceptions import HTTPException as StarletteHTTPException

    from .. import __version__
    from ..engine import ground as ground_fn
    from ..scene.edit import apply_object_patch
    from ..scene.io import SceneFormatError
    from ..scene.io_native import scene_from_dict

    cfg = config or ServiceConfig()
    st = store if store is not None else MemoryStore()
    redact = Redactor(cfg.secrets())
    install_log_redaction(redact)
    cache = SceneCache(cfg.cache_size)
    captioners = None
    if cfg.captions is not None:
        from .captions import SceneCaptioners

        captioners = SceneCaptioners(cfg.captions)
    bearer = HTTPBearer(auto_error=False, description="Bearer token (sort3d serve --token-env NAME)")

    tags = [
        {"name": "scenes", "description": "Scene documents (the native JSON of `sort3d ground --scene`)."},
        {"name": "grounding", "description": "Ground a sentence: the JSON of `sort3d ground` plus `revision`."},
        {"name": "meta", "description": "Health and tool schemas."},
    ]
    app = FastAPI(
        title="sort3d grounding service",
        version=__version__,
        description="Zero-shot 3D referential grounding over HTTP: keep scenes (live maps) by id, edit them "
        "object by object, ground sentences to object ids, explanations and waypoints.",
        openapi_tags=tags,
    )
    app.add_middleware(BodyLimitMiddleware, max_bytes=cfg.max_body_bytes)
    app.state.config = cfg
    app.state.store = st
    app.state.cache = cache
    app.state.redact = redact
    app.state.captioners = captioners

    # ------------------------------------------------------------------------------------- helpers
    def reply(obj: Any, status: int = 200, headers: dict[str, str] | None = None) -> Response:
        try:
            text = json.dumps(obj, separators=(",", ":"), allow_nan=False)
        except (ValueError, TypeError):  # a NaN or a numpy value slipped through: strict JSON anyway
            text = json.dumps(_plain_json(obj), separators=(",", ":"), allow_nan=False)
        return Response(content=redact(text), status_code=status, media_type="application/json", headers=headers)

    def etag(rev: int) -> dict[str, str]:
        return {"ETag": f'"{rev}"'}

    def check_token(creds: HTTPAuthorizationCredentials | None) -> None:
        if cfg.token is None:
            return
        if creds is None or creds.scheme.lower() != "bearer":
            raise ApiError(401, "missing bearer token (send 'Authorization: Bearer <token>')",
                           {"WWW-Authenticate": "Bearer"})
        if not hmac.compare_digest(creds.credentials.encode(), cfg.token.encode()):
            raise ApiError(401, "invalid bearer token", {"WWW-Authenticate": "Bearer"})

    async def auth(creds: Annotated[HTTPAuthorizationCredentials | None, Depends(bearer)]) -> None:
        check_token(creds)

    guarded = [Depends(auth)] if cfg.token is not None else []  # no per-request cost without a token

    def expected_of(if_match: str | None, scene_id: str) -> int | None:
        m = _parse_if_match(if_match)
        if m == "*":
            rev = st.revision(scene_id)
            if rev is None:
                raise ApiError(409, f"If-Match: * but there is no scene {scene_id!r}")
            return rev
        return m

    def validate_doc(doc: Any, where: str) -> "Scene":
        if not isinstance(doc, dict):
            raise ApiError(422, f"{where}: a scene must be a JSON object, got {type(doc).__name__}")
        _strict_json(doc, where)
        objs = doc.get("objects")
        if isinstance(objs, list) and len(objs) > cfg.max_objects:
            raise ApiError(413, f"{where} has {len(objs)} objects; the limit is {cfg.max_objects} (--max-objects)")
        try:
            return scene_from_dict(doc, source=where, estimate_free=False)
        except SceneFormatError as e:
            raise ApiError(422, str(e)) from None
        except (ValueError, TypeError) as e:
            raise ApiError(422, f"{where}: invalid scene ({e})") from None

    def parsed_scene(scene_id: str) -> "tuple[Scene, int]":
        rev = st.revision(scene_id)
        if rev is None:
            raise ApiError(404, f"no scene {scene_id!r} (PUT /scenes/{scene_id} first)")
        sc = cache.get((scene_id, rev))
        if sc is not None:
            return sc, rev
        stored = st.get(scene_id)
        if stored is None:  # deleted in between
            raise ApiError(404, f"no scene {scene_id!r}")
        try:
            sc = scene_from_dict(stored.doc, source=f"scene {scene_id}", estimate_free=True)
        except SceneFormatError as e:
            raise ApiError(422, f"the stored scene no longer validates: {e}") from None
        cache.put((scene_id, stored.revision), sc)
        return sc, stored.revision

    def warm(stored: Any, previous: "Scene | None" = None) -> None:
        """Parse a revision this worker just wrote, so its next query does not wait for the parse; after an
        object patch the ``previous`` revision's free-space graph is carried over (updated locally)."""
        from ..scene.edit import scene_after_patch

        try:
            sc = scene_after_patch(previous, stored.doc, source=f"scene {stored.scene_id}", estimate_free=True)
        except SceneFormatError:  # cannot happen for a validated document; the query path reports it
            return
        cache.put((stored.scene_id, stored.revision), sc)

    # conversations: (scene key, session id) -> the previous answer (a bounded LRU in this worker)
    sessions: OrderedDict[tuple[str, str], dict[str, Any]] = OrderedDict()
    sessions_lock = threading.Lock()
    max_sessions = 1000

    def scene_captioner(scene_id: str) -> tuple[Any, str | None]:
        """The stored scene's lazy captioner (None without frames) and the error of a bad frames folder."""
        if captioners is None:
            return None, None
        try:
            return captioners.get(scene_id), None
        except Sort3DError as e:  # CaptionError: the folder does not validate
            return None, f"captions: {e}"

    def run_ground(scene: "Scene", req: GroundRequest, scene_key: str = "", captioner: Any = None) -> dict[str, Any]:
        if len(req.utterance) > cfg.max_utterance_chars:
            raise ApiError(
                422, f"the utterance has {len(req.utterance)} characters; the limit is {cfg.max_utterance_chars} "
                "(--max-utterance-chars)"
            )
        engine = req.engine or cfg.default_engine
        llm_cfg = None
        if engine == "llm":
            llm_cfg = cfg.llm_config
            if llm_cfg is None:
                try:
                    from ..llm.config import load_config

                    llm_cfg = cfg.llm_config = load_config(None)
                    redact.secrets = cfg.secrets()
                    install_log_redaction(redact)
                except ImportError as e:
                    raise ApiError(422, f"the LLM engine needs the llm extra: pip install 'sort3d[llm]' ({e})") from None
                except (ValueError, OSError) as e:
                    raise ApiError(422, f"the LLM engine is not configured: {e}") from None
        pos = None
        if req.robot_pose is not None:
            rp = req.robot_pose
            if isinstance(rp, RobotPose):
                pos = [rp.x, rp.y] if rp.z is None else [rp.x, rp.y, rp.z]
            else:
                if len(rp) not in (2, 3):
                    raise ApiError(422, f"robot_pose must be {{x, y}} or a list of 2 or 3 numbers, got {len(rp)} numbers")
                pos = list(rp)
        key = (scene_key, req.session_id) if req.session_id else None
        context = None
        if key is not None:
            with sessions_lock:
                context = sessions.get(key)
        try:
            result = ground_fn(scene, req.utterance, engine=engine, llm_config=llm_cfg, robot_position=pos,
                               context=context, captioner=captioner)
        except Sort3DError as e:  # GroundingError and every other domain error: bad input, named
            raise ApiError(422, str(e)) from None
        out = result.to_dict()
        if key is not None:
            with sessions_lock:
                sessions[key] = {k: v for k, v in out.items() if k not in ("trace", "program")}
                sessions.move_to_end(key)
                while len(sessions) > max_sessions:
                    sessions.popitem(last=False)
            out["session_id"] = req.session_id
        llm = out.get("llm")
        if isinstance(llm, dict) and "transcript" in llm:
            out["llm"] = {k: v for k, v in llm.items() if k != "transcript"}
        return out

    # ------------------------------------------------------------------------------------- errors
    @app.exception_handler(ApiError)
    async def _api_error(request: Request, exc: ApiError) -> Response:
        return reply({"detail": exc.detail}, exc.status, exc.headers)

    @app.exception_handler(StarletteHTTPException)
    async def _http_error(request: Request, exc: StarletteHTTPException) -> Response:
        detail = exc.detail if isinstance(exc.detail, str) else json.dumps(exc.detail)
        if exc.status_code == 404 and detail == "Not Found":
            detail = f"no endpoint {request.method} {request.url.path[:100]} (see /docs)"
        if exc.status_code == 405:
            detail = f"method {request.method} is not allowed on {request.url.path[:100]} (see /docs)"
        return reply({"detail": detail}, exc.status_code, dict(exc.headers or {}))

    @app.exception_handler(RequestValidationError)
    async def _validation_error(request: Request, exc: RequestValidationError) -> Response:
        errors = []
        parts = []
        status = 422
        for e in exc.errors():
            loc = ".".join(str(x) for x in e.get("loc", ()) if x != "body") or "body"
            msg = str(e.get("msg", "invalid"))
            if e.get("type") == "json_invalid":
                status = 400
                ctx = e.get("ctx") or {}
                msg = f"the request body is not valid JSON ({ctx.get('error', 'parse error')})"
                loc = "body"
            errors.append({"loc": loc, "msg": msg, "type": e.get("type")})
            parts.append(f"{loc}: {msg}")
        return reply({"detail": "; ".join(parts)[:2000], "errors": errors[:50]}, status)

    @app.exception_handler(StoreError)
    async def _store_error(request: Request, exc: StoreError) -> Response:
        log.error("store error on %s %s: %s", request.method, request.url.path, exc)
        return reply({"detail": f"the scene store is unavailable: {exc}"}, 503)

    @app.exception_handler(Exception)
    async def _unexpected(request: Request, exc: Exception) -> Response:
        log.exception("unexpected error on %s %s", request.method, request.url.path)
        return reply({"detail": "internal error (logged on the server)"}, 500)

    # ------------------------------------------------------------------------------------- endpoints
    @app.get("/health", tags=["meta"], summary="Liveness: status and version")
    def health() -> Response:
        try:
            st.revision("health-probe")  # one small read: is the store reachable?
        except StoreError as e:
            return reply({"status": "unavailable", "version": __version__, "store": st.kind, "detail": str(e)}, 503)
        return reply({"status": "ok", "version": __version__, "store": st.kind})

    @app.get("/tools", tags=["meta"], summary="The toolbox's JSON tool schemas (as `sort3d tools --schema`)",
             dependencies=guarded)
    def tools() -> Response:
        from ..toolbox.registry import all_tools

        return reply([s.openai_tool() for s in all_tools().values()])

    @app.get("/scenes", tags=["scenes"], summary="Every stored scene with its revision", dependencies=guarded)
    def list_scenes() -> Response:
        return reply({"scenes": [{"scene_id": s.scene_id, "revision": s.revision, "n_objects": s.n_objects}
                                 for s in st.list()]})

    @app.put("/scenes/{scene_id}", tags=["scenes"], summary="Create or replace a scene", dependencies=guarded)
    def put_scene(
        scene_id: str,
        doc: Annotated[dict[str, Any], Body(description="A native scene document (docs/formats.md).")],
        if_match: Annotated[str | None, Header(description="Only if the scene is at this revision.")] = None,
        if_none_match: Annotated[str | None, Header(description="'*': only if the scene does not exist.")] = None,
    ) -> Response:
        _check_scene_id(scene_id)
        sid = doc.get("scene_id")
        if sid is not None and str(sid) != scene_id:
            raise ApiError(422, f"the document's scene_id {str(sid)[:60]!r} differs from the path's {scene_id!r}")
        doc = {**doc, "scene_id": scene_id}
        validate_doc(doc, f"scene {scene_id}")
        expected = expected_of(if_match, scene_id)
        if if_none_match is not None:
            if if_none_match.strip() != "*":
                raise ApiError(400, "If-None-Match supports only '*' (create, never replace)")
            expected = 0
        existed = st.revision(scene_id) is not None  # only for the status code (201 created / 200 replaced)
        try:
            stored = st.put(scene_id, doc, expected=expected)
        except RevisionConflict as e:
            raise ApiError(409, str(e)) from None
        warm(stored)
        status = 201 if expected == 0 or not existed else 200
        return reply({"scene_id": scene_id, "n_objects": stored.n_objects, "revision": stored.revision},
                     status, etag(stored.revision))

    @app.get("/scenes/{scene_id}", tags=["scenes"], summary="A stored scene document and its revision",
             dependencies=guarded)
    def get_scene(scene_id: str) -> Response:
        _check_scene_id(scene_id)
        stored = st.get(scene_id)
        if stored is None:
            raise ApiError(404, f"no scene {scene_id!r}")
        return reply({"scene_id": scene_id, "revision": stored.revision, "n_objects": stored.n_objects,
                      "scene": stored.doc}, 200, etag(stored.revision))

    @app.delete("/scenes/{scene_id}", tags=["scenes"], summary="Delete a scene", dependencies=guarded)
    def delete_scene(scene_id: str, if_match: Annotated[str | None, Header()] = None) -> Response:
        _check_scene_id(scene_id)
        try:
            rev = st.delete(scene_id, expected=expected_of(if_match, scene_id))
        except SceneNotFound:
            raise ApiError(404, f"no scene {scene_id!r}") from None
        except RevisionConflict as e:
            raise ApiError(409, str(e)) from None
        cache.drop(scene_id)
        return reply({"scene_id": scene_id, "deleted": True, "revision": rev})

    @app.patch("/scenes/{scene_id}/objects", tags=["scenes"],
               summary="Upsert and delete objects: a new revision", dependencies=guarded)
    def patch_objects(scene_id: str, patch: ObjectPatch,
                      if_match: Annotated[str | None, Header()] = None) -> Response:
        _check_scene_id(scene_id)
        _strict_json(patch.upsert, "upsert")

        def edit(doc: dict[str, Any]) -> dict[str, Any]:
            try:
                new = apply_object_patch(doc, patch.upsert, patch.delete)
            except SceneFormatError as e:
                raise ApiError(422, str(e)) from None
            n = len(new.get("objects") or [])
            if n > cfg.max_objects:
                raise ApiError(413, f"the patched scene would have {n} objects; the limit is {cfg.max_objects}")
            return new

        old_rev = st.revision(scene_id)
        previous = cache.get((scene_id, old_rev)) if old_rev is not None else None
        try:
            stored = st.update(scene_id, edit, expected=expected_of(if_match, scene_id))
        except SceneNotFound:
            raise ApiError(404, f"no scene {scene_id!r} (PUT /scenes/{scene_id} first)") from None
        except RevisionConflict as e:
            raise ApiError(409, str(e)) from None
        warm(stored, previous)
        return reply({"scene_id": scene_id, "n_objects": stored.n_objects, "revision": stored.revision},
                     200, etag(stored.revision))

    @app.post("/scenes/{scene_id}/ground", tags=["grounding"],
              summary="Ground a sentence in a stored scene", dependencies=guarded)
    async def ground_stored(scene_id: str, req: GroundRequest) -> Response:
        _check_scene_id(scene_id)

        def work() -> Response:
            scene, rev = parsed_scene(scene_id)
            lazy, cap_error = scene_captioner(scene_id)
            out = run_ground(scene, req, scene_id, lazy)
            if cap_error:
                out["errors"].append(cap_error)
            out["revision"] = rev
            return reply(out)

        # an offline query on a cached scene is a few ms of CPU: answered on the event loop (no thread
        # hop, no GIL contention); parsing a new revision, captioning and LLM calls go to the threadpool
        rev = st.revision(scene_id)
        if ((req.engine or cfg.default_engine) == "offline" and rev is not None and cache.peek((scene_id, rev))
                and (captioners is None or not captioners.has_frames(scene_id))):
            return work()
        return await run_in_threadpool(work)

    @app.get("/scenes/{scene_id}/captions", tags=["scenes"],
             summary="The scene's frames and the captions made so far (sort3d serve --frames)", dependencies=guarded)
    def scene_captions(scene_id: str) -> Response:
        _check_scene_id(scene_id)
        if st.revision(scene_id) is None:
            raise ApiError(404, f"no scene {scene_id!r}")
        if captioners is None:
            raise ApiError(404, "this service has no frames folder (start it with sort3d serve --frames DIR)")
        return reply(captioners.report(scene_id))

    @app.post("/ground", tags=["grounding"], summary="Ground a sentence in the scene sent along (nothing stored)",
              dependencies=guarded)
    async def ground_stateless(req: StatelessGroundRequest) -> Response:
        def work() -> Response:
            validate_doc(req.scene, "scene")
            try:
                scene = scene_from_dict(req.scene, source="scene", estimate_free=True)
            except SceneFormatError as e:
                raise ApiError(422, str(e)) from None
            out = run_ground(scene, req, "(stateless)")
            out["revision"] = None
            return reply(out)

        return await run_in_threadpool(work)

    from .viewer import mount_viewer

    app.state.viewer = mount_viewer(app)
    return app


# ------------------------------------------------------------------------------------------- start-up
LOOPBACK_NAMES = ("localhost", "::1", "[::1]", "ip6-localhost")


def is_loopback(host: str) -> bool:
    """True for 127.0.0.0/8, ::1 and localhost."""
    import ipaddress

    h = host.strip()
    if h.lower() in LOOPBACK_NAMES:
        return True
    try:
        return ipaddress.ip_address(h.strip("[]")).is_loopback
    except ValueError:
        return False


class StartupError(Sort3DError):
    """``sort3d serve`` cannot start with these options (the message says why)."""


def resolve_token(host: str, token_env: str | None, insecure: bool,
                  environ: "Mapping[str, str] | None" = None) -> str | None:
    """The bearer token to require, from the variable named ``token_env``; refuses a non-loopback bind
    without one unless ``insecure``. Never includes the token's value in a message."""
    env = os.environ if environ is None else environ
    token = None
    if token_env:
        token = env.get(token_env, "")
        if not token.strip():
            raise StartupError(f"--token-env {token_env}: the environment variable {token_env} is not set or empty")
        token = token.strip()
        if len(token) < 8:
            raise StartupError(f"--token-env {token_env}: the token must have at least 8 characters")
    if token is None and not is_loopback(host) and not insecure:
        raise StartupError(
            f"binding {host} exposes the service beyond this machine: give a bearer token with --token-env NAME "
            "(the variable holds the token), or --insecure to run without one"
        )
    return token


SPEC_ENV = "SORT3D_SERVICE_SPEC"


def app_from_spec(spec: dict[str, Any], environ: "Mapping[str, str] | None" = None) -> "FastAPI":
    """Build store + config + app from the JSON-able start-up spec of ``sort3d serve`` (also used by
    every uvicorn worker process, which reads it from ``$SORT3D_SERVICE_SPEC``). The token is read from
    the environment variable named in the spec, never passed in it."""
    from .store import open_store

    env = os.environ if environ is None else environ
    token = resolve_token(spec.get("host", "127.0.0.1"), spec.get("token_env"), bool(spec.get("insecure")), env)
    llm_cfg = None
    if spec.get("llm_config") is not None or spec.get("llm_overrides"):
        from ..llm.config import load_config

        llm_cfg = load_config(spec.get("llm_config"), overrides=dict(spec.get("llm_overrides") or {}))
    cfg = ServiceConfig(
        max_body_bytes=int(spec.get("max_body_bytes", ServiceConfig.max_body_bytes)),
        max_utterance_chars=int(spec.get("max_utterance_chars", ServiceConfig.max_utterance_chars)),
        max_objects=int(spec.get("max_objects", ServiceConfig.max_objects)),
        default_engine=str(spec.get("engine", "offline")),
        cache_size=int(spec.get("cache_size", ServiceConfig.cache_size)),
        token=token,
        llm_config=llm_cfg,
        captions=dict(spec["captions"]) if spec.get("captions") else None,
    )
    store = open_store(spec.get("store"), spec.get("redis"))
    return create_app(cfg, store)


def app_from_env() -> "FastAPI":
    """uvicorn factory for ``--workers N``: the spec comes from ``$SORT3D_SERVICE_SPEC``."""
    text = os.environ.get(SPEC_ENV)
    if not text:
        raise StartupError(f"{SPEC_ENV} is not set (start the service with `sort3d serve`)")
    return app_from_spec(json.loads(text))
