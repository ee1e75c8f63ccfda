"""The FastAPI app of ``progport serve``: ``make_app(policy, limits)``.

Every answer is JSON. ``POST /act``: 200 with the record ``progport act`` prints (``act_outcome``: acted,
or ``"ok": false`` with its ``reason``/``error`` when it did not act: a decision, not a failure of the
request); 400 ``{"error": "one line"}`` for bad input (a missing field, bad base64, a wrong image size,
non-finite heights, an over-long instruction) or a goal no action module carries out (``act``'s exit 2);
413 for a body over ``limits.max_body_mb``; 500 ``{"error": "internal error: ..."}`` only for a bug.
``POST /parse``: 200 with ``progport parse --json``'s record.
``GET /health``: the loaded backends and the version.

The policy is not thread-safe (the parse cache, torch modules), so calls into it are serialised by
one lock; decoding a request's files runs outside it, in the server's worker threads.
"""

from __future__ import annotations

import json
import threading
from collections.abc import Awaitable, Callable, MutableMapping
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import Response
from starlette.exceptions import HTTPException

from progport import __version__
from progport.errors import ConfigError, ProgportError
from progport.io import jsonfile
from progport.pipeline.api import Policy, checked_min_confidence
from progport.pipeline.outcome import act_outcome
from progport.pipeline.serve.decode import checked_instruction, observation_of
from progport.pipeline.serve.limits import ServeLimits
from progport.pipeline.serve.schema import ActRequest, ParseRequest

Scope = MutableMapping[str, Any]
Message = MutableMapping[str, Any]
Receive = Callable[[], Awaitable[Message]]
Send = Callable[[Message], Awaitable[None]]
ASGIApp = Callable[[Scope, Receive, Send], Awaitable[None]]


def json_response(record: Any, status: int = 200) -> Response:
    """``record`` as the JSON line the CLI prints (``jsonfile.dumps``: no NaN, one line)."""
    return Response(content=jsonfile.dumps(record), status_code=status, media_type="application/json")


def error_response(status: int, message: str) -> Response:
    """``{"error": "one line"}`` with ``status``."""
    return json_response({"error": " ".join(str(message).split())}, status)


class BodyTooLarge(HTTPException):
    """A body over the limit (413), raised as soon as the bytes received pass it."""


class BodyLimit:
    """ASGI middleware: 413 for a body over ``limit`` bytes, from its Content-Length before anything is
    read, or while a streamed (chunked) body is received."""

    def __init__(self, app: ASGIApp, limit: int) -> None:
        self.app, self.limit = app, limit

    def message(self) -> str:
        return f"the request body is over the server's limit of {self.limit} bytes (--max-body-mb)"

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        for name, value in scope.get("headers", ()):
            if name == b"content-length" and value.isdigit() and int(value) > self.limit:
                await error_response(413, self.message())(scope, receive, send)
                return
        received = 0

        async def limited() -> Message:
            nonlocal received
            message = await receive()
            if message["type"] == "http.request":
                received += len(message.get("body", b""))
                if received > self.limit:
                    raise BodyTooLarge(413, self.message())
            return message

        await self.app(scope, limited, send)


def validation_message(err: RequestValidationError) -> str:
    """The first problem of a refused body as one line: ``rgb: Field required``."""
    errors = list(err.errors())
    if not errors:
        return "the request body is not valid"
    first = errors[0]
    if first.get("type") == "json_invalid":
        return f"the request body is not valid JSON ({first.get('ctx', {}).get('error', first.get('msg'))})"
    where = ".".join(str(part) for part in first.get("loc", ())[1:]) or "the request body"
    more = f" (and {len(errors) - 1} more)" if len(errors) > 1 else ""
    return f"{where}: {first.get('msg', 'invalid')}{more}"


def make_app(policy: Policy, limits: ServeLimits, min_confidence: float | None = None) -> FastAPI:
    """The service on ``policy`` (loaded once, calls serialised by a lock); ``min_confidence``: the
    threshold of requests that give none (None: the grounding's calibrated default)."""
    app = FastAPI(title="progport", version=__version__, docs_url=None, redoc_url=None)
    lock = threading.Lock()
    default = None if min_confidence is None else checked_min_confidence(min_confidence)

    @app.exception_handler(ProgportError)
    async def _bad_input(request: Request, err: ProgportError) -> Response:
        return error_response(400, str(err))

    @app.exception_handler(RequestValidationError)
    async def _bad_body(request: Request, err: RequestValidationError) -> Response:
        return error_response(400, validation_message(err))

    @app.exception_handler(HTTPException)
    async def _http(request: Request, err: HTTPException) -> Response:
        return error_response(err.status_code, str(err.detail))

    @app.exception_handler(Exception)
    async def _bug(request: Request, err: Exception) -> Response:  # the traceback goes to stderr too
        return error_response(500, f"internal error: {type(err).__name__}: {err}")

    @app.get("/health")
    def health() -> Response:
        return json_response({
            "ok": True,
            "grounding": policy.grounding,
            "action": policy.action,
            "version": __version__,
            "min_confidence": policy.default_min_confidence if default is None else default,
        })  # fmt: skip

    @app.post("/parse")
    def parse(body: ParseRequest) -> Response:
        instruction = checked_instruction(body.instruction)
        with lock:
            result = policy.parse(instruction)
        if result is None:
            raise ConfigError(f"action {policy.action!r} reads the instruction itself: it parses nothing")
        line = json.dumps(result.to_json(explain=False), ensure_ascii=False)  # as `progport parse --json`
        return Response(content=line.encode("utf-8"), media_type="application/json")

    @app.post("/act")
    def act(body: ActRequest) -> Response:
        obs = observation_of(body)  # outside the lock: requests decode in parallel
        threshold = default if body.min_confidence is None else checked_min_confidence(body.min_confidence)
        with lock:
            outcome = act_outcome(policy, obs, None, threshold)
        return json_response(outcome.record)

    app.add_middleware(BodyLimit, limit=limits.max_body_bytes)
    return app
