"""Every error as JSON ``{"error", "detail", "accepted"}`` with the right status code.

Study errors map to 404/409/422, auth to 401/403, rate limits to 429 with ``Retry-After``,
validation errors to 422 listing each bad field and what it accepts, a body that is not JSON
to 400. ``accepted`` is always filled: the exception's own ``accepted`` if it has one, else
what its kind accepts (:data:`ACCEPTED`). Anything unexpected is logged and answered with a
JSON 500, so the client never gets an HTML page.
"""

from __future__ import annotations

import logging
import re

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException

from backend.api.auth import AuthError, Forbidden
from backend.api.pairing import PairingRejected, RateLimited
from backend.api.routes.report import ReportFailed
from backend.api.runtime import DeviceRefused
from backend.api.tickets import ACCEPTED_PATHS, TicketRefused
from backend.control.controller import ControllerError
from backend.study.errors import (
    DesignError,
    IdempotencyConflict,
    InvalidInput,
    InvalidTransition,
    NotFound,
    RatingRejected,
    StudyError,
)

log = logging.getLogger(__name__)

#: The statuses each error kind is answered with (also listed in the OpenAPI schema).
STATUS: dict[type[Exception], tuple[int, str]] = {
    NotFound: (404, "not_found"),
    InvalidTransition: (409, "invalid_transition"),
    IdempotencyConflict: (409, "idempotency_conflict"),
    InvalidInput: (422, "invalid_request"),
    RatingRejected: (422, "rating_rejected"),
    DesignError: (422, "design_error"),
    DeviceRefused: (409, "device_refused"),
    ControllerError: (409, "device_refused"),
    AuthError: (401, "unauthorized"),
    PairingRejected: (401, "pairing_rejected"),
    Forbidden: (403, "forbidden"),
    RateLimited: (429, "rate_limited"),
    ReportFailed: (409, "report_failed"),
}

#: What each error kind accepts, when the exception does not say it more precisely.
ACCEPTED: dict[str, str] = {
    "not_found": "an id listed by GET /api/sessions (with its trials) or a name listed by "
    "GET /api/experiments",
    "invalid_transition": "an action the session's current phase allows (docs/api.md)",
    "idempotency_conflict": "a fresh idempotency_key for a new rating; the same key only to "
    "re-send the same rating",
    "rating_rejected": "a rating on the experiment's scale (1.00 to 3.00 in steps of 0.05)",
    "design_error": "an experiment file as docs/experiments.md describes it",
    "device_refused": "a device with the e-stop released and no faults (POST "
    "/api/device/estop/clear, /api/device/faults/clear)",
    "unauthorized": "Authorization: Bearer <the experimenter secret, a participant token from "
    "POST /api/pair, or an observer token>; ?ticket= from POST /api/tickets on downloads",
    "pairing_rejected": "the current pairing code shown on the console (6 characters)",
    "forbidden": "a caller with the role this needs (docs/api.md, Roles)",
    "rate_limited": "the same request after Retry-After seconds",
    "report_failed": "a data folder with rated trials, between trials",
    "ticket_refused": ACCEPTED_PATHS,
    "http_error": "a path and method listed in /openapi.json",
    "internal_error": "the same request again; the server log says what failed",
}


def error_response(
    status: int, kind: str, detail: str, accepted: str | None = None
) -> JSONResponse:
    accepted = accepted or ACCEPTED.get(kind) or "see the OpenAPI schema at /openapi.json"
    headers: dict[str, str] = {}
    if status == 401:
        headers["WWW-Authenticate"] = "Bearer"
    return JSONResponse(
        {"error": kind, "detail": detail, "accepted": accepted}, status_code=status, headers=headers
    )


def _known(request: Request, error: Exception) -> JSONResponse:
    if isinstance(error, TicketRefused):
        return error_response(error.status, "ticket_refused", str(error))
    for kind, (status, name) in STATUS.items():
        if isinstance(error, kind):
            accepted = getattr(error, "accepted", None)
            if isinstance(error, InvalidInput):
                accepted = f"{error.field}: {error.accepted}"
            response = error_response(
                status, name, str(error), accepted if isinstance(accepted, str) else None
            )
            if isinstance(error, RateLimited):
                response.headers["Retry-After"] = str(max(1, round(error.retry_after_s)))
            return response
    return _unexpected(request, error)


def _validation(request: Request, error: Exception) -> JSONResponse:
    assert isinstance(error, RequestValidationError)
    problems = []
    accepted = []
    invalid_json = [e for e in error.errors() if e.get("type") == "json_invalid"]
    if invalid_json:
        ctx = invalid_json[0].get("ctx") or {}
        where = invalid_json[0].get("loc", ("body", 0))[-1]
        return error_response(
            400,
            "invalid_json",
            f"the body is not valid JSON: {ctx.get('error', 'decode error')} at character "
            f"{where}",
            "a UTF-8 JSON object as the route's schema in /openapi.json describes",
        )
    for item in error.errors():
        where = ".".join(str(part) for part in item.get("loc", ()))
        problems.append(f"{where}: {item.get('msg', 'invalid')}")
        ctx = item.get("ctx")
        if ctx:
            accepted.append(f"{where}: {', '.join(f'{k}={v}' for k, v in ctx.items())}")
    return error_response(
        422,
        "invalid_request",
        "; ".join(problems) or "the request is not valid",
        "; ".join(accepted) or "see the OpenAPI schema at /openapi.json",
    )


def _http(request: Request, error: Exception) -> JSONResponse:
    assert isinstance(error, StarletteHTTPException)
    accepted = None
    headers = dict(error.headers or {})
    if error.status_code == 405:
        # Starlette names only the first matching route's methods; list every route's.
        headers["Allow"] = accepted = ", ".join(_allowed_methods(request))
    response = error_response(error.status_code, "http_error", str(error.detail), accepted)
    for key, value in headers.items():
        response.headers[key] = value
    return response


def _allowed_methods(request: Request) -> list[str]:
    """The methods the OpenAPI schema documents for this path (what a client may use)."""
    paths: dict[str, dict[str, object]] = request.app.openapi().get("paths", {})
    methods: set[str] = set()
    for template, operations in paths.items():
        pattern = re.sub(r"\\\{[^/]+?\\\}", "[^/]+", re.escape(template))
        if re.fullmatch(pattern, request.url.path):
            methods |= {m.upper() for m in operations if m in _HTTP_METHODS}
    return sorted(methods)


_HTTP_METHODS = {"get", "put", "post", "delete", "options", "head", "patch", "trace"}


def _unexpected(request: Request, error: Exception) -> JSONResponse:
    log.exception("unexpected error on %s %s", request.method, request.url.path, exc_info=error)
    return error_response(500, "internal_error", f"unexpected {type(error).__name__}")


def install(app: FastAPI) -> None:
    for kind in (StudyError, DeviceRefused, ControllerError, AuthError, PairingRejected,
                 Forbidden, RateLimited, ReportFailed, TicketRefused):
        app.add_exception_handler(kind, _known)
    app.add_exception_handler(RequestValidationError, _validation)
    app.add_exception_handler(StarletteHTTPException, _http)
    app.add_exception_handler(Exception, _unexpected)
