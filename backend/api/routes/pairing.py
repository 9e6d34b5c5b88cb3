"""Pairing tablets: the experimenter shows a code and QR; a tablet redeems it for a token.

Also observer tokens (read-only live view), issued by the experimenter.
"""

from __future__ import annotations

import asyncio
import time

import qrcode
import qrcode.image.svg
from fastapi import APIRouter, Request

from backend.api.auth import Principal, Role
from backend.api.deps import ExperimenterDep, PairingDep, ServiceDep, SettingsDep, TokensDep
from backend.api.models import ObserverOut, PairIn, PairingOut, PairingResult
from backend.settings import Settings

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
    client = request.client.host if request.client else "unknown"
    code = pairing.redeem(body.code, client)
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
