"""What stops a web page, a rebinding DNS name or a huge body from driving the lab server.

The default bind is loopback without login, so any page the experimenter's browser opens could
otherwise POST to ``http://127.0.0.1:8000`` (clear faults, start a trial: torque on a person).
Three ASGI layers, outermost first:

* :class:`HostGuard` (Starlette's ``TrustedHostMiddleware``, answering JSON): only the Host
  names of :func:`allowed_hosts`. A DNS-rebinding page reaches us under its own name, so it is
  refused before anything else runs.
* :class:`RequestGuard`:

  - a state-changing request (POST, PUT, PATCH, DELETE) and every WebSocket upgrade must carry
    an ``Origin`` equal to this server's own (scheme, Host) or to ``--public-url``. Browsers
    always send ``Origin`` on these, so a cross-site form POST or ``fetch`` is refused with
    403. A request *without* ``Origin`` is allowed only if it carries an ``Authorization``
    header: that is a non-browser client (curl, scripts, tests), since a page cannot add that
    header to a cross-site request without a CORS preflight, which this server never grants.
    Without login on loopback, scripts therefore send ``Origin: http://127.0.0.1:8000`` (or
    the secret in the header);
  - a request body must be JSON (``application/json``): anything else is 415, so HTML forms
    (``text/plain``, ``multipart/form-data``, urlencoded) are refused even same-origin;
  - a body larger than ``max_body_bytes`` is 413: a ``Content-Length`` over the limit at once,
    a chunked body as soon as the bytes read pass it; the rest is never read;
  - every response gets the security headers of :func:`security_headers` (CSP without
    ``unsafe-inline``, ``frame-ancestors 'none'``, ``nosniff``, ``no-referrer``).

* :class:`RedactSecrets`: a logging filter that blanks ``token=``, ``ticket=``, ``key=`` and
  bearer tokens in uvicorn's access and error logs.
"""

from __future__ import annotations

import logging
import re
import socket
from collections.abc import Iterable
from urllib.parse import urlsplit

from starlette._utils import parse_host_header
from starlette.datastructures import Headers
from starlette.middleware.trustedhost import TrustedHostMiddleware
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from backend.api.errors import error_response
from backend.settings import Settings, is_loopback

STATE_CHANGING = frozenset({"POST", "PUT", "PATCH", "DELETE"})
LOOPBACK_NAMES = ("localhost", "127.0.0.1", "[::1]")
JSON_TYPE = "application/json"

#: The content security policy of every page: scripts, styles and connections from this origin
#: only (the built frontend has no inline script or style), never framed.
PAGE_CSP = (
    "default-src 'self'; script-src 'self'; style-src 'self'; img-src 'self' data:; "
    "connect-src 'self'; font-src 'self'; object-src 'none'; base-uri 'none'; "
    "form-action 'self'; frame-ancestors 'none'"
)
#: /docs (Swagger UI, served from the pinned package): its widgets set inline styles.
DOCS_CSP = PAGE_CSP.replace("style-src 'self'", "style-src 'self' 'unsafe-inline'")


def security_headers(path: str) -> list[tuple[bytes, bytes]]:
    """The headers added to every response for ``path``."""
    csp = DOCS_CSP if path == "/docs" or path.startswith("/docs/") else PAGE_CSP
    return [
        (b"content-security-policy", csp.encode()),
        (b"x-content-type-options", b"nosniff"),
        (b"x-frame-options", b"DENY"),
        (b"referrer-policy", b"no-referrer"),
        (b"cross-origin-opener-policy", b"same-origin"),
    ]


def _host_name(url: str) -> str | None:
    parts = urlsplit(url)
    if not parts.hostname:
        return None
    return f"[{parts.hostname}]" if ":" in parts.hostname else parts.hostname


def _machine_names() -> set[str]:
    names: set[str] = set()
    try:
        hostname = socket.gethostname()
        names |= {hostname, hostname + ".local", socket.getfqdn()}
        for info in socket.getaddrinfo(hostname, None):
            address = str(info[4][0])
            names.add(f"[{address}]" if ":" in address else address)
    except OSError:
        pass
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        probe.connect(("192.0.2.1", 9))  # TEST-NET-1: a routing lookup, no packet is sent
        names.add(str(probe.getsockname()[0]))
    except OSError:
        pass
    finally:
        probe.close()
    return {name.lower() for name in names if name}


def allowed_hosts(settings: Settings) -> list[str]:
    """Host names (no port) the server answers to.

    Loopback bind: ``localhost``, ``127.0.0.1``, ``[::1]``. A specific address: that address
    and this machine's names. A wildcard bind (``0.0.0.0``, ``::``): the loopback names, this
    machine's names and addresses. Always: the host of ``--public-url`` and
    ``allowed_hosts`` from the settings.
    """
    host = settings.host.lower()
    hosts: set[str] = set(LOOPBACK_NAMES)
    if not is_loopback(host):
        hosts.add(f"[{host}]" if ":" in host else host)
        hosts |= _machine_names()
    if settings.public_url and (name := _host_name(settings.public_url)):
        hosts.add(name.lower())
    hosts |= {h.lower() for h in settings.allowed_hosts}
    hosts -= {"[::]", "0.0.0.0"}
    return sorted(hosts)


class HostGuard(TrustedHostMiddleware):
    """``TrustedHostMiddleware`` whose refusal is the API's JSON error (400)."""

    def __init__(self, app: ASGIApp, allowed_hosts: Iterable[str]) -> None:
        super().__init__(app, allowed_hosts=list(allowed_hosts), www_redirect=False)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        parsed = parse_host_header(Headers(scope=scope).get("host"))
        host = parsed.host.lower() if parsed is not None else None
        if host is not None and any(
            host == p or (p.startswith("*.") and host.endswith(p[1:])) for p in self.allowed_hosts
        ):
            await self.app(scope, receive, send)
            return
        response = error_response(
            400,
            "invalid_host",
            f"this server does not answer to the Host {str(host)[:100]!r} (DNS rebinding guard)",
            "Host one of: " + ", ".join(self.allowed_hosts) + " (add names with --allowed-host "
            "or --public-url)",
        )
        await response(scope, receive, send)


class RequestGuard:
    """Same-origin check, JSON-only bodies, the body limit and the security headers."""

    def __init__(self, app: ASGIApp, public_url: str | None, max_body_bytes: int) -> None:
        self.app = app
        self.max_body_bytes = max_body_bytes
        self.public_origin = _origin_of(public_url) if public_url else None

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] == "websocket":
            refusal = self._origin_refusal(scope)
            if refusal is not None:
                await error_response(403, "cross_origin", refusal, self._accepted(scope))(
                    scope, receive, send
                )
                return
            await self.app(scope, receive, send)
            return
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        send = self._with_headers(scope, send)
        headers = Headers(scope=scope)
        if scope["method"] in STATE_CHANGING:
            refusal = self._origin_refusal(scope)
            if refusal is not None:
                await error_response(403, "cross_origin", refusal, self._accepted(scope))(
                    scope, receive, send
                )
                return
        length_text = headers.get("content-length")
        try:
            length = int(length_text) if length_text is not None else None
        except ValueError:
            length = -1
        if length is not None and length < 0:
            await error_response(
                400, "invalid_request", "Content-Length is not a number of bytes",
                "Content-Length: a non-negative integer",
            )(scope, receive, send)  # fmt: skip
            return
        has_body = (length or 0) > 0 or "transfer-encoding" in headers
        if has_body and not _is_json(headers.get("content-type")):
            await error_response(
                415,
                "unsupported_media_type",
                f"the body is {headers.get('content-type') or 'untyped'}; this API reads JSON",
                f"Content-Type: {JSON_TYPE}",
            )(scope, receive, send)
            return
        if length is not None and length > self.max_body_bytes:
            await self._too_large(scope, receive, send)
            return
        body = bytearray()
        more = True
        while more:
            message = await receive()
            if message["type"] != "http.request":  # the client went away
                return
            body += message.get("body", b"")
            more = bool(message.get("more_body", False))
            if len(body) > self.max_body_bytes:
                await self._too_large(scope, receive, send)
                return
        await self.app(scope, _replay(bytes(body), receive), send)

    async def _too_large(self, scope: Scope, receive: Receive, send: Send) -> None:
        await error_response(
            413,
            "body_too_large",
            f"the request body is larger than {self.max_body_bytes} bytes",
            f"a JSON body of at most {self.max_body_bytes} bytes (setting max_body_bytes)",
        )(scope, receive, send)

    def _own_origins(self, scope: Scope) -> set[str]:
        host = Headers(scope=scope).get("host", "").lower()
        scheme = {"ws": "http", "wss": "https"}.get(scope["scheme"], scope["scheme"])
        origins = {f"{scheme}://{host}"}
        if self.public_origin:
            origins.add(self.public_origin)
        return origins

    def _accepted(self, scope: Scope) -> str:
        return (
            "Origin: " + " or ".join(sorted(self._own_origins(scope)))
            + "; or, from a non-browser client, no Origin and an Authorization header"
        )  # fmt: skip

    def _origin_refusal(self, scope: Scope) -> str | None:
        headers = Headers(scope=scope)
        origin = headers.get("origin")
        if origin is None:
            if "authorization" in headers:
                return None
            return (
                "cross-site request guard: a request that changes state must carry this "
                "server's Origin (browsers send it) or an Authorization header"
            )
        if origin.lower().rstrip("/") in self._own_origins(scope):
            return None
        return f"cross-site request guard: Origin {origin[:100]!r} is not this server"

    def _with_headers(self, scope: Scope, send: Send) -> Send:
        extra = security_headers(scope["path"])

        async def sending(message: Message) -> None:
            if message["type"] == "http.response.start":
                names = {name.lower() for name, _ in message.get("headers", [])}
                added = [(k, v) for k, v in extra if k not in names]
                message = {**message, "headers": [*message.get("headers", []), *added]}
            await send(message)

        return sending


def _origin_of(url: str) -> str:
    parts = urlsplit(url)
    return f"{parts.scheme}://{parts.netloc}".lower()


def _is_json(content_type: str | None) -> bool:
    if not content_type:
        return False
    kind = content_type.split(";", 1)[0].strip().lower()
    return kind == JSON_TYPE or (kind.startswith("application/") and kind.endswith("+json"))


def _replay(body: bytes, receive: Receive) -> Receive:
    sent = False

    async def replay() -> Message:
        nonlocal sent
        if not sent:
            sent = True
            return {"type": "http.request", "body": body, "more_body": False}
        return await receive()

    return replay


_SECRET_IN_TEXT = re.compile(
    r"(?i)((?:[?&#;]|\b)(?:token|ticket|key|secret)=)[^&\s\"']+|(bearer\s+)[A-Za-z0-9._~+/=-]+"
)


def redact(text: str) -> str:
    """``text`` with the values of ``token=``, ``ticket=``, ``key=`` and bearer tokens blanked."""
    return _SECRET_IN_TEXT.sub(
        lambda m: (m.group(1) or m.group(2)) + "[redacted]", text
    )


class RedactSecrets(logging.Filter):
    """Blanks tokens, tickets and secrets in a log record's message and arguments."""

    def filter(self, record: logging.LogRecord) -> bool:
        if isinstance(record.msg, str):
            record.msg = redact(record.msg)
        if isinstance(record.args, tuple):
            record.args = tuple(redact(a) if isinstance(a, str) else a for a in record.args)
        elif isinstance(record.args, dict):
            record.args = {
                k: redact(v) if isinstance(v, str) else v for k, v in record.args.items()
            }
        return True


def install_log_redaction(names: Iterable[str] = ("uvicorn.access", "uvicorn.error")) -> None:
    """Add :class:`RedactSecrets` to the named loggers (once each)."""
    for name in names:
        logger = logging.getLogger(name)
        if not any(isinstance(f, RedactSecrets) for f in logger.filters):
            logger.addFilter(RedactSecrets())
