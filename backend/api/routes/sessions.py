"""Sessions: create, list, view, pause/resume, audit log, CSV export (experimenter only)."""

from __future__ import annotations

import asyncio

from fastapi import APIRouter, Request
from fastapi.responses import FileResponse

from backend.api.deps import DownloadDep, ExperimenterDep, RuntimeDep, ServiceDep, SettingsDep
from backend.api.limits import model_problem, torque_problem
from backend.api.models import AuditOut, ReasonIn, SessionIn, SessionOut
from backend.api.runtime import LabRuntime
from backend.api.views import session_out
from backend.model.components import DeviceLimits
from backend.store.service import SessionService
from backend.study.errors import DesignError
from backend.study.snapshots import SessionView

router = APIRouter(prefix="/api/sessions", tags=["sessions"])

CSV_RESPONSE: dict[int | str, dict[str, object]] = {
    200: {"content": {"text/csv": {"schema": {"type": "string"}}}, "description": "CSV file"}
}


def experimenter_view(runtime: LabRuntime, view: SessionView) -> SessionOut:
    out = session_out(
        view,
        runtime.seconds_left(view.session_id),
        runtime.trial_seconds(view),
        reveal_params=True,
    )
    out.tablets_paired = runtime.tablets_paired(view.session_id)
    return out


@router.get("", response_model=list[SessionOut])
async def list_sessions(runtime: RuntimeDep, _: ExperimenterDep) -> list[SessionOut]:
    views = await asyncio.to_thread(runtime.service.list_sessions)
    return [experimenter_view(runtime, v) for v in views]


def check_models(
    service: SessionService, experiment: str, limits: DeviceLimits, period_s: float
) -> None:
    """Refuse an experiment whose render models the device cannot present (422, naming the
    combination, component and parameter)."""
    problem = model_problem(service.experiment_design(experiment), limits, period_s)
    if problem is not None:
        raise DesignError(f"experiment {experiment!r}: {problem}")


def check_torque(service: SessionService, experiment: str, limit_nm: float) -> None:
    """Refuse an experiment whose torque levels the device cannot present (422, the field)."""
    for summary in service.list_experiments():
        if summary.name == experiment:
            problem = torque_problem(summary, limit_nm)
            if problem is not None:
                raise DesignError(f"experiment {experiment!r} ({summary.source}): {problem}")


@router.post("", response_model=SessionOut, status_code=201)
async def create_session(
    body: SessionIn, request: Request, runtime: RuntimeDep, _: ExperimenterDep
) -> SessionOut:
    """A new session; refused (422) if the experiment asks for more torque than the device has."""
    limit: float = request.app.state.torque_limit_nm
    await asyncio.to_thread(check_torque, runtime.service, body.experiment, limit)
    state = request.app.state
    await asyncio.to_thread(
        check_models, runtime.service, body.experiment, state.model_limits, state.period_s
    )
    view = await asyncio.to_thread(
        runtime.service.create_session,
        body.experiment,
        body.participant,
        "experimenter",
        None,
        body.mode,
    )
    return experimenter_view(runtime, view)


@router.get("/{session_id}", response_model=SessionOut)
async def get_session(session_id: str, runtime: RuntimeDep, _: ExperimenterDep) -> SessionOut:
    view = await asyncio.to_thread(runtime.service.get_session, session_id)
    return experimenter_view(runtime, view)


@router.post("/{session_id}/pause", response_model=SessionOut)
async def pause(
    session_id: str, runtime: RuntimeDep, _: ExperimenterDep, body: ReasonIn | None = None
) -> SessionOut:
    reason = body.reason if body is not None else None
    view = await asyncio.to_thread(runtime.service.pause, session_id, "experimenter", reason)
    return experimenter_view(runtime, view)


@router.post("/{session_id}/resume", response_model=SessionOut)
async def resume(session_id: str, runtime: RuntimeDep, _: ExperimenterDep) -> SessionOut:
    view = await asyncio.to_thread(runtime.service.resume, session_id, "experimenter")
    return experimenter_view(runtime, view)


@router.get("/{session_id}/audit", response_model=list[AuditOut])
async def audit(session_id: str, service: ServiceDep, _: ExperimenterDep) -> list[AuditOut]:
    entries = await asyncio.to_thread(service.audit_log, session_id)
    return [
        AuditOut(at=e.at, actor=e.actor, action=e.action, trial_id=e.trial_id, detail=e.detail)
        for e in entries
    ]


@router.get("/{session_id}/export.csv", response_class=FileResponse, responses=CSV_RESPONSE)
async def export_csv(
    session_id: str, service: ServiceDep, settings: SettingsDep, _: DownloadDep
) -> FileResponse:
    """The ratings CSV, one row per trial (written to ``<data>/exports/`` and downloaded).

    A link may carry a single-use ``?ticket=`` (POST /api/tickets) instead of the header."""
    path = await asyncio.to_thread(
        service.export_session_csv, session_id, settings.data_dir / "exports"
    )
    return FileResponse(path, media_type="text/csv", filename=path.name)
