"""Pairing tablets: the experimenter shows a code and QR; a tablet redeems it for a token.

Also observer tokens (read-only live view), issued by the experimenter. Both kinds are listed
by public id and revoked one by one ("unpair this tablet"); a revoked token stops working at
once.
"""

from __future__ import annotations

import asyncio
import time

import qrcode
import qrcode.image.svg
from fastapi import APIRouter, Request, Response

from backend.api.auth import Principal, Role
from backend.api.deps import ExperimenterDep, PairingDep, ServiceDep, SettingsDep, TokensDep
from backend.api.models import ObserverOut, PairIn, PairingOut, PairingResult, TokenOut
from backend.api.pairing import client_key
from backend.api.views import token_out
from backend.settings import Settings
from backend.study.errors import NotFound

router = APIRouter(prefix="/api", tags=["pairing"])


def base_url(settings: Settings, request: Request) -> str:
    """Where tablets reach this server: the configured public URL, else the request's host."""
    return (settings.public_url or str(request.base_url)).rstrip("/") + "/"


def qr_svg(text: str) -> str:
    """``text`` as an inline SVG QR code (no XML declaration, scalable)."""
    image = qrcode.make(text, image_factory=qrcode.image.svg.SvgPathImage, border=2)
    svg: str = image.to_string(encoding="unicode")
    return svg


@router.post("/sessions/{session_id}/pairing", response_model=PairingOut, status_code=201)
async def new_pairing(
    session_id: str,
    request: Request,
    service: ServiceDep,
    pairing: PairingDep,
    settings: SettingsDep,
    _: ExperimenterDep,
) -> PairingOut:
    """A fresh one-use pairing code for this session (earlier unused codes stop working)."""
    await asyncio.to_thread(service.get_session, session_id)  # 404 for an unknown session
    code = pairing.issue(session_id)
    url = f"{base_url(settings, request)}participant#code={code.code}"
    return PairingOut(code=code.code, url=url, qr_svg=qr_svg(url), expires_at=code.expires_at)


@router.post("/pair", response_model=PairingResult)
def pair(
    body: PairIn, request: Request, pairing: PairingDep, tokens: TokensDep, settings: SettingsDep
) -> PairingResult:
    """Redeem a pairing code for a participant token scoped to that session (rate limited)."""
    # The peer address as uvicorn saw it: X-Forwarded-For counts only from a --trusted-proxy.
    code = pairing.redeem(body.code, client_key(request.client.host if request.client else None))
    expires_at = time.time() + settings.participant_token_ttl_s
    token = tokens.issue(Principal(Role.PARTICIPANT, code.session_id, expires_at))
    return PairingResult(token=token, session_id=code.session_id, expires_at=expires_at)


@router.post("/observers", response_model=ObserverOut, status_code=201)
def new_observer(
    request: Request, tokens: TokensDep, settings: SettingsDep, _: ExperimenterDep
) -> ObserverOut:
    """A read-only observer token and the link that carries it."""
    expires_at = time.time() + settings.participant_token_ttl_s
    token = tokens.issue(Principal(Role.OBSERVER, None, expires_at))
    url = f"{base_url(settings, request)}observe#token={token}"
    return ObserverOut(token=token, url=url, expires_at=expires_at)


@router.get("/sessions/{session_id}/pairings", response_model=list[TokenOut])
async def list_pairings(
    session_id: str, service: ServiceDep, tokens: TokensDep, _: ExperimenterDep
) -> list[TokenOut]:
    """The tablets paired with this session (unexpired participant tokens), by public id."""
    await asyncio.to_thread(service.get_session, session_id)  # 404 for an unknown session
    return [token_out(r) for r in tokens.tokens(Role.PARTICIPANT, session_id)]


@router.delete("/sessions/{session_id}/pairings/{pairing_id}", status_code=204)
async def unpair(
    session_id: str, pairing_id: str, service: ServiceDep, tokens: TokensDep, _: ExperimenterDep
) -> Response:
    """Unpair one tablet: its token stops working at once."""
    await asyncio.to_thread(service.get_session, session_id)
    if not await asyncio.to_thread(tokens.revoke, pairing_id, Role.PARTICIPANT, session_id):
        raise NotFound(
            f"no paired tablet {pairing_id!r} in session {session_id}; see GET "
            f"/api/sessions/{session_id}/pairings"
        )
    return Response(status_code=204)


@router.get("/observers", response_model=list[TokenOut])
def list_observers(tokens: TokensDep, _: ExperimenterDep) -> list[TokenOut]:
    """Unexpired observer tokens, by public id."""
    return [token_out(r) for r in tokens.tokens(Role.OBSERVER)]


@router.delete("/observers/{observer_id}", status_code=204)
def revoke_observer(observer_id: str, tokens: TokensDep, _: ExperimenterDep) -> Response:
    """Revoke one observer token: it (and its live view) stops working at once."""
    if not tokens.revoke(observer_id, Role.OBSERVER):
        raise NotFound(f"no observer {observer_id!r}; see GET /api/observers")
    return Response(status_code=204)
