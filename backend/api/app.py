"""The FastAPI application: ``create_app(settings)``.

Startup opens the device (torque zero), starts the controller, opens the store (and the
persisted participant and observer tokens), logs invalid experiment files, starts the
telemetry hub; shutdown reverses it, interrupting a running trial first. Tests may pass their
own controller and service. The built frontend (``frontend/dist``) is served at ``/``
(console), ``/participant`` and ``/observe``; Swagger UI at ``/docs`` (local assets).
Requests pass :mod:`backend.api.security` first (Host, Origin, JSON bodies, size, headers).
"""

from __future__ import annotations

import asyncio
import importlib
import logging
from collections.abc import AsyncIterator, Awaitable, Callable
from contextlib import AbstractAsyncContextManager, asynccontextmanager
from pathlib import Path

from fastapi import FastAPI
from fastapi.responses import FileResponse, Response
from fastapi.staticfiles import StaticFiles

from backend.api import docs, errors
from backend.api.auth import TokenRegistry, new_secret
from backend.api.models import ErrorOut
from backend.api.pairing import PairingBook
from backend.api.routes import (
    adaptive,
    answers,
    device,
    experiments,
    live,
    meta,
    pairing,
    participant,
    report,
    sessions,
    threshold,
    tickets,
    trainees,
    trials,
)
from backend.api.routes.experiments import experiment_list
from backend.api.runtime import LabRuntime
from backend.api.security import HostGuard, RequestGuard, allowed_hosts
from backend.api.telemetry import TelemetryHub
from backend.api.tickets import TicketBook
from backend.control import Controller, ControllerLike, ProcessController
from backend.control.assembly import limits_for
from backend.hardware import Device, load_profile, open_device
from backend.hardware.profile import DEFAULT_PROFILE_PATH
from backend.model.knee import KneeConfig
from backend.settings import Settings
from backend.store.public import DB_FILENAME
from backend.store.service import SessionService
from backend.store.tokens import TokenStore
from backend.study.adaptive.lab import adaptive_files
from backend.study.adaptive.schema import DeviceLimits

log = logging.getLogger(__name__)

#: Error statuses documented on every route (the body is always :class:`ErrorOut`).
ERROR_RESPONSES: dict[int | str, dict[str, object]] = {
    code: {"model": ErrorOut, "description": text}
    for code, text in {
        400: "The body could not be parsed (not UTF-8 JSON), or a foreign Host",
        401: "Not logged in, or the token is unknown or expired",
        403: "The caller's role may not do this, or a cross-site request",
        404: "No such session, trial or experiment",
        409: "Not allowed in the current state (or the device refuses)",
        422: "The request is not valid: what was wrong and what is accepted",
        413: "The body is larger than the limit (64 KiB by default)",
        415: "The body is not JSON",
        429: "Too many attempts",
    }.items()
}

PAGES = {"/": "index.html", "/participant": "participant.html", "/observe": "observer.html"}
#: The adaptive chooser's module, imported at start-up when adaptive designs exist.
CHOOSER = "backend.study.adaptive.optimize"
#: The Trainees page's statistics (scipy, pandas), imported at start-up in the background.
TRAINEES = "analysis.training.trainees"


def _import_all(modules: list[str]) -> None:
    for name in modules:
        importlib.import_module(name)


def create_app(
    settings: Settings,
    controller: ControllerLike | None = None,
    service: SessionService | None = None,
) -> FastAPI:
    """The lab server. ``app.state.experimenter_secret`` is the login the CLI prints."""
    app = FastAPI(
        title="Crepitus lab",
        version="0.1.0",
        summary="Run crepitus rating sessions on the patient dummy: console, tablet, telemetry.",
        lifespan=_lifespan(settings, controller, service),
        responses=ERROR_RESPONSES,
        docs_url=None,
        redoc_url=None,
    )
    secret = settings.experimenter_secret or new_secret()
    app.state.settings = settings
    app.state.experimenter_secret = secret
    app.state.tokens = TokenRegistry(secret, settings.auth_required)
    app.state.tickets = TicketBook()
    app.state.pairing = PairingBook(
        settings.pairing_code_ttl_s, settings.pairing_attempts_per_minute
    )
    profile = load_profile(settings.device_profile or DEFAULT_PROFILE_PATH)
    app.state.torque_limit_nm = profile.torque_limit
    # Render-model designs are checked at session creation against what this device presents
    # at the loop period (the controller checks each trial again before it starts).
    app.state.model_limits = limits_for(profile)
    app.state.period_s = settings.control.period_s
    # Adaptive designs are checked against the torque limit and the passivity bound at the
    # control period, with the relaxed leg's damping (docs/adaptive.md).
    app.state.adaptive_limits = DeviceLimits(
        profile.torque_limit, settings.control.period_s, KneeConfig().leg_damping
    )
    errors.install(app)
    routers = (
        meta, device, experiments, sessions, trials, pairing, participant, answers, trainees,
        report, tickets, live, adaptive, threshold,
    )
    for module in routers:
        app.include_router(module.router)
    docs.install(app)
    _mount_frontend(app, settings.frontend_dir)
    # Added last = outermost: the Host is checked before anything else runs.
    app.add_middleware(RequestGuard, public_url=settings.public_url,
                       max_body_bytes=settings.max_body_bytes)  # fmt: skip
    app.add_middleware(HostGuard, allowed_hosts=allowed_hosts(settings))
    return app


def _lifespan(
    settings: Settings, controller: ControllerLike | None, service: SessionService | None
) -> Callable[[FastAPI], AbstractAsyncContextManager[None]]:
    """Startup and shutdown of the app: the controller (unless a test passed one), the store
    and its tokens, the runtime and the telemetry hub; shutdown in reverse."""

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        ctrl = controller or build_controller(settings)
        owns_controller = controller is None
        if owns_controller:
            await asyncio.to_thread(ctrl.start)
        settings.data_dir.mkdir(parents=True, exist_ok=True)
        store = service
        if store is None:
            store = await asyncio.to_thread(
                SessionService,
                settings.data_dir / DB_FILENAME,
                settings.experiments_dir,
                adaptive_limits=app.state.adaptive_limits,
                plan_in_background=True,
            )
        token_store = await asyncio.to_thread(TokenStore, store.db_path)
        await asyncio.to_thread(app.state.tokens.attach, token_store)
        for bad in await asyncio.to_thread(experiment_list, store, app.state.torque_limit_nm):
            if not bad.valid:
                log.warning("experiment %s is not usable: %s", bad.name, bad.error)
        runtime = LabRuntime(settings, ctrl, store)
        runtime.count_tablets = app.state.tokens.count_session
        hub = TelemetryHub(ctrl.subscribe(), settings.client_queue_batches)
        app.state.runtime = runtime
        app.state.hub = hub
        await runtime.start()
        hub.start(asyncio.get_running_loop())
        # The adaptive chooser (scikit-learn) and the Trainees page's statistics (scipy, pandas)
        # take seconds to import: load them beside the start-up, not in the first request that
        # needs them (which would wait for them), and not before the server answers.
        heavy = [TRAINEES] + ([CHOOSER] if adaptive_files(settings.experiments_dir) else [])
        warm = asyncio.create_task(asyncio.to_thread(_import_all, heavy))
        try:
            yield
        finally:
            await warm
            await runtime.stop()
            hub.stop()
            if owns_controller:
                await asyncio.to_thread(ctrl.stop)
            app.state.tokens.detach()
            token_store.close()
            if service is None:
                store.close()

    return lifespan


def build_controller(settings: Settings) -> ControllerLike:
    """The controller on the device the settings name (``sim``, ``emulator``, ``serial:…``),
    with the settings' profile, in a thread or its own process; not started."""
    profile = None if settings.device_profile is None else load_profile(settings.device_profile)
    if settings.controller == "process":
        return ProcessController(settings.device, settings.control, profile)
    device: Device = open_device(settings.device, profile)
    return Controller(device, settings.control)


def _mount_frontend(app: FastAPI, dist: Path) -> None:
    def page(filename: str) -> Callable[[], Awaitable[Response]]:
        async def serve() -> Response:
            path = dist / filename
            if not path.is_file():
                return errors.error_response(
                    503,
                    "frontend_not_built",
                    f"{path} is missing",
                    "build it: cd frontend && npm ci && npm run build (make lab does this)",
                )
            return FileResponse(path, headers={"Cache-Control": "no-cache"})

        return serve

    for url, filename in PAGES.items():
        app.add_api_route(url, page(filename), methods=["GET"], include_in_schema=False)
    if (dist / "assets").is_dir():
        app.mount("/assets", StaticFiles(directory=dist / "assets"), name="assets")
