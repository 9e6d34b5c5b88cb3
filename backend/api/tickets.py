"""Short-lived, single-use tickets for the URLs a browser opens without headers.

A download link (``<a href>``) or the browser's WebSocket cannot carry ``Authorization``. The
page then asks ``POST /api/tickets`` (with its header) for a ticket for one exact path and puts
it in the URL as ``?ticket=``. A ticket:

* is worth only the caller it was issued to (role, session, and the token behind it: a ticket
  of a revoked observer token stops working with it);
* opens only the path it names, once, within :data:`TICKET_TTL_S` seconds;
* is accepted only on GET download routes and on the ``/api/live`` WebSocket.

So a URL that leaks into a log, a history or a Referer header is worthless a minute later, and
the experimenter secret never appears in a URL. Thread-safe.
"""

from __future__ import annotations

import re
import secrets
import threading
import time
from dataclasses import dataclass

from backend.api.auth import AuthError, Principal, Role

#: Lifetime of a ticket [s].
TICKET_TTL_S = 60.0

#: The paths a ticket may be issued for, with the roles that may open them.
TICKET_PATHS: tuple[tuple[re.Pattern[str], frozenset[Role]], ...] = (
    (re.compile(r"/api/sessions/[A-Za-z0-9_-]{1,64}/export\.csv"), frozenset({Role.EXPERIMENTER})),
    (
        re.compile(r"/api/sessions/[A-Za-z0-9_-]{1,64}/trials/[A-Za-z0-9_-]{1,64}/trace\.csv"),
        frozenset({Role.EXPERIMENTER}),
    ),
    (re.compile(r"/api/report/[A-Za-z0-9_./-]{1,200}"), frozenset({Role.EXPERIMENTER})),
    (re.compile(r"/api/live"), frozenset({Role.EXPERIMENTER, Role.OBSERVER})),
)

#: The union of :data:`TICKET_PATHS`, for the request schema.
TICKET_PATH_PATTERN = (
    r"^/api/(live|sessions/[A-Za-z0-9_-]{1,64}/(export\.csv|trials/[A-Za-z0-9_-]{1,64}/"
    r"trace\.csv)|report/[A-Za-z0-9_./-]{1,200})$"
)

#: Said in errors: what a ticket may be asked for.
ACCEPTED_PATHS = (
    "/api/sessions/<id>/export.csv, /api/sessions/<id>/trials/<trial>/trace.csv, "
    "/api/report/<file> (experimenter) or /api/live (experimenter, observer)"
)


class TicketRefused(Exception):
    """The path cannot have a ticket, or not for this caller (422 / 403 by ``status``)."""

    def __init__(self, message: str, status: int) -> None:
        super().__init__(message)
        self.status = status


@dataclass(frozen=True, slots=True)
class Ticket:
    ticket: str
    path: str
    principal: Principal
    expires_at: float  # time.time() s


def roles_for(path: str) -> frozenset[Role] | None:
    """The roles that may have a ticket for ``path``; None if no ticket opens it."""
    for pattern, roles in TICKET_PATHS:
        if pattern.fullmatch(path):
            return roles
    return None


class TicketBook:
    """Issues and redeems tickets; expired ones are forgotten on the next issue."""

    def __init__(self, ttl_s: float = TICKET_TTL_S) -> None:
        self.ttl_s = ttl_s
        self._tickets: dict[str, Ticket] = {}
        self._lock = threading.Lock()

    def issue(self, principal: Principal, path: str, now: float | None = None) -> Ticket:
        """A ticket for ``principal`` to open ``path`` once. Raises :class:`TicketRefused`."""
        roles = roles_for(path)
        if roles is None:
            raise TicketRefused(f"path: no ticket opens {path[:200]!r}", 422)
        if principal.role not in roles:
            raise TicketRefused(
                f"a {principal.role.value} may not open {path}; it needs the "
                f"{' or '.join(sorted(r.value for r in roles))} role",
                403,
            )
        now = time.time() if now is None else now
        ticket = Ticket(secrets.token_urlsafe(24), path, principal, now + self.ttl_s)
        with self._lock:
            for key in [k for k, t in self._tickets.items() if t.expires_at <= now]:
                del self._tickets[key]
            self._tickets[ticket.ticket] = ticket
        return ticket

    def redeem(self, ticket: str, path: str, now: float | None = None) -> Principal:
        """The principal of ``ticket`` if it opens ``path`` now; the ticket is used up.

        Raises:
            AuthError: unknown, used, expired, or issued for another path.
        """
        now = time.time() if now is None else now
        with self._lock:
            found = self._tickets.pop(ticket, None)
        if found is None or found.expires_at <= now:
            raise AuthError(
                "ticket not valid: unknown, already used or expired (tickets last "
                f"{self.ttl_s:.0f} s and open one URL once); ask POST /api/tickets for a new one"
            )
        if found.path != path:
            raise AuthError(f"ticket not valid here: it was issued for {found.path}")
        return found.principal
