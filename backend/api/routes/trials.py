"""Running trials: start, end, interrupt, repeat, void, notes, trace export (experimenter)."""

from __future__ import annotations

import asyncio

from fastapi import APIRouter
from fastapi.responses import FileResponse

from backend.api.deps import DownloadDep, ExperimenterDep, RuntimeDep, SettingsDep
from backend.api.models import NoteIn, NoteOut, ReasonIn, SessionOut
from backend.api.routes.sessions import CSV_RESPONSE, experimenter_view
from backend.study.errors import NotFound

router = APIRouter(prefix="/api/sessions/{session_id}/trials", tags=["trials"])


@router.post("/start", response_model=SessionOut)
async def start_trial(session_id: str, runtime: RuntimeDep, _: ExperimenterDep) -> SessionOut:
    """Start the next trial: its parameters go to the controller; a countdown ends it."""
    view = await runtime.start_trial(session_id)
    return experimenter_view(runtime, view)


@router.post("/end", response_model=SessionOut)
async def end_trial(session_id: str, runtime: RuntimeDep, _: ExperimenterDep) -> SessionOut:
    """End the running trial early; the participant is asked for the rating."""
    view = await runtime.end_trial(session_id, "experimenter")
    return experimenter_view(runtime, view)


@router.post("/interrupt", response_model=SessionOut)
async def interrupt_trial(
    session_id: str, body: ReasonIn, runtime: RuntimeDep, _: ExperimenterDep
) -> SessionOut:
    view = await runtime.interrupt_trial(session_id, body.reason, "experimenter")
    return experimenter_view(runtime, view)


@router.post("/{trial_id}/repeat", response_model=SessionOut)
async def repeat_trial(
    session_id: str, trial_id: str, body: ReasonIn, runtime: RuntimeDep, _: ExperimenterDep
) -> SessionOut:
    view = await asyncio.to_thread(
        runtime.service.repeat_trial, session_id, trial_id, body.reason, "experimenter"
    )
    return experimenter_view(runtime, view)


@router.post("/{trial_id}/void", response_model=SessionOut)
async def void_trial(
    session_id: str, trial_id: str, body: ReasonIn, runtime: RuntimeDep, _: ExperimenterDep
) -> SessionOut:
    view = await runtime.void_trial(session_id, trial_id, body.reason, "experimenter")
    return experimenter_view(runtime, view)


@router.post("/{trial_id}/notes", response_model=NoteOut, status_code=201)
async def add_note(
    session_id: str, trial_id: str, body: NoteIn, runtime: RuntimeDep, _: ExperimenterDep
) -> NoteOut:
    note = await asyncio.to_thread(
        runtime.service.add_note, session_id, trial_id, body.text, "experimenter"
    )
    return NoteOut(text=note.text, actor=note.actor, at=note.at)


@router.get("/{trial_id}/trace.csv", response_class=FileResponse, responses=CSV_RESPONSE)
async def trace_csv(
    session_id: str,
    trial_id: str,
    runtime: RuntimeDep,
    settings: SettingsDep,
    _: DownloadDep,
) -> FileResponse:
    """The trial's full-rate telemetry (trace columns) as CSV (header or ``?ticket=``)."""
    view = await asyncio.to_thread(runtime.service.get_session, session_id)
    if trial_id not in {t.trial_id for t in view.trials}:
        raise NotFound(f"trial {trial_id!r} is not part of session {session_id}")
    path = await asyncio.to_thread(
        runtime.service.export_trial_trace_csv, trial_id, settings.data_dir / "exports"
    )
    return FileResponse(path, media_type="text/csv", filename=path.name)
