"""FastAPI dependencies as ``Annotated`` aliases: settings, the lab runtime, the caller's role.

Everything hangs off ``app.state`` set by :func:`backend.api.app.create_app`; nothing is
created at import time.
"""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, Request, WebSocket
from starlette.requests import HTTPConnection

from backend.api.auth import Forbidden, Principal, Role, TokenRegistry
from backend.api.pairing import PairingBook
from backend.api.runtime import LabRuntime
from backend.api.telemetry import TelemetryHub
from backend.settings import Settings
from backend.store.service import SessionService


def token_of(connection: HTTPConnection) -> str | None:
    """The bearer token of a request or WebSocket (header first, then ``?token=``)."""
    header = connection.headers.get("authorization", "")
    if header.lower().startswith("bearer "):
        return header[7:].strip() or None
    return connection.query_params.get("token") or None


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


def get_principal(request: Request) -> Principal:
    tokens: TokenRegistry = request.app.state.tokens
    return tokens.resolve(token_of(request))


def _require(principal: Principal, *roles: Role) -> Principal:
    if principal.role not in roles:
        allowed = " or ".join(r.value for r in roles)
        raise Forbidden(f"a {principal.role.value} may not do this; it needs the {allowed} role")
    return principal


def require_experimenter(
    principal: Annotated[Principal, Depends(get_principal)],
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
ViewerDep = Annotated[Principal, Depends(require_viewer)]
ParticipantDep = Annotated[Principal, Depends(require_participant)]
