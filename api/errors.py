"""Every error answer of the API: status codes of the typed errors, and the one renderer of `{"error", "detail"}`."""

from __future__ import annotations

import json
from collections.abc import Mapping

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.responses import Response
from starlette.routing import Match

from semantic_twin import errors as E
from semantic_twin.errors import DuplicateHomeError

# Most specific first; the first isinstance match wins.
STATUS: list[tuple[type[BaseException], int]] = [
    (E.UnknownHomeError, 404),
    (E.UnknownObjectError, 404),
    (E.DuplicateObjectError, 409),
    (DuplicateHomeError, 409),
    (E.QueryTimeoutError, 503),
    (E.StoreError, 503),
    (E.InvalidQueryError, 400),
    (E.UnsafeInputError, 400),
    (E.TwinError, 422),
]
_FRAMEWORK_NAMES = {400: "BadRequest", 401: "Unauthorized", 403: "Forbidden", 404: "NotFound",
                    405: "MethodNotAllowed", 406: "NotAcceptable", 408: "RequestTimeout", 413: "PayloadTooLarge",
                    415: "UnsupportedMediaType", 422: "RequestValidationError", 429: "TooManyRequests",
                    503: "ServiceUnavailable"}


class ApiError(Exception):
    """An HTTP-level refusal raised by the API layer itself: status, error name, detail, extra headers."""

    def __init__(self, status: int, error: str, detail: str, headers: Mapping[str, str] | None = None) -> None:
        super().__init__(detail)
        self.status, self.error, self.detail = status, error, detail
        self.headers = dict(headers or {})


def status_of(exc: BaseException) -> int:
    for cls, code in STATUS:
        if isinstance(exc, cls):
            return code
    return 500


def error_body(error: str, detail: str) -> dict[str, str]:
    """The body of every 4xx/5xx answer: the error's type name (the client maps it back) and a message."""
    return {"error": error, "detail": detail}


def error_bytes(error: str, detail: str, **extra: object) -> bytes:
    """`error_body` (plus `extra` fields) as JSON bytes, for senders below the framework (ASGI middleware)."""
    return json.dumps({**error_body(error, detail), **extra}, separators=(",", ":"), default=str).encode()


def error_response(status: int, error: str, detail: str, headers: Mapping[str, str] | None = None,
                   **extra: object) -> Response:
    """The one renderer of an error answer (a 503 always carries Retry-After, a 401 WWW-Authenticate)."""
    h = dict(headers or {})
    if status == 503:
        h.setdefault("Retry-After", "1")
    if status == 401:
        h.setdefault("WWW-Authenticate", 'Bearer realm="semantic-twin"')
    return Response(error_bytes(error, detail, **extra), status_code=status, headers=h,
                    media_type="application/json")


def exception_response(exc: BaseException) -> Response:
    """The answer to a typed error (`TwinError`) or an `ApiError`."""
    if isinstance(exc, ApiError):
        return error_response(exc.status, exc.error, exc.detail, exc.headers)
    return error_response(status_of(exc), type(exc).__name__, str(exc))


_METHODS = ("GET", "HEAD", "POST", "PUT", "PATCH", "DELETE", "OPTIONS")


def _allowed_methods(request: Request) -> list[str]:
    """Every method some route of the app takes at this path (Starlette's 405 names only the first route's)."""
    routes = request.app.router.routes
    return [m for m in _METHODS
            if any(r.matches({**request.scope, "method": m})[0] == Match.FULL for r in routes)]


def install_error_handlers(app: FastAPI) -> None:
    """Render typed errors, API refusals, validation errors and the framework's own 4xx alike."""
    from semantic_twin.errors import TwinError

    async def typed(_: Request, exc: Exception) -> Response:
        return exception_response(exc)

    app.add_exception_handler(TwinError, typed)
    app.add_exception_handler(ApiError, typed)

    async def unexpected(_: Request, exc: Exception) -> Response:
        # A bug, not an input: the traceback goes to the log (Starlette re-raises), the client gets the body.
        return error_response(500, "InternalError", "unexpected server error; see the server log")

    app.add_exception_handler(Exception, unexpected)

    @app.exception_handler(RequestValidationError)
    async def validation_error(_: Request, exc: RequestValidationError) -> Response:
        errors = []
        for e in exc.errors():
            e = {k: v for k, v in e.items() if k in ("type", "loc", "msg")}
            errors.append(json.loads(json.dumps(e, default=str)))
        msg = "; ".join(f"{'.'.join(str(p) for p in e.get('loc', ()))}: {e.get('msg')}" for e in errors)
        return error_response(422, "RequestValidationError", msg or "invalid request", errors=errors)

    @app.exception_handler(StarletteHTTPException)
    async def framework_error(request: Request, exc: StarletteHTTPException) -> Response:
        headers = dict(exc.headers or {})
        detail = exc.detail if isinstance(exc.detail, str) else json.dumps(exc.detail, default=str)
        if exc.status_code == 405:
            allowed = _allowed_methods(request)
            headers["Allow"] = ", ".join(allowed)
            detail = f"{request.method} is not allowed here; allowed: {', '.join(allowed)}"
        elif exc.status_code == 404:
            detail = f"no endpoint at {request.url.path}"
        return error_response(exc.status_code, _FRAMEWORK_NAMES.get(exc.status_code, "HTTPError"), detail, headers)


_DESCRIPTIONS = {400: "malformed or refused input", 401: "missing or wrong bearer token",
                 403: "the token lacks the right", 404: "unknown home, object or endpoint",
                 405: "method not allowed (see Allow)", 406: "no acceptable result type", 408: "body read timed out",
                 409: "conflict", 413: "body too large", 415: "wrong Content-Type", 421: "Host not a name of this server",
                 422: "invalid input", 429: "too many anonymous requests (see Retry-After)",
                 503: "time limit, busy or store down (see Retry-After)"}


ERROR_SCHEMA = "ErrorOut"  # the OpenAPI component every error answer refers to (docs_ui declares it)


def error_responses(*codes: int) -> dict[int | str, dict[str, object]]:
    """OpenAPI `responses` entries for error codes, each referring to the `{"error", "detail"}` schema."""
    # A reference rather than `"model": ErrorOut`: FastAPI builds a pydantic adapter for every route and code
    # given a model (some 500 at start-up, most of create_app's time), all for the same schema.
    return {code: {"description": _DESCRIPTIONS.get(code, "error"),
                   "content": {"application/json": {"schema": {"$ref": f"#/components/schemas/{ERROR_SCHEMA}"}}}}
            for code in codes}


__all__ = ["ERROR_SCHEMA", "ApiError", "STATUS", "error_body", "error_bytes", "error_response", "error_responses",
           "exception_response", "install_error_handlers", "status_of"]
