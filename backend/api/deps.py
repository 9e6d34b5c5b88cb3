"""FastAPI dependencies as ``Annotated`` aliases: settings, the lab runtime, the caller's role.

Everything hangs off ``app.state`` set by :func:`backend.api.app.create_app`; nothing is
created at import time.
"""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, Request, WebSocket
from starlette.requests import HTTPConnection

from backend.api.auth import AuthError, Forbidden, Principal, Role, TokenRegistry
from backend.api.pairing import PairingBook
from backend.api.runtime import LabRuntime
from backend.api.telemetry import TelemetryHub
from backend.api.tickets import TicketBook
from backend.settings import Settings
from backend.store.service import SessionService


def token_of(connection: HTTPConnection) -> str | None:
    """The bearer token of a request or WebSocket, from its ``Authorization`` header only.

    A ``?token=`` in the URL is ignored (secrets in URLs leak into logs and histories).
    """
    header = connection.headers.get("authorization", "")
    if header.lower().startswith("bearer "):
        return header[7:].strip() or None
    return None


def resolve_caller(connection: HTTPConnection, allow_ticket: bool = False) -> Principal:
    """The caller: its ``Authorization`` header, else (where allowed) its ``?ticket=``.

    A ticket of a participant or observer token works only while that token does.
    """
    tokens: TokenRegistry = connection.app.state.tokens
    token = token_of(connection)
    ticket = connection.query_params.get("ticket")
    if token is None and ticket and allow_ticket:
        book: TicketBook = connection.app.state.tickets
        principal = book.redeem(ticket, connection.url.path)
        if principal.token_id is not None and not tokens.is_active(principal.token_id):
            raise AuthError("the token this ticket was issued for was revoked or expired")
        return principal
    try:
        return tokens.resolve(token)
    except AuthError as error:
        if token is None and "token" in connection.query_params:
            raise AuthError(
                f"{error}; ?token= in a URL is not accepted: send the Authorization header, or "
                "for a link or WebSocket get a single-use ?ticket= from POST /api/tickets"
            ) from None
        if token is None and ticket:
            raise AuthError(
                f"{error}; a ?ticket= opens only GET downloads and /api/live"
            ) from None
        raise


def get_settings(request: Request) -> Settings:
    settings: Settings = request.app.state.settings
    return settings


def get_runtime(request: Request) -> LabRuntime:
    runtime: LabRuntime = request.app.state.runtime
    return runtime


def get_service(request: Request) -> SessionService:
    return get_runtime(request).service


def get_tokens(request: Request) -> TokenRegistry:
    tokens: TokenRegistry = request.app.state.tokens
    return tokens


def get_pairing(request: Request) -> PairingBook:
    pairing: PairingBook = request.app.state.pairing
    return pairing


def get_hub(websocket: WebSocket) -> TelemetryHub:
    hub: TelemetryHub = websocket.app.state.hub
    return hub


def get_tickets(request: Request) -> TicketBook:
    tickets: TicketBook = request.app.state.tickets
    return tickets


def get_principal(request: Request) -> Principal:
    return resolve_caller(request)


def get_download_principal(request: Request) -> Principal:
    """For GET downloads opened by links: the header, or a single-use ``?ticket=``."""
    return resolve_caller(request, allow_ticket=request.method in ("GET", "HEAD"))


def _require(principal: Principal, *roles: Role) -> Principal:
    if principal.role not in roles:
        allowed = " or ".join(r.value for r in roles)
        raise Forbidden(f"a {principal.role.value} may not do this; it needs the {allowed} role")
    return principal


def require_experimenter(
    principal: Annotated[Principal, Depends(get_principal)],
) -> Principal:
    return _require(principal, Role.EXPERIMENTER)


def require_experimenter_download(
    principal: Annotated[Principal, Depends(get_download_principal)],
) -> Principal:
    return _require(principal, Role.EXPERIMENTER)


def require_viewer(principal: Annotated[Principal, Depends(get_principal)]) -> Principal:
    return _require(principal, Role.EXPERIMENTER, Role.OBSERVER)


def require_participant(principal: Annotated[Principal, Depends(get_principal)]) -> Principal:
    return _require(principal, Role.PARTICIPANT)


SettingsDep = Annotated[Settings, Depends(get_settings)]
RuntimeDep = Annotated[LabRuntime, Depends(get_runtime)]
ServiceDep = Annotated[SessionService, Depends(get_service)]
TokensDep = Annotated[TokenRegistry, Depends(get_tokens)]
PairingDep = Annotated[PairingBook, Depends(get_pairing)]
CallerDep = Annotated[Principal, Depends(get_principal)]
ExperimenterDep = Annotated[Principal, Depends(require_experimenter)]
DownloadDep = Annotated[Principal, Depends(require_experimenter_download)]
TicketsDep = Annotated[TicketBook, Depends(get_tickets)]
ViewerDep = Annotated[Principal, Depends(require_viewer)]
ParticipantDep = Annotated[Principal, Depends(require_participant)]
