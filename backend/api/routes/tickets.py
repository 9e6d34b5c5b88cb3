"""``POST /api/tickets``: trade the Authorization header for a single-use ``?ticket=`` URL."""

from __future__ import annotations

from fastapi import APIRouter

from backend.api.deps import CallerDep, TicketsDep
from backend.api.models import TicketIn, TicketOut
from backend.api.views import iso

router = APIRouter(prefix="/api", tags=["tickets"])


@router.post("/tickets", response_model=TicketOut, status_code=201)
def new_ticket(body: TicketIn, caller: CallerDep, tickets: TicketsDep) -> TicketOut:
    """A ticket that opens ``path`` once within 60 s, as the caller: for download links and
    the browser's WebSocket, which cannot send the header (docs/api.md, Tickets)."""
    ticket = tickets.issue(caller, body.path)
    expires_at = iso(ticket.expires_at) or ""
    return TicketOut(ticket=ticket.ticket, path=ticket.path, expires_at=expires_at)
