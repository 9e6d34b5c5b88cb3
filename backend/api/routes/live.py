"""``/api/live``: decimated telemetry batches over WebSocket (experimenter and observer).

Each client has its own bounded queue (see :mod:`backend.api.telemetry`); a reader task notices
a closed socket at once. Participants are refused: the torque trace would unblind them.
"""

from __future__ import annotations

import asyncio
import contextlib

from fastapi import APIRouter, WebSocket, WebSocketDisconnect

from backend.api.auth import AuthError, Role, TokenRegistry
from backend.api.deps import token_of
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
    tokens: TokenRegistry = websocket.app.state.tokens
    hub: TelemetryHub = websocket.app.state.hub
    # Accept before refusing, so that browsers see the close code (4401/4403), not just 1006.
    await websocket.accept()
    try:
        principal = tokens.resolve(token_of(websocket))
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
