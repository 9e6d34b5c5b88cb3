"""``/api/live``: decimated telemetry batches over WebSocket (experimenter and observer).

Each client has its own bounded queue (see :mod:`backend.api.telemetry`); a reader task notices
a closed socket at once. Participants are refused: the torque trace would unblind them.
A browser authenticates with a single-use ``?ticket=`` for ``/api/live`` (POST /api/tickets), a
non-browser client with its ``Authorization`` header; the upgrade's ``Origin`` is checked by
:class:`backend.api.security.RequestGuard` before this runs.
"""

from __future__ import annotations

import asyncio
import contextlib

from fastapi import APIRouter, WebSocket, WebSocketDisconnect

from backend.api.auth import AuthError, Role
from backend.api.deps import resolve_caller
from backend.api.telemetry import ClientQueue, TelemetryHub

router = APIRouter(tags=["live"])


async def _send(websocket: WebSocket, client: ClientQueue) -> None:
    while True:
        await websocket.send_text(await client.next_message())


async def _receive(websocket: WebSocket) -> None:
    while True:
        message = await websocket.receive()
        if message["type"] == "websocket.disconnect":
            return


@router.websocket("/api/live")
async def live(websocket: WebSocket) -> None:
    hub: TelemetryHub = websocket.app.state.hub
    # Accept before refusing, so that browsers see the close code (4401/4403), not just 1006.
    await websocket.accept()
    try:
        principal = await asyncio.to_thread(resolve_caller, websocket, True)
    except AuthError as error:
        await websocket.close(code=4401, reason=str(error)[:120])
        return
    if principal.role not in (Role.EXPERIMENTER, Role.OBSERVER):
        await websocket.close(code=4403, reason="live telemetry is for experimenter and observer")
        return
    client = hub.connect()
    sender = asyncio.create_task(_send(websocket, client))
    receiver = asyncio.create_task(_receive(websocket))
    try:
        await asyncio.wait({sender, receiver}, return_when=asyncio.FIRST_COMPLETED)
    finally:
        hub.disconnect(client)
        for task in (sender, receiver):
            task.cancel()
        for task in (sender, receiver):
            with contextlib.suppress(asyncio.CancelledError, WebSocketDisconnect, RuntimeError):
                await task
